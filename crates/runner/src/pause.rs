//! A stop fault carried out by its own short-lived process (`hil pause`): SIGSTOP, the
//! stop's duration, SIGCONT. It outlives a SIGKILLed supervisor, so a stopped process is
//! always resumed, and then ends on the SIGTERM its supervisor's death sent it.

use anyhow::{Context, Result, anyhow, bail};
use runtime::clock::now_ns;
use std::io::{BufRead, BufReader, Write};
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::sync::mpsc::{Receiver, channel};
use std::time::Duration;

/// A running `hil pause`, seen from the supervisor.
pub struct Pause {
    child: Child,
    pid: u32,
    resumed: Receiver<u64>,
}

impl Pause {
    /// Starts `hil pause` on `pid` for `duration`; returns once the process is stopped,
    /// with the `CLOCK_MONOTONIC` stamp of the SIGSTOP.
    pub fn start(hil: &Path, pid: u32, duration: Duration) -> Result<(Pause, u64)> {
        let mut child = Command::new(hil)
            .args([
                "pause",
                &format!("--pid={pid}"),
                &format!("--for-ns={}", duration.as_nanos()),
            ])
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit())
            .spawn()
            .with_context(|| format!("cannot start {} pause", hil.display()))?;
        let mut lines = BufReader::new(child.stdout.take().expect("stdout is piped")).lines();
        let stopped = stamp(lines.next(), "stopped")?;
        let (tx, resumed) = channel();
        std::thread::spawn(move || {
            if let Ok(ns) = stamp(lines.next(), "resumed") {
                let _ = tx.send(ns);
            }
        });
        Ok((
            Pause {
                child,
                pid,
                resumed,
            },
            stopped,
        ))
    }

    /// The stamp of the SIGCONT, once it was sent.
    pub fn resumed(&mut self) -> Option<u64> {
        self.resumed.try_recv().ok()
    }
}

impl Drop for Pause {
    /// The supervisor is leaving early: resume the process now, not at the stop's end.
    fn drop(&mut self) {
        // SAFETY: kill(2) on the stopped child's pid and on our own helper.
        unsafe {
            libc::kill(self.pid as i32, libc::SIGCONT);
            libc::kill(self.child.id() as i32, libc::SIGKILL);
        }
        let _ = self.child.wait();
    }
}

fn stamp(line: Option<std::io::Result<String>>, what: &str) -> Result<u64> {
    let line = line
        .ok_or_else(|| anyhow!("hil pause ended before the process was {what}"))?
        .context("reading hil pause")?;
    line.strip_prefix(what)
        .and_then(|s| s.trim().parse().ok())
        .ok_or_else(|| anyhow!("hil pause said `{line}` instead of `{what} <ns>`"))
}

/// The helper's side: stops `pid`, waits `duration_ns`, resumes it; prints the stamps of
/// both. The SIGCONT is sent whatever happens to the caller (a supervisor that died, a
/// closed pipe, SIGTERM or SIGINT): only a SIGKILL of this process could skip it.
pub fn carry_out(pid: u32, duration_ns: u64) -> Result<()> {
    if pid == 0 || pid > i32::MAX as u32 {
        bail!("pid {pid} is not a process");
    }
    // Stamped before the signal, for the same reason as a kill's (see the supervisor).
    let stopped = now_ns();
    // SAFETY: kill(2) with a signal constant.
    if unsafe { libc::kill(pid as i32, libc::SIGSTOP) } != 0 {
        bail!(
            "cannot stop process {pid}: {}",
            std::io::Error::last_os_error()
        );
    }
    let mut out = std::io::stdout();
    let _ = writeln!(out, "stopped {stopped}").and_then(|()| out.flush());
    // A signal does not cut the stop short: the sleep resumes until its end.
    runtime::clock::sleep_until_ns(stopped + duration_ns);
    // SAFETY: as above.
    unsafe { libc::kill(pid as i32, libc::SIGCONT) };
    let _ = writeln!(out, "resumed {}", now_ns()).and_then(|()| out.flush());
    Ok(())
}
