//! Clocked real time: tick k at `t0 + k * period` on absolute `CLOCK_MONOTONIC` times,
//! publish state k, wait for the torque answering k until the cycle's deadline (the
//! node's rule), and close the cycle with whatever arrived in time: the node holds,
//! brakes or applies. The transport waits as it was configured (sleep, spin, hybrid).

use super::{RunEnd, Schedule, publish_closed};
use crate::clock::{now_ns, sleep_then_spin_until_ns};
use crate::margin::{MarginMode, WakeMargin};
use crate::node::{AnswerWait, CycleInput, PlantCycle, UnmatchedTorques};
use crate::termination;
use crate::transport::PlantPort;
use crate::wait::WaitOutcome;
use anyhow::Result;

/// The longest wait past a deadline for a torque sent by it (the return hop).
const MAX_GRACE_NS: u64 = 50_000;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Clocked {
    /// Sleep until this long before each tick, then spin: the kernel's wake-up jitter
    /// is traded for a short, bounded spin (the cap of the adaptive margin).
    pub tick_spin_ns: u64,
    pub margin: MarginMode,
    /// Cycle 0 starts this long after the schedule does, so every peer is settled in
    /// its wait.
    pub start_delay_ns: u64,
}

impl Default for Clocked {
    fn default() -> Self {
        Clocked {
            tick_spin_ns: 60_000,
            margin: MarginMode::Adaptive,
            start_delay_ns: 5_000_000,
        }
    }
}

impl Schedule for Clocked {
    fn run<N: PlantCycle, P: PlantPort>(&self, node: &mut N, port: &mut P) -> Result<RunEnd> {
        let period_ns = node.period_ns();
        let grace_ns = (period_ns / 20).min(MAX_GRACE_NS);
        let mut tick_margin = WakeMargin::new(self.margin, self.tick_spin_ns);
        let t0 = now_ns() + self.start_delay_ns;
        port.started(t0)?;
        let mut end = RunEnd {
            cycles_run: 0,
            interrupted: false,
            stopped: None,
            started_ns: t0,
            ended_ns: t0,
        };
        for k in 0..node.cycles() {
            if termination::requested() {
                end.interrupted = true;
                break;
            }
            let tick_ns = t0 + k * period_ns;
            if now_ns() > tick_ns + period_ns {
                // The plant itself was stalled (a paused VM, a stop fault): it keeps the
                // cycle count and runs late.
                node.overrun();
            }
            port.prepare()?;
            if let Some(overslept) = sleep_then_spin_until_ns(tick_ns, tick_margin.ns()) {
                // Waking this much before the tick would have been just in time.
                tick_margin.observe(overslept);
            }
            port.poll_announced(&mut |id| node.controller_announced(id))?;

            let sent_ns = now_ns();
            port.send_state(node.state(k, sent_ns))?;
            let deadline_ns = node.deadline(tick_ns, sent_ns);
            let mut unmatched = UnmatchedTorques::default();
            // A torque sent by the deadline is on time however late it is seen: wait a
            // little past the deadline for the hop back, and let the node judge the stamp.
            let until_ns = deadline_ns + grace_ns;
            let answer = match port.wait_answer(AnswerWait {
                seq: k,
                until_ns,
                unmatched: &mut unmatched,
            })? {
                WaitOutcome::Ready(answer) => Some(answer),
                WaitOutcome::TimedOut | WaitOutcome::PeerClosed => None,
                WaitOutcome::Interrupted => {
                    end.interrupted = true;
                    break;
                }
            };
            let closed = node.finish(&CycleInput {
                k,
                tick_ns,
                sent_ns,
                deadline_ns: Some(deadline_ns),
                answer,
                unmatched,
                plant_stall_ns: port.take_stall_ns(),
            });
            if publish_closed(port, &closed, k, &mut end)? {
                break;
            }
        }
        end.ended_ns = now_ns();
        Ok(end)
    }
}
