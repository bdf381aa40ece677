//! The bounds of the supervisor's waits once a run is under way. The process whose end
//! is the run's end (the plant; on a two-host run's controller side, the controller)
//! ends it: what is left then has [`END_GRACE`] to finish, and one that outstays it is
//! stopped (SIGTERM, then SIGKILL) and named, failing the run. A plant that died (a
//! `kill` fault) ends the run at once: the others are given [`PLANT_LOSS_GRACE`] to
//! notice and finish on their own, then stopped. A restarted incarnation that does not
//! say hello within the start-up timeout is stopped and named the same way.

use crate::children::{Children, describe};
use crate::faults::{Action, Fault};
use anyhow::{Result, bail};
use ipc_types::messages::Process;
use std::time::{Duration, Instant};

/// How long children may run on after the run has ended (the monitor writes its
/// recording, summary and figures then).
pub const END_GRACE: Duration = Duration::from_secs(15);
/// How long controller and monitor have to notice a dead plant before they are stopped.
pub const PLANT_LOSS_GRACE: Duration = Duration::from_secs(1);
/// Between SIGTERM and SIGKILL.
pub const STOP_GRACE: Duration = Duration::from_secs(3);

struct Awaited {
    process: Process,
    pid: u32,
    restarted_at_s: f64,
    deadline: Instant,
}

/// Watches for the run's end and for restarted incarnations' hellos.
pub(crate) struct EndWatch {
    ender: Process,
    startup_timeout: Duration,
    awaited: Vec<Awaited>,
    /// When the ender ended, and whether it died rather than ending the run.
    ended: Option<(Instant, bool)>,
}

impl EndWatch {
    pub(crate) fn new(ender: Process, startup_timeout: Duration) -> EndWatch {
        EndWatch {
            ender,
            startup_timeout,
            awaited: Vec::new(),
            ended: None,
        }
    }

    /// A restarted incarnation, which must say hello within the start-up timeout (the
    /// plant's hello is its first cycle, which a restart does not repeat).
    pub(crate) fn restarted(&mut self, process: Process, pid: u32, at_s: f64) {
        if process != Process::Plant {
            self.awaited.push(Awaited {
                process,
                pid,
                restarted_at_s: at_s,
                deadline: Instant::now() + self.startup_timeout,
            });
        }
    }

    /// Checks the bounds after `children` were polled: stops and names what overstayed.
    pub(crate) fn step(
        &mut self,
        children: &mut Children,
        hellos: &[(Process, u32, u32)],
        pending: impl IntoIterator<Item = Fault>,
        run_time_s: f64,
    ) -> Result<()> {
        self.awaited.retain(|a| {
            let greeted = hellos
                .iter()
                .any(|&(p, pid, _)| p == a.process && crate::supervisor::started_by(pid, a.pid));
            let exited = children
                .0
                .iter()
                .any(|r| r.pid == a.pid && r.exited.is_some());
            !greeted && !exited
        });
        if let Some(late) = self.awaited.iter().find(|a| Instant::now() > a.deadline) {
            let what = format!(
                "{} (pid {}), restarted at {:.1} s, did not say hello within {:.0} s",
                late.process,
                late.pid,
                late.restarted_at_s,
                self.startup_timeout.as_secs_f64()
            );
            let how = children.stop(&[late.pid], STOP_GRACE);
            bail!("{what}: stopped it ({how})");
        }
        let restart_pending = pending
            .into_iter()
            .any(|f| f.process == self.ender && f.action == Action::Restart);
        if self.ended.is_none() && !restart_pending && children.live(self.ender).is_none() {
            let last = children.0.iter().rev().find(|r| r.process == self.ender);
            let died = last.is_some_and(|r| r.killed_by_fault);
            if let (true, Some(r)) = (died, last) {
                eprintln!(
                    "hil: {} (pid {}) died ({}) at {run_time_s:.3} s: the run ends",
                    r.process,
                    r.pid,
                    r.exited.as_ref().map_or("ended".to_string(), describe)
                );
            }
            self.ended = Some((Instant::now(), died));
        }
        let Some((at, died)) = self.ended else {
            return Ok(());
        };
        let grace = if died { PLANT_LOSS_GRACE } else { END_GRACE };
        if at.elapsed() <= grace {
            return Ok(());
        }
        let left: Vec<u32> = children
            .0
            .iter()
            .filter(|r| r.exited.is_none())
            .map(|r| r.pid)
            .collect();
        if left.is_empty() {
            return Ok(());
        }
        let names = children.names(&left);
        let how = children.stop(&left, STOP_GRACE);
        if died {
            // Ending them is the supervisor's part of ending the run.
            eprintln!(
                "hil: {names}: stopped after the {} died ({how})",
                self.ender
            );
            return Ok(());
        }
        bail!(
            "{names} still running {:.0} s after the {} ended the run: stopped ({how})",
            grace.as_secs_f64(),
            self.ender
        )
    }
}
