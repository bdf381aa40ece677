//! Lockstep: publish state k, wait for the torque answering k however long it takes
//! (up to a timeout that turns a dead controller into an error), integrate one period.
//! Each step calls exactly what the in-process reference runner calls, in the same
//! order, so the results are bit-identical to it.

use crate::Args;
use crate::ports::Ports;
use crate::report::Outcome;
use anyhow::{Result, bail};
use ipc_types::clock::{now_ns, process_cpu_ns};
use ipc_types::link::{publish, receive};
use ipc_types::messages::{State, Truth, cycle_flags};
use ipc_types::wait::Waited;
use plant::Plant;
use plant::safety::check_torque;
use scenario::Scenario;

pub fn run(
    scenario: &Scenario,
    mut plant: Plant,
    ports: &mut Ports,
    args: &Args,
) -> Result<Outcome> {
    let mut outcome = Outcome::new();
    let dof = plant.dof();
    let timeout_ns = (args.lockstep_timeout * 1e9) as u64;
    let (cpu0, wall0) = (process_cpu_ns(), now_ns());
    ports.announce_start(wall0)?;
    for k in 0..scenario.cycles() {
        let t = scenario.time_of_cycle(k);
        let sent = now_ns();
        publish(
            &ports.state,
            State {
                seq: k,
                stamp_ns: sent,
                t,
                dof: dof as u32,
                flags: 0,
                q: *plant.q(),
                dq: *plant.dq(),
            },
        )?;
        let _ = ports.state_ready.notify();

        let deadline = sent + timeout_ns;
        let torque = match ports.torque_waiter.wait(None, Some(deadline), || {
            while let Some(torque) = receive(&ports.torque)? {
                if torque.answers == k {
                    return Ok(Some(torque));
                }
            }
            Ok(None)
        })? {
            Waited::Ready(torque) => torque,
            Waited::TimedOut => bail!(
                "no torque for cycle {k} within {:.1} s: the controller is stalled or gone",
                args.lockstep_timeout
            ),
            Waited::Interrupted => bail!("interrupted at cycle {k}"),
        };
        let received = now_ns();
        if let Err(why) = check_torque(torque.dof, &torque.u, dof) {
            bail!("controller sent an invalid torque at cycle {k}: {why}");
        }
        let (u, saturated) = plant.saturate(&torque.u);
        let mut flags = 0;
        if saturated {
            flags |= cycle_flags::SATURATED;
            outcome.timing.saturated();
        }
        outcome.timing.on_time(received - sent);
        let truth = Truth {
            seq: k,
            stamp_ns: received,
            t,
            dof: dof as u32,
            flags,
            latency_ns: received - sent,
            qdd: plant.acceleration(t, &u),
            disturbance: plant.disturbance(t),
            applied_u: u,
        };
        publish(&ports.truth, truth)?;
        plant.step_period(t, &u);
        outcome.cycles_run = k + 1;
    }
    outcome.cpu_ns = process_cpu_ns() - cpu0;
    outcome.wall_ns = now_ns() - wall0;
    Ok(outcome)
}
