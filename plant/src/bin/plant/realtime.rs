//! Real time: tick k at `t0 + k * period` on absolute deadlines, publish state k, accept
//! only the torque answering k before the cycle deadline, and let it act from its
//! arrival instant (the period is integrated in two parts split there), so measured
//! latency acts on the physics as it would on a real robot. Late, stale, non-finite and
//! missing torques go through the fault policy (hold, then brake).

use crate::Args;
use crate::ports::Ports;
use crate::report::Outcome;
use anyhow::Result;
use ipc_types::clock::{now_ns, process_cpu_ns, sleep_then_spin_until_ns};
use ipc_types::link::{publish, receive, termination};
use ipc_types::messages::{EventKind, State, Torque, Truth, cycle_flags, plant_flags};
use ipc_types::wait::Waited;
use plant::safety::{Arrival, Decision, FaultPolicy, HoldThenBrake, check_torque};
use plant::{Joints, MAX_DOF, Plant, cycle};
use scenario::Scenario;

/// Start cycle 0 this long after the handshake, so every peer is settled in its wait.
const START_DELAY_NS: u64 = 5_000_000;

pub fn run(
    scenario: &Scenario,
    mut plant: Plant,
    ports: &mut Ports,
    args: &Args,
) -> Result<Outcome> {
    let mut outcome = Outcome::new();
    let dof = plant.dof();
    let period_ns = (1e9 / scenario.run.rate_hz).round() as u64;
    let deadline_ns = ((scenario.plant.safety.deadline_fraction * period_ns as f64) as u64).max(1);
    let spin_ns = args.tick_spin_us * 1000;
    let mut policy = HoldThenBrake::from_config(&scenario.plant.safety);
    for &id in &ports.announced_controllers {
        policy.controller_announced(id);
    }

    let mut applied: Joints = [0.0; MAX_DOF];
    let mut last_controller: Option<u64> = None;
    let t0 = now_ns() + START_DELAY_NS;
    let cpu0 = process_cpu_ns();
    ports.announce_start(t0)?;

    for k in 0..scenario.cycles() {
        if termination::requested() {
            outcome.aborted = Some(format!("interrupted at cycle {k}"));
            break;
        }
        let tick = t0 + k * period_ns;
        if now_ns() > tick + period_ns {
            // The plant itself was stalled (e.g. SIGSTOP): keep the cycle count, run late.
            outcome.overruns += 1;
        }
        // Loaned before the tick, so publishing at the tick is only the write and the send.
        let state_sample = ports
            .state
            .loan_uninit()
            .map_err(|e| anyhow::anyhow!("cannot loan a state sample: {e:?}"))?;
        sleep_then_spin_until_ns(tick, spin_ns);
        if let Some(id) = ports.poll_announcements()? {
            policy.controller_announced(id);
        }

        let t = scenario.time_of_cycle(k);
        let braked_flag = if plant.braked() {
            plant_flags::BRAKED
        } else {
            0
        };
        let sent = now_ns();
        state_sample
            .write_payload(State {
                seq: k,
                stamp_ns: sent,
                t,
                dof: dof as u32,
                flags: braked_flag,
                q: *plant.q(),
                dq: *plant.dq(),
            })
            .send()
            .map_err(|e| anyhow::anyhow!("cannot send state: {e:?}"))?;
        let _ = ports.state_ready.notify();

        let mut flags = 0u32;
        let mut stale = 0u64;
        let waited = ports.torque_waiter.wait(
            None,
            Some(cycle::deadline(tick, sent, deadline_ns)),
            || {
                while let Some(torque) = receive(&ports.torque)? {
                    if torque.answers == k {
                        return Ok(Some(torque));
                    }
                    if torque.answers < k {
                        stale += 1;
                    }
                }
                Ok(None)
            },
        )?;
        let arrived_ns = now_ns();
        if stale > 0 {
            flags |= cycle_flags::STALE_REJECTED;
            outcome.timing.stale(stale);
            outcome.keep(ports.event(EventKind::StaleTorque, k, t, stale)?);
        }
        let torque: Option<Torque> = match waited {
            Waited::Ready(torque) => match check_torque(torque.dof, &torque.u, dof) {
                Ok(()) => Some(torque),
                Err(why) => {
                    let (flag, kind) = match why {
                        plant::safety::Rejection::NonFinite { .. } => {
                            outcome.timing.nonfinite();
                            (cycle_flags::NONFINITE_REJECTED, EventKind::NonFiniteTorque)
                        }
                        plant::safety::Rejection::WrongDof { .. } => {
                            outcome.timing.malformed();
                            (cycle_flags::MALFORMED_REJECTED, EventKind::NonFiniteTorque)
                        }
                    };
                    flags |= flag;
                    outcome.keep(ports.event(kind, k, t, torque.dof as u64)?);
                    None
                }
            },
            Waited::TimedOut => None,
            Waited::Interrupted => {
                outcome.aborted = Some(format!("interrupted at cycle {k}"));
                break;
            }
        };

        let arrival = match torque {
            Some(torque) => {
                if last_controller.is_some_and(|id| id != torque.controller_id) {
                    outcome.keep(ports.event(
                        EventKind::ControllerChanged,
                        k,
                        t,
                        torque.controller_id >> 32,
                    )?);
                }
                last_controller = Some(torque.controller_id);
                Arrival::OnTime {
                    controller_id: torque.controller_id,
                }
            }
            None => Arrival::Missed,
        };
        let misses_before = outcome.timing.current_miss_run();
        let decision = policy.decide(arrival);
        match arrival {
            Arrival::OnTime { .. } => {
                outcome.timing.on_time(arrived_ns - sent);
                if misses_before > 0 {
                    outcome.keep(ports.event(EventKind::DeadlineRecovered, k, t, misses_before)?);
                }
            }
            Arrival::Missed => {
                flags |= cycle_flags::MISSED;
                outcome.timing.missed();
                if misses_before == 0 {
                    outcome.keep(ports.event(EventKind::DeadlineMissed, k, t, 1)?);
                }
            }
        }

        // The torque of the previous cycle acts until the new one arrives.
        let previous = applied;
        let acting = cycle::apply(
            &mut plant,
            decision,
            torque.as_ref().map(|t| &t.u),
            (arrived_ns - sent) as f64 * 1e-9,
            &previous,
        );
        applied = acting.torque;
        if acting.saturated {
            flags |= cycle_flags::SATURATED;
            outcome.timing.saturated();
        }
        match decision {
            Decision::Rearm => outcome.keep(ports.event(EventKind::Rearmed, k, t, 0)?),
            Decision::EngageBrake => {
                outcome.timing.set_safe_stop();
                outcome.keep(ports.event(EventKind::BrakeEngaged, k, t, misses_before + 1)?);
            }
            _ => {}
        }
        if plant.braked() {
            flags |= cycle_flags::BRAKED;
        }

        let truth = Truth {
            seq: k,
            stamp_ns: now_ns(),
            t,
            dof: dof as u32,
            flags,
            latency_ns: if matches!(arrival, Arrival::OnTime { .. }) {
                arrived_ns - sent
            } else {
                0
            },
            qdd: plant.acceleration(t, &applied),
            disturbance: plant.disturbance(t),
            applied_u: applied,
        };
        publish(&ports.truth, truth)?;

        cycle::integrate(&mut plant, t, &previous, &acting);
        outcome.cycles_run = k + 1;
    }
    outcome.cpu_ns = process_cpu_ns() - cpu0;
    outcome.wall_ns = now_ns().saturating_sub(t0);
    Ok(outcome)
}
