//! Lockstep: publish state k, wait for the torque answering k however long it takes (up
//! to a timeout that turns a dead controller into an error, never a hang), close the
//! cycle. No clock enters the physics, so the run is a pure function of the scenario:
//! the same over every transport, bit for bit.

use super::{RunEnd, Schedule, publish_closed};
use crate::clock::now_ns;
use crate::node::{AnswerWait, CycleInput, PlantCycle, UnmatchedTorques};
use crate::termination;
use crate::transport::PlantPort;
use crate::wait::WaitOutcome;
use anyhow::{Result, bail};
use std::time::Duration;

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Lockstep {
    /// No answer within this long means the controller is stalled or gone.
    pub timeout: Duration,
}

impl Lockstep {
    /// Why no torque answered cycle `k` within the timeout: a controller answering
    /// cycles the plant has not sent breaks the contract, one that sent nothing is
    /// stalled or gone.
    fn no_answer(&self, k: u64, unmatched: &UnmatchedTorques) -> String {
        let within = format!(
            "no torque for cycle {k} within {:.1} s",
            self.timeout.as_secs_f64()
        );
        let future = unmatched.future;
        if future.count > 0 {
            format!(
                "{within}: the controller answered cycle {} instead, a state not sent yet \
                 ({} such torques; a torque's `answers` is the `seq` of the state it answers)",
                future.furthest, future.count
            )
        } else {
            format!("{within}: the controller is stalled or gone")
        }
    }
}

impl Schedule for Lockstep {
    fn run<N: PlantCycle, P: PlantPort>(&self, node: &mut N, port: &mut P) -> Result<RunEnd> {
        let timeout_ns = u64::try_from(self.timeout.as_nanos()).unwrap_or(u64::MAX);
        let started_ns = now_ns();
        port.started(started_ns)?;
        let mut end = RunEnd {
            cycles_run: 0,
            interrupted: false,
            stopped: None,
            started_ns,
            ended_ns: started_ns,
        };
        for k in 0..node.cycles() {
            if termination::requested() {
                end.interrupted = true;
                break;
            }
            let sent_ns = now_ns();
            port.send_state(node.state(k, sent_ns))?;
            let mut unmatched = UnmatchedTorques::default();
            let until_ns = sent_ns.saturating_add(timeout_ns);
            let answer = match port.wait_answer(AnswerWait {
                seq: k,
                until_ns,
                unmatched: &mut unmatched,
            })? {
                WaitOutcome::Ready(answer) => answer,
                WaitOutcome::TimedOut => bail!("{}", self.no_answer(k, &unmatched)),
                WaitOutcome::PeerClosed => bail!("the controller left at cycle {k}"),
                WaitOutcome::Interrupted => {
                    end.interrupted = true;
                    break;
                }
            };
            let closed = node.finish(&CycleInput {
                k,
                tick_ns: sent_ns,
                sent_ns,
                deadline_ns: None,
                answer: Some(answer),
                unmatched,
                plant_stall_ns: 0,
            });
            if publish_closed(port, &closed, k, &mut end)? {
                break;
            }
        }
        end.ended_ns = now_ns();
        Ok(end)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::node::{ControllerCycle, ControllerReply, CycleOutcome};
    use crate::transport::direct::Direct;
    use ipc_types::messages::{State, Telemetry, Torque, Truth};

    /// A plant node that only counts the cycles it closes.
    #[derive(Default)]
    struct CountingPlant {
        closed: u64,
        future_seen: u32,
    }

    impl PlantCycle for CountingPlant {
        fn cycles(&self) -> u64 {
            3
        }
        fn period_ns(&self) -> u64 {
            1_000_000
        }
        fn state(&self, k: u64, stamp_ns: u64) -> State {
            State {
                seq: k,
                stamp_ns,
                ..Default::default()
            }
        }
        fn deadline(&self, tick_ns: u64, _sent_ns: u64) -> u64 {
            tick_ns
        }
        fn finish(&mut self, input: &CycleInput) -> CycleOutcome<'_> {
            self.closed += 1;
            self.future_seen += input.unmatched.future.count;
            CycleOutcome {
                truth: Truth::default(),
                events: &[],
                stop: None,
            }
        }
        fn controller_announced(&mut self, _controller_id: u64) {}
        fn overrun(&mut self) {}
    }

    /// A controller answering state `k` as if it were `k + ahead`.
    struct AnsweringAhead {
        ahead: u64,
    }

    impl ControllerCycle for AnsweringAhead {
        fn answer(&mut self, state: &State, received_ns: u64) -> ControllerReply {
            ControllerReply {
                torque: Torque {
                    answers: state.seq + self.ahead,
                    received_ns,
                    ..Default::default()
                },
                telemetry: Telemetry::default(),
            }
        }
    }

    fn run(ahead: u64) -> (Result<RunEnd>, CountingPlant) {
        let mut plant = CountingPlant::default();
        let mut port = Direct::new(AnsweringAhead { ahead }, ());
        let schedule = Lockstep {
            timeout: Duration::from_millis(10),
        };
        (schedule.run(&mut plant, &mut port), plant)
    }

    #[test]
    fn a_torque_answering_a_future_cycle_fails_the_run_saying_so() {
        let (end, plant) = run(1);
        let message = end.unwrap_err().to_string();
        assert!(
            message.contains("the controller answered cycle 1 instead, a state not sent yet"),
            "{message}"
        );
        assert!(!message.contains("stalled or gone"), "{message}");
        assert_eq!(plant.closed, 0);
        // A controller that answers in order runs every cycle.
        let (end, plant) = run(0);
        assert_eq!(end.unwrap().cycles_run, 3);
        assert_eq!((plant.closed, plant.future_seen), (3, 0));
    }
}
