//! The supervisor's children: each process it started, its log and how it ended; and
//! the guarantee that none outlives the run (killed when dropped, on every path).

use crate::logs::Log;
use ipc_types::messages::Process;
use std::process::{Child, ExitStatus};
use std::time::{Duration, Instant};

pub(crate) struct Running {
    pub(crate) process: Process,
    pub(crate) child: Child,
    pub(crate) pid: u32,
    /// Killed on purpose: its death does not fail the run.
    pub(crate) killed_by_fault: bool,
    pub(crate) log: Log,
    pub(crate) exited: Option<ExitStatus>,
}

/// Kills every child still running when dropped (error paths, panics).
pub(crate) struct Children(pub(crate) Vec<Running>);

impl Drop for Children {
    fn drop(&mut self) {
        for r in self.0.iter_mut().filter(|r| r.exited.is_none()) {
            let _ = r.child.kill();
            let _ = r.child.wait();
        }
    }
}

impl Children {
    pub(crate) fn live(&mut self, process: Process) -> Option<&mut Running> {
        self.0
            .iter_mut()
            .rev()
            .find(|r| r.process == process && r.exited.is_none())
    }

    /// Asks live children to stop (SIGTERM, and SIGCONT so a stopped one hears it), then
    /// kills what is left after `grace`.
    pub(crate) fn stop_all(&mut self, grace: Duration) {
        for r in self.0.iter().filter(|r| r.exited.is_none()) {
            // SAFETY: plain kill(2) on our own child's pid.
            unsafe {
                libc::kill(r.pid as i32, libc::SIGTERM);
                libc::kill(r.pid as i32, libc::SIGCONT);
            }
        }
        let start = Instant::now();
        while start.elapsed() < grace && self.0.iter_mut().any(|r| r.poll().is_none()) {
            std::thread::sleep(Duration::from_millis(5));
        }
        for r in self.0.iter_mut().filter(|r| r.exited.is_none()) {
            let _ = r.child.kill();
            r.exited = r.child.wait().ok();
        }
    }
}

impl Children {
    /// "controller (pid 12), monitor (pid 13)" for `pids`.
    pub(crate) fn names(&self, pids: &[u32]) -> String {
        self.0
            .iter()
            .filter(|r| pids.contains(&r.pid))
            .map(|r| format!("{} (pid {})", r.process, r.pid))
            .collect::<Vec<_>>()
            .join(", ")
    }

    /// Stops the children `pids` on purpose (their end does not fail the run): SIGTERM
    /// (and SIGCONT, so a stopped one hears it), SIGKILL for what is left after `grace`.
    /// Their exits are left for the next poll to record. Says which signals it took.
    pub(crate) fn stop(&mut self, pids: &[u32], grace: Duration) -> &'static str {
        let mut stopping: Vec<&mut Running> = self
            .0
            .iter_mut()
            .filter(|r| r.exited.is_none() && pids.contains(&r.pid))
            .collect();
        for r in stopping.iter_mut() {
            r.killed_by_fault = true;
            // SAFETY: plain kill(2) on our own child's pid, not yet reaped.
            unsafe {
                libc::kill(r.pid as i32, libc::SIGTERM);
                libc::kill(r.pid as i32, libc::SIGCONT);
            }
        }
        let start = Instant::now();
        let ended = |r: &mut Running| r.child.try_wait().ok().flatten().is_some();
        while start.elapsed() < grace && !stopping.iter_mut().all(|r| ended(r)) {
            std::thread::sleep(Duration::from_millis(5));
        }
        let mut killed = false;
        for r in stopping.iter_mut() {
            if !ended(r) {
                killed = true;
                let _ = r.child.kill();
                let _ = r.child.wait();
            }
        }
        if killed {
            "SIGTERM, then SIGKILL"
        } else {
            "SIGTERM"
        }
    }
}

impl Running {
    pub(crate) fn poll(&mut self) -> Option<ExitStatus> {
        if self.exited.is_none() {
            self.exited = self.child.try_wait().ok().flatten();
            if self.exited.is_some() {
                self.log.close();
            }
        }
        self.exited
    }
}

pub(crate) fn describe(status: &ExitStatus) -> String {
    use std::os::unix::process::ExitStatusExt;
    match (status.code(), status.signal()) {
        (Some(code), _) => format!("exit status {code}"),
        (None, Some(sig)) => format!("killed by signal {sig}"),
        _ => "unknown end".to_string(),
    }
}
