//! A child's stderr goes straight into its log file, not through a pipe to the
//! supervisor: a child never writes into a pipe whose reader is gone (a SIGKILLed
//! supervisor), so it never fails or panics on a closed stderr. The supervisor follows
//! the file instead, for the last lines of a failed child and for echoing.
//!
//! Following costs time linear in the output and bounded memory, whatever the child
//! writes: lines are cut at [`MAX_LINE_BYTES`], at most [`FORWARD_LIMIT_BYTES`] are
//! echoed (the rest is counted and said), and once the child has exited only the last
//! [`FINAL_READ_BYTES`] not yet read are. The follower thread runs `SCHED_IDLE`, off the
//! loop's CPUs where others exist, so it never takes time from the loop.

use anyhow::{Context, Result};
use std::collections::VecDeque;
use std::fs::File;
use std::io::{Read, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;

/// The directory of `log` if its file system has no space left for an unprivileged
/// writer (where a child's last words went missing).
fn full_file_system(log: &Path) -> Option<&Path> {
    use std::os::unix::ffi::OsStrExt;
    let dir = log.parent()?;
    let c_dir = std::ffi::CString::new(dir.as_os_str().as_bytes()).ok()?;
    // SAFETY: statvfs(3) writes into the zeroed struct we own; the path is a valid C string.
    let mut st: libc::statvfs = unsafe { std::mem::zeroed() };
    let ok = unsafe { libc::statvfs(c_dir.as_ptr(), &mut st) } == 0;
    (ok && st.f_bavail == 0).then_some(dir)
}

/// Lines kept for a failed child's message.
const TAIL_LINES: usize = 20;
/// Longest line kept or echoed; the rest of a longer line is cut (and said so).
pub(crate) const MAX_LINE_BYTES: usize = 4096;
/// Most of one incarnation's output echoed to our stderr; its log file has it all.
pub(crate) const FORWARD_LIMIT_BYTES: u64 = 1 << 20;
/// Once the child has exited, at most this much of what is still unread is read: its
/// last lines are there, and closing must not wait for a backlog.
pub(crate) const FINAL_READ_BYTES: u64 = 1 << 16;
const READ_CHUNK: usize = 1 << 16;

/// A log file a child writes its stderr to, followed from where this incarnation began.
pub struct Log {
    path: PathBuf,
    tail: Arc<Mutex<VecDeque<String>>>,
    done: Arc<AtomicBool>,
    follower: Option<std::thread::JoinHandle<()>>,
}

impl Log {
    /// Opens (appends to) `path` for a child's stderr and follows it from its current end,
    /// echoing each line to our stderr if `echo`; the follower keeps off `loop_cpus`.
    pub fn open(path: &Path, echo: bool, loop_cpus: &[usize]) -> Result<(Log, File)> {
        let file = runtime::out_file::append(path)
            .with_context(|| format!("cannot open {}", path.display()))?;
        let start = file.metadata().map(|m| m.len()).unwrap_or(0);
        let tail = Arc::new(Mutex::new(VecDeque::new()));
        let done = Arc::new(AtomicBool::new(false));
        let follower = {
            let (tail, done, path) = (tail.clone(), done.clone(), path.to_path_buf());
            let loop_cpus = loop_cpus.to_vec();
            std::thread::Builder::new()
                .name("log-follower".to_string())
                .spawn(move || {
                    stay_out_of_the_loop(&loop_cpus);
                    let mut lines = Lines::new(echo.then(std::io::stderr), tail);
                    follow(&path, start, &mut lines, &done);
                })
                .context("cannot start a log follower")?
        };
        Ok((
            Log {
                path: path.to_path_buf(),
                tail,
                done,
                follower: Some(follower),
            },
            file,
        ))
    }

    /// The last line that says "error", or the last line.
    pub fn last_message(&self) -> String {
        let tail = self
            .tail
            .lock()
            .map(|t| t.iter().cloned().collect::<Vec<_>>())
            .unwrap_or_default();
        tail.iter()
            .rev()
            .find(|l| l.contains("error"))
            .or(tail.last())
            .cloned()
            .unwrap_or_else(|| match full_file_system(&self.path) {
                Some(dir) => format!(
                    "(no message: its log could not be written, the file system of {} is \
                     full: No space left on device)",
                    dir.display()
                ),
                None => "(no message)".to_string(),
            })
    }

    /// The child has exited: read what it wrote last, then stop following.
    pub fn close(&mut self) {
        self.done.store(true, Ordering::Relaxed);
        if let Some(follower) = self.follower.take() {
            let _ = follower.join();
        }
    }
}

impl Drop for Log {
    fn drop(&mut self) {
        self.close();
    }
}

/// The follower is the lowest class of work (`SCHED_IDLE`: it runs when a CPU has
/// nothing else to do) and, where the machine has CPUs besides the loop's, runs there.
fn stay_out_of_the_loop(loop_cpus: &[usize]) {
    let param = libc::sched_param { sched_priority: 0 };
    // SAFETY: pid 0 is the calling thread; a valid sched_param; cpu_set_t is plain data
    // and every CPU index is checked against CPU_SETSIZE.
    unsafe {
        libc::sched_setscheduler(0, libc::SCHED_IDLE, &param);
        let size = size_of::<libc::cpu_set_t>();
        let mut set: libc::cpu_set_t = std::mem::zeroed();
        if loop_cpus.is_empty() || libc::sched_getaffinity(0, size, &mut set) != 0 {
            return;
        }
        for &cpu in loop_cpus
            .iter()
            .filter(|&&c| c < libc::CPU_SETSIZE as usize)
        {
            libc::CPU_CLR(cpu, &mut set);
        }
        if libc::CPU_COUNT(&set) > 0 {
            libc::sched_setaffinity(0, size, &set);
        }
    }
}

/// Reads what is appended to `path` after `offset` until `done` (then what is left, up
/// to [`FINAL_READ_BYTES`]), in chunks handed to `lines`.
fn follow<W: Write>(path: &Path, offset: u64, lines: &mut Lines<W>, done: &AtomicBool) {
    let Ok(mut file) = File::open(path) else {
        return;
    };
    let mut position = offset;
    if file.seek(SeekFrom::Start(position)).is_err() {
        return;
    }
    let mut buf = vec![0u8; READ_CHUNK];
    loop {
        let finished = done.load(Ordering::Relaxed);
        if finished {
            let end = file.metadata().map_or(position, |m| m.len());
            if end.saturating_sub(position) > FINAL_READ_BYTES {
                let from = end - FINAL_READ_BYTES;
                if file.seek(SeekFrom::Start(from)).is_err() {
                    break;
                }
                lines.skipped(from - position);
                position = from;
            }
        }
        loop {
            match file.read(&mut buf) {
                Ok(0) | Err(_) => break,
                Ok(n) => {
                    position += n as u64;
                    lines.feed(&buf[..n]);
                    // Still running: pause between chunks only when caught up.
                    if !finished && n < buf.len() {
                        break;
                    }
                }
            }
        }
        if finished {
            break;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    lines.finish(path);
}

/// Splits a child's output into lines, keeps the last [`TAIL_LINES`] and echoes up to
/// [`FORWARD_LIMIT_BYTES`] to `echo`: each byte is looked at once, and no more than one
/// line of [`MAX_LINE_BYTES`] is held.
pub(crate) struct Lines<W: Write> {
    echo: Option<W>,
    tail: Arc<Mutex<VecDeque<String>>>,
    line: Vec<u8>,
    /// Bytes cut from the line being read.
    cut: usize,
    forwarded_bytes: u64,
    unforwarded_lines: u64,
    unforwarded_bytes: u64,
    /// Bytes passed over unread after the child exited (lines unknown).
    skipped_bytes: u64,
}

impl<W: Write> Lines<W> {
    pub(crate) fn new(echo: Option<W>, tail: Arc<Mutex<VecDeque<String>>>) -> Self {
        Lines {
            echo,
            tail,
            line: Vec::with_capacity(256),
            cut: 0,
            forwarded_bytes: 0,
            unforwarded_lines: 0,
            unforwarded_bytes: 0,
            skipped_bytes: 0,
        }
    }

    pub(crate) fn feed(&mut self, mut chunk: &[u8]) {
        while let Some(end) = chunk.iter().position(|&b| b == b'\n') {
            self.take(&chunk[..end]);
            self.end_line();
            chunk = &chunk[end + 1..];
        }
        self.take(chunk);
    }

    fn take(&mut self, bytes: &[u8]) {
        let room = MAX_LINE_BYTES
            .saturating_sub(self.line.len())
            .min(bytes.len());
        self.line.extend_from_slice(&bytes[..room]);
        self.cut += bytes.len() - room;
    }

    fn end_line(&mut self) {
        let mut line = String::from_utf8_lossy(&self.line).into_owned();
        if self.cut > 0 {
            line.push_str(&format!(" [hil: {} more bytes of this line cut]", self.cut));
        }
        let size = (self.line.len() + self.cut + 1) as u64;
        self.line.clear();
        self.cut = 0;
        if let Some(echo) = self.echo.as_mut() {
            if self.forwarded_bytes + size <= FORWARD_LIMIT_BYTES {
                self.forwarded_bytes += size;
                // Our own stderr may be closed: echoing is best effort.
                let _ = writeln!(echo, "{line}");
            } else {
                self.unforwarded_lines += 1;
                self.unforwarded_bytes += size;
            }
        }
        if let Ok(mut tail) = self.tail.lock() {
            if tail.len() == TAIL_LINES {
                tail.pop_front();
            }
            tail.push_back(line);
        }
    }

    /// `bytes` of output were passed over unread.
    pub(crate) fn skipped(&mut self, bytes: u64) {
        self.skipped_bytes += bytes;
        // What follows the jump starts mid-line: it is not a line of its own.
        self.line.clear();
        self.cut = 0;
    }

    /// The child has exited: its last line even without a newline, and how much of its
    /// output was not echoed.
    pub(crate) fn finish(&mut self, log: &Path) {
        if !self.line.is_empty() || self.cut > 0 {
            self.end_line();
        }
        let Some(echo) = self.echo.as_mut() else {
            return;
        };
        let unforwarded = self.unforwarded_bytes + self.skipped_bytes;
        if unforwarded > 0 {
            let _ = writeln!(
                echo,
                "hil: not forwarded: {} lines ({} bytes) beyond the first {} bytes, and {} \
                 bytes unread when the process ended; {} has all of it",
                self.unforwarded_lines,
                self.unforwarded_bytes,
                FORWARD_LIMIT_BYTES,
                self.skipped_bytes,
                log.display()
            );
        }
    }
}

#[cfg(test)]
mod tests;
