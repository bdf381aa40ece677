//! A child's stderr goes straight into its log file, not through a pipe to the
//! supervisor: a child never writes into a pipe whose reader is gone (a SIGKILLed
//! supervisor), so it never fails or panics on a closed stderr. The supervisor follows
//! the file instead, for the last lines of a failed child and for echoing.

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

/// A log file a child writes its stderr to, followed from where this incarnation began.
pub struct Log {
    path: PathBuf,
    tail: Arc<Mutex<VecDeque<String>>>,
    done: Arc<AtomicBool>,
    follower: Option<std::thread::JoinHandle<()>>,
}

impl Log {
    /// Opens (appends to) `path` for a child's stderr and follows it from its current end,
    /// echoing each line to our stderr if `echo`.
    pub fn open(path: &Path, echo: bool) -> Result<(Log, File)> {
        let file = runtime::out_file::append(path)
            .with_context(|| format!("cannot open {}", path.display()))?;
        let start = file.metadata().map(|m| m.len()).unwrap_or(0);
        let tail = Arc::new(Mutex::new(VecDeque::new()));
        let done = Arc::new(AtomicBool::new(false));
        let follower = {
            let (tail, done, path) = (tail.clone(), done.clone(), path.to_path_buf());
            std::thread::spawn(move || follow(&path, start, echo, &tail, &done))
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

/// Reads whole lines appended to `path` after `offset` until `done` (then once more).
fn follow(
    path: &PathBuf,
    offset: u64,
    echo: bool,
    tail: &Mutex<VecDeque<String>>,
    done: &AtomicBool,
) {
    let Ok(mut file) = File::open(path) else {
        return;
    };
    if file.seek(SeekFrom::Start(offset)).is_err() {
        return;
    }
    let mut pending = Vec::new();
    let mut buf = [0u8; 4096];
    loop {
        let finished = done.load(Ordering::Relaxed);
        while let Ok(n) = file.read(&mut buf) {
            if n == 0 {
                break;
            }
            pending.extend_from_slice(&buf[..n]);
        }
        while let Some(end) = pending.iter().position(|&b| b == b'\n') {
            let line = String::from_utf8_lossy(&pending[..end]).into_owned();
            pending.drain(..=end);
            if echo {
                // Our own stderr may be closed: echoing is best effort.
                let _ = writeln!(std::io::stderr(), "{line}");
            }
            if let Ok(mut tail) = tail.lock() {
                if tail.len() == TAIL_LINES {
                    tail.pop_front();
                }
                tail.push_back(line);
            }
        }
        if finished {
            return;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}
