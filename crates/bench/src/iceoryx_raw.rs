//! Raw iceoryx2 ping-pong of the framework's messages: the parent publishes `State`, the
//! peer answers with `Torque`, over the framework's own wiring ([`Link`], the run's QoS,
//! `Delivery::DropWhenFull` as in real time) but without the framework's loop around it
//! (no monitor streams, no fault policy, no `Waiter`).
//!
//! - [`RawWait::Spin`]: both sides busy-poll their subscriber.
//! - [`RawWait::Event`]: publish + notify; the other side blocks on its listener, then
//!   receives (and blocks again if the wake-up was stale).
//!
//! The peer loans its reply sample before it waits, so the loan is off its answer's
//! path (docs/REALTIME.md); the parent's timed interval starts before it loans the
//! state, so its loan is counted.

use crate::peer::{PeerRole, Rounds, RunPeerArgs};
use crate::{
    Conditions, LatencyResult, Peer, RawWait, SpinBudget, bench_state, bench_torque, peer_setup,
    signal_ready, time_round_trips, unique_name, wait_for_parent_to_finish, warmup_rounds,
};
use anyhow::{Result, anyhow, bail};
use iceoryx2::port::listener::{Listener, ListenerWaitError};
use ipc_types::messages::{Process, State, Torque};
use ipc_types::services::{CONTROLLER_STATE_BUFFER, PLANT_TORQUE_BUFFER, Wake};
use runtime::link::{Delivery, Ipc, Link, publish, receive};
use std::time::Duration;

/// Run ids of this baseline are `<RUN_ID_PREFIX><pid>-<k>`.
pub const RUN_ID_PREFIX: &str = "bench-raw-";

/// Removes what the run left in `/dev/shm` and `/tmp/iceoryx2` when dropped (declared
/// before the ports, so it runs after they and the killed peer's node are gone).
struct RunCleanup(String);

impl Drop for RunCleanup {
    fn drop(&mut self) {
        let _ = runtime::namespace::remove_dead_nodes(&self.0);
        let _ = runtime::namespace::remove_run_files(&self.0);
    }
}

/// Blocks on `listener` until a notification arrives (no clock read: the timeouts are
/// the kernel's); `Ok(false)` when none came within [`crate::PEER_TIMEOUT`]. Waits in 1 s
/// slices, so a wake-up without a notification only costs another wait.
fn block_on(listener: &Listener<Ipc>) -> Result<bool> {
    let mut empty_slices = 0;
    loop {
        match listener.timed_wait(|_| {}, Duration::from_secs(1)) {
            Ok(0) => {
                empty_slices += 1;
                if empty_slices >= crate::PEER_TIMEOUT.as_secs() {
                    return Ok(false);
                }
            }
            Ok(_) => return Ok(true),
            Err(ListenerWaitError::InterruptSignal) => {}
            Err(e) => return Err(anyhow!("waiting on the event failed: {e:?}")),
        }
    }
}

/// The next sample of `sub`: busy-polled, or, with a `listener`, blocked for on its
/// event (and blocked for again after a stale wake-up). `what` says what was awaited.
fn next<T: runtime::link::Message>(
    sub: &runtime::link::Sub<T>,
    listener: Option<&Listener<Ipc>>,
    what: impl Fn() -> String,
) -> Result<T> {
    let mut budget = SpinBudget::new();
    loop {
        if let Some(sample) = receive(sub)? {
            return Ok(sample);
        }
        match listener {
            None if budget.exhausted() => bail!("{}", what()),
            None => std::hint::spin_loop(),
            Some(listener) if !block_on(listener)? => bail!("{}", what()),
            Some(_) => {}
        }
    }
}

/// Round-trip latency of `n` state/torque ping-pongs over iceoryx2 with `wait`, after
/// [`warmup_rounds`]`(n)` unrecorded ones.
pub fn measure(n: usize, wait: RawWait) -> Result<LatencyResult> {
    let run_id = unique_name(RUN_ID_PREFIX);
    let _cleanup = RunCleanup(run_id.clone());
    let link = Link::open(&run_id, Process::Plant, Delivery::DropWhenFull)?;
    let states = link.publisher::<State>()?;
    let torques = link.subscriber::<Torque>(PLANT_TORQUE_BUFFER)?;
    let events = match wait {
        RawWait::Spin => None,
        RawWait::Event => Some((
            link.notifier(Wake::StateReady)?,
            link.listener(Wake::TorqueReady)?,
        )),
    };
    let conditions = Conditions::apply();
    let mut peer = Peer::spawn(&PeerRole::IceoryxRaw(RunPeerArgs {
        run_id: run_id.clone(),
        wait,
        rounds: Rounds::on_peer_cpu(n),
    }))?;
    let report = peer.wait_ready()?;
    // The peer created its ports before it said ready; a sample sent to a port not yet
    // connected would be lost, so check rather than trust.
    if link.subscribers_of::<State>()? < 1 || link.publishers_of::<Torque>()? < 1 {
        bail!("the iceoryx2 peer said ready but its ports are not connected");
    }

    let timing = time_round_trips(n, |i| {
        publish(&states, bench_state(i))?;
        if let Some((notifier, _)) = &events {
            notifier
                .notify()
                .map_err(|e| anyhow!("notify failed: {e:?}"))?;
        }
        next(&torques, events.as_ref().map(|(_, l)| l), || {
            format!("the iceoryx2 peer did not answer round {i}")
        })
    })?;
    peer.finish()?;
    let how = match wait {
        RawWait::Spin => "both sides busy-poll receive()",
        RawWait::Event => {
            "publish + notify, the other side blocks in Listener::timed_wait then receives"
        }
    };
    Ok(conditions.ping_pong(
        &format!("iceoryx2-{}", wait.as_str()),
        &timing,
        &report,
        n,
        &format!(
            "iceoryx2 pub-sub via runtime::link::Link (DropWhenFull), {how}; peer loans its \
             reply before waiting, parent's loan is inside the timed interval"
        ),
    ))
}

/// The peer: answer every state with its torque.
pub(crate) fn peer(run_id: &str, n: usize, wait: RawWait, cpu: usize) -> Result<()> {
    let report = peer_setup(cpu);
    let link = Link::open(run_id, Process::Controller, Delivery::DropWhenFull)?;
    let states = link.subscriber::<State>(CONTROLLER_STATE_BUFFER)?;
    let torques = link.publisher::<Torque>()?;
    let events = match wait {
        RawWait::Spin => None,
        RawWait::Event => Some((
            link.notifier(Wake::TorqueReady)?,
            link.listener(Wake::StateReady)?,
        )),
    };
    signal_ready(&report)?;
    for i in 1..=(warmup_rounds(n) + n) as u64 {
        let reply = torques
            .loan_uninit()
            .map_err(|e| anyhow!("cannot loan a torque: {e:?}"))?;
        let state = next(&states, events.as_ref().map(|(_, l)| l), || {
            format!("no state for round {i}")
        })?;
        reply
            .write_payload(bench_torque(&state))
            .send()
            .map_err(|e| anyhow!("cannot send a torque: {e:?}"))?;
        if let Some((notifier, _)) = &events {
            notifier
                .notify()
                .map_err(|e| anyhow!("notify failed: {e:?}"))?;
        }
    }
    wait_for_parent_to_finish();
    Ok(())
}
