//! The bridge on the controller's host. To the controller it is the plant: it
//! publishes the states (and wakes the controller on them), the plant's announcements
//! and events, and carries the torques, the telemetry and the controller's
//! announcements and events back. It measures how long this host held each cycle,
//! from the state's arrival to the torque's departure, and sends that with the torque.
//!
//! When the link comes back after a partition it repeats the controller's hello: the
//! braked plant re-arms only for a controller that announced itself, and this one is
//! alive and was never at fault.

use crate::link::{self, Identity, PeerWatch, Wire};
use crate::local::{self, BridgeEvents, Crossings, Ts};
use crate::wire::{Frame, NO_RESIDENCE, Side};
use anyhow::{Result, bail};
use iceoryx2::port::notifier::Notifier;
use ipc_types::messages::{
    Announce, AnnounceKind, Event, EventKind, Process, State, Telemetry, Torque,
};
use ipc_types::services::{CONTROL_HISTORY, PLANT_TORQUE_BUFFER, Wake};
use runtime::clock::now_ns;
use runtime::link::{Link, Pub, Sub, publish, receive};
use runtime::namespace::PeerState;
use runtime::transport::monitoring::Incoming;
use runtime::two_host::BridgeArgs;
use runtime::wait::{WaitOutcome, WaitStrategy, Waiter};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, OnceLock};
use std::time::{Duration, Instant};

/// What the controller's host receives from the plant's, published here.
struct Local {
    state: Pub<State, Ts>,
    control: Pub<Announce, Ts>,
    events: Pub<Event, Ts>,
    state_ready: Notifier<Ts>,
}

struct Inbound {
    watch: PeerWatch,
    local: OnceLock<Local>,
    arrivals: Crossings,
    run_end: AtomicBool,
    /// The local controller's last hello, repeated when the link comes back.
    controller_hello: Mutex<Option<Announce>>,
    events: OnceLock<Arc<BridgeEvents>>,
    wire: OnceLock<Arc<Wire>>,
}

impl Inbound {
    fn on_bytes(&self, bytes: &[u8]) {
        let Some(link::Arrived {
            arrival_ns: arrival,
            frame,
            restored_after_ns,
        }) = self.watch.arrive(bytes, Side::Controller)
        else {
            return;
        };
        if let Some(silence) = restored_after_ns {
            if let Some(events) = self.events.get() {
                events.raise(EventKind::PeerBridgeRestored, silence);
            }
            let hello = *self.controller_hello.lock().expect("hello lock");
            if let (Some(hello), Some(wire)) = (hello, self.wire.get()) {
                wire.send(&Frame::Announce(hello));
            }
        }
        let Some(local) = self.local.get() else {
            if let Frame::Hello(hello) = frame {
                *self.watch.hello.lock().expect("hello lock") = Some(hello);
            }
            return;
        };
        let _ = match frame {
            Frame::Hello(hello) => {
                *self.watch.hello.lock().expect("hello lock") = Some(hello);
                Ok(())
            }
            Frame::State(state) => {
                self.arrivals.put(state.seq, arrival);
                if let Some(events) = self.events.get() {
                    events.last_seq.store(state.seq, Ordering::Relaxed);
                }
                let sent = publish(&local.state, state);
                let _ = local.state_ready.notify();
                sent
            }
            Frame::Announce(a) => {
                if a.process == Process::Plant as u32 && a.kind == AnnounceKind::RunEnd as u32 {
                    self.run_end.store(true, Ordering::Release);
                }
                publish(&local.control, a)
            }
            Frame::Event(e) => publish(&local.events, e),
            Frame::Heartbeat { .. } | Frame::Torque { .. } | Frame::Telemetry(_) => Ok(()),
        };
    }
}

pub struct Outcome {
    pub wire: Arc<Wire>,
    pub watch: PeerWatch,
    pub events: Vec<ipc_types::messages::EventRecord>,
}

pub fn run(args: &BridgeArgs, me: Identity, delays: Vec<crate::delay::Window>) -> Result<Outcome> {
    let run_id = &args.run.run_id;
    let lossless = args.run.mode == runtime::cli::Mode::Lockstep;
    let endpoint = args
        .link
        .connect
        .clone()
        .or_else(|| args.link.listen.clone())
        .unwrap_or_default();
    let session = zenoh::Wait::wait(zenoh::open(link::config(&args.link)?))
        .map_err(|e| anyhow::anyhow!("cannot open the zenoh session at {endpoint}: {e}"))?;
    let wire = Arc::new(Wire::new(
        &session,
        run_id,
        Side::Controller,
        lossless,
        delays,
    )?);
    // The local ports exist before the handshake ends: the peer forwards as soon as it
    // has heard us, and nothing it sends may find this side without its publishers.
    let link_ts = local::open(run_id, args.run.mode.delivery())?;
    let torques: Sub<Torque, Ts> = link_ts.subscriber(PLANT_TORQUE_BUFFER)?;
    // In lockstep the controller batches its telemetry; the far side's monitor gets it
    // one by one (the network carries frames, not batches).
    let telemetry: Incoming<Telemetry, Ts> = Incoming::open(&link_ts, 1024, true)?;
    let control_in: Sub<Announce, Ts> = link_ts.subscriber(CONTROL_HISTORY)?;
    let events_in: Sub<Event, Ts> = link_ts.subscriber(1024)?;
    let events = Arc::new(BridgeEvents::new(&link_ts, me.rate_hz)?);
    let inbound = Arc::new(Inbound {
        watch: PeerWatch::new(),
        local: OnceLock::new(),
        arrivals: Crossings::new(),
        run_end: AtomicBool::new(false),
        controller_hello: Mutex::new(None),
        events: OnceLock::new(),
        wire: OnceLock::new(),
    });
    let _ = inbound.local.set(Local {
        state: link_ts.publisher()?,
        control: link_ts.publisher()?,
        events: link_ts.publisher()?,
        state_ready: link_ts.notifier(Wake::StateReady)?,
    });
    let _ = inbound.events.set(events.clone());
    let _ = inbound.wire.set(wire.clone());
    let receiver = inbound.clone();
    let subscriber = zenoh::Wait::wait(
        session
            .declare_subscriber(runtime::two_host::key(run_id, "**"))
            .callback(move |sample| receiver.on_bytes(&sample.payload().to_bytes())),
    )
    .map_err(|e| anyhow::anyhow!("cannot subscribe to the run's keys: {e}"))?;
    let peer_timeout = Duration::from_secs_f64(args.link.peer_timeout);
    link::handshake(&wire, &inbound.watch, &me, &endpoint, peer_timeout)?;
    runtime::say!("hil-bridge: connected to the plant's host at {endpoint}");
    let local = inbound.local.get().expect("set above");
    publish(
        &local.control,
        runtime::link::announce(Process::Bridge, AnnounceKind::Hello, me.instance_id, 0),
    )?;
    let waiter: Waiter<Ts> = Waiter::new(
        WaitStrategy::Event,
        link_ts.listener(Wake::TorqueReady)?,
        0,
        runtime::margin::WakeMargin::new(runtime::margin::MarginMode::Fixed, 0),
    );
    let result = forward(
        args,
        &link_ts,
        &wire,
        &inbound,
        &events,
        &torques,
        &telemetry,
        &control_in,
        &events_in,
        &waiter,
    );
    let kept = events.kept.lock().expect("events lock").clone();
    drop(subscriber);
    result?;
    let watch = Arc::try_unwrap(inbound)
        .ok()
        .map(|i| i.watch)
        .unwrap_or_else(PeerWatch::new);
    Ok(Outcome {
        wire,
        watch,
        events: kept,
    })
}

#[allow(clippy::too_many_arguments)]
fn forward(
    args: &BridgeArgs,
    link_ts: &Link<Ts>,
    wire: &Wire,
    inbound: &Inbound,
    events: &BridgeEvents,
    torques: &Sub<Torque, Ts>,
    telemetry: &Incoming<Telemetry, Ts>,
    control_in: &Sub<Announce, Ts>,
    events_in: &Sub<Event, Ts>,
    waiter: &Waiter<Ts>,
) -> Result<()> {
    let heartbeat_ns = args.link.heartbeat_ms.max(1) * 1_000_000;
    let silence_ns = (args.link.peer_silence * 1e9) as u64;
    let peer_timeout_ns = (args.link.peer_timeout * 1e9) as u64;
    let mut last_heartbeat = 0;
    let mut goodbye = false;
    let mut controller_gone: Option<Instant> = None;
    let mut last_peer_check = Instant::now();
    loop {
        match waiter.wait(None, Some(now_ns() + heartbeat_ns), || receive(torques))? {
            WaitOutcome::Ready(torque) => {
                let residence_ns =
                    inbound
                        .arrivals
                        .get(torque.answers)
                        .map_or(NO_RESIDENCE, |arrival| {
                            now_ns()
                                .saturating_sub(arrival)
                                .min(u64::from(u32::MAX - 1)) as u32
                        });
                wire.send(&Frame::Torque {
                    torque,
                    residence_ns,
                });
            }
            WaitOutcome::Interrupted => bail!("interrupted"),
            WaitOutcome::TimedOut | WaitOutcome::PeerClosed => {}
        }
        // Telemetry before announcements: the goodbye must follow the last cycle's.
        telemetry.drain(|m| {
            wire.send(&Frame::Telemetry(*m));
        })?;
        while let Some(a) = receive(control_in)? {
            if a.process == Process::Controller as u32 {
                wire.send(&Frame::Announce(a));
                match AnnounceKind::from_u32(a.kind) {
                    Some(AnnounceKind::Hello) => {
                        *inbound.controller_hello.lock().expect("hello lock") = Some(a);
                        goodbye = false;
                    }
                    Some(AnnounceKind::Goodbye) => goodbye = true,
                    _ => {}
                }
            }
            if a.process == Process::Plant as u32 && a.kind == AnnounceKind::Started as u32 {
                wire.t0_ns.store(a.stamp_ns, Ordering::Relaxed);
            }
        }
        while let Some(e) = receive(events_in)? {
            if e.source == Process::Controller as u32 {
                wire.send(&Frame::Event(e));
            }
        }
        let now = now_ns();
        if now.saturating_sub(last_heartbeat) >= heartbeat_ns {
            wire.send(&Frame::Heartbeat { count: 0 });
            last_heartbeat = now;
        }
        if let Some(silent) = inbound.watch.newly_silent(now, silence_ns) {
            events.raise(EventKind::PeerBridgeLost, silent);
        }
        let run_end = inbound.run_end.load(Ordering::Acquire);
        if run_end && goodbye {
            // Let the goodbye cross before the session closes.
            std::thread::sleep(Duration::from_millis(50));
            return Ok(());
        }
        if last_peer_check.elapsed() > Duration::from_millis(100) {
            last_peer_check = Instant::now();
            match runtime::namespace::peer(link_ts.run_id(), Process::Controller)? {
                PeerState::Alive(_) => controller_gone = None,
                PeerState::Dead(_) | PeerState::Absent => {
                    let since = *controller_gone.get_or_insert_with(Instant::now);
                    // A killed controller may be restarted; after the run's end, or a
                    // long silence of the plant's host, nobody is left to serve.
                    let silent =
                        now.saturating_sub(inbound.watch.last_heard_ns.load(Ordering::Acquire));
                    if since.elapsed() > Duration::from_secs(1)
                        && (run_end || silent > peer_timeout_ns)
                    {
                        return Ok(());
                    }
                }
            }
        }
    }
}
