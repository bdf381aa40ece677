//! Carrying out one scheduled fault on the session's children.

use super::*;

impl Session<'_> {
    pub(super) fn inject(&mut self, fault: Fault, run_time_s: f64) -> Result<()> {
        let mut stamp_ns = now_ns();
        let pid = match fault.action {
            Action::Restart => self.spawn(fault.process)?,
            Action::Kill | Action::Stop { .. } => {
                let running = self.children.live(fault.process).ok_or_else(|| {
                    anyhow!(
                        "fault {}:{}: no live {} to signal",
                        fault.action_name(),
                        fault.process,
                        fault.process
                    )
                })?;
                let pid = running.pid;
                if let Action::Stop { duration_s } = fault.action {
                    // Its own process resumes it, even if we are killed meanwhile.
                    let hil = self.plan.bin_dir.join("hil");
                    let (pause, stopped_ns) =
                        Pause::start(&hil, pid, Duration::from_secs_f64(duration_s))?;
                    self.pauses.push((self.outcome.injected.len(), pause));
                    stamp_ns = stopped_ns;
                } else {
                    running.killed_by_fault = true;
                    // Stamped before the signal: the fault cannot act before it, and a
                    // supervisor preempted after kill(2) would stamp it after the plant
                    // had already seen the controller miss.
                    stamp_ns = now_ns();
                    // SAFETY: kill(2) on our own child's pid.
                    unsafe { libc::kill(pid as i32, libc::SIGKILL) };
                }
                pid
            }
        };
        let cycle = (run_time_s * self.plan.rate_hz) as u64;
        let _ = publish(
            &self.events,
            link::event(
                Process::Supervisor,
                EventKind::FaultInjected,
                cycle,
                run_time_s,
                pid as u64,
            ),
        );
        if self.plan.echo {
            eprintln!(
                "hil: injected {} on {} (pid {pid}) at {run_time_s:.3} s",
                fault.action_name(),
                fault.process
            );
        }
        self.outcome.injected.push(InjectedFault {
            fault,
            pid,
            stamp_ns,
            run_time_s,
            resumed_ns: None,
        });
        Ok(())
    }
}
