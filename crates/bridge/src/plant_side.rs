//! The bridge on the plant's host. To the plant and the monitor it is the controller's
//! side of the run: it subscribes to the states (so the plant's handshake counts it as
//! the controller's port) and publishes the torques, the telemetry, the controller's
//! announcements and events as they arrive from the other host. It creates those ports
//! only once the peer's bridge answered and the remote controller said hello, so the
//! plant cannot start cycle 0 against an empty wire.
//!
//! The network's share of each cycle is measured here: the state's departure from this
//! bridge to its torque's arrival back, minus the controller host's residence, which
//! the torque frame carries (each side measures on its own clock).

use crate::link::{self, Identity, PeerWatch, Wire};
use crate::local::{self, BridgeEvents, Crossings, Ts};
use crate::wire::{Frame, NO_RESIDENCE, Side};
use anyhow::{Result, bail};
use hdrhistogram::Histogram;
use iceoryx2::port::notifier::Notifier;
use ipc_types::messages::{Announce, AnnounceKind, Event, EventKind, Process, State};
use ipc_types::services::{CONTROL_HISTORY, MONITOR_BUFFER, Wake};
use runtime::clock::now_ns;
use runtime::link::{Link, Pub, Sub, publish, receive};
use runtime::namespace::PeerState;
use runtime::timing::LatencyUs;
use runtime::two_host::{BridgeArgs, NetworkShare};
use runtime::wait::{WaitOutcome, WaitStrategy, Waiter};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, OnceLock};
use std::time::{Duration, Instant};

/// What the plant's host receives from the controller's, published here.
struct Local {
    torque: Pub<ipc_types::messages::Torque, Ts>,
    telemetry: Pub<ipc_types::messages::Telemetry, Ts>,
    control: Pub<Announce, Ts>,
    events: Pub<Event, Ts>,
    torque_ready: Notifier<Ts>,
}

/// Three histograms of a cycle's crossing, in ns.
struct Share {
    round_trip: Histogram<u64>,
    controller_host: Histogram<u64>,
    network: Histogram<u64>,
}

/// The receiving half: runs in zenoh's thread, one frame at a time.
struct Inbound {
    watch: PeerWatch,
    local: OnceLock<Local>,
    /// Frames that arrived before the local ports existed, published when they do.
    pending: Mutex<Vec<Frame>>,
    departures: Crossings,
    share: Mutex<Share>,
    controller_hello: AtomicBool,
    controller_goodbye: AtomicBool,
    events: OnceLock<Arc<BridgeEvents>>,
}

impl Inbound {
    fn on_bytes(&self, bytes: &[u8]) {
        let Some(link::Arrived {
            arrival_ns: arrival,
            frame,
            restored_after_ns,
        }) = self.watch.arrive(bytes, Side::Plant)
        else {
            return;
        };
        if let Some(silence) = restored_after_ns
            && let Some(events) = self.events.get()
        {
            events.raise(EventKind::PeerBridgeRestored, silence);
        }
        match frame {
            Frame::Hello(hello) => *self.watch.hello.lock().expect("hello lock") = Some(hello),
            Frame::Heartbeat { .. } | Frame::State(_) => {}
            Frame::Torque {
                torque,
                residence_ns,
            } => {
                if let Some(departure) = self.departures.get(torque.answers)
                    && residence_ns != NO_RESIDENCE
                {
                    let round_trip = arrival.saturating_sub(departure);
                    let residence = u64::from(residence_ns);
                    let mut share = self.share.lock().expect("share lock");
                    share.round_trip.saturating_record(round_trip.max(1));
                    share.controller_host.saturating_record(residence.max(1));
                    share
                        .network
                        .saturating_record(round_trip.saturating_sub(residence).max(1));
                }
                self.deliver(Frame::Torque {
                    torque,
                    residence_ns,
                });
            }
            Frame::Announce(a) => {
                if a.process == Process::Controller as u32 {
                    match AnnounceKind::from_u32(a.kind) {
                        Some(AnnounceKind::Hello) => {
                            self.controller_hello.store(true, Ordering::Release)
                        }
                        Some(AnnounceKind::Goodbye) => {
                            self.controller_goodbye.store(true, Ordering::Release)
                        }
                        _ => {}
                    }
                }
                self.deliver(frame);
            }
            Frame::Telemetry(_) | Frame::Event(_) => self.deliver(frame),
        }
    }

    fn deliver(&self, frame: Frame) {
        let pending = self.pending.lock().expect("pending lock");
        match self.local.get() {
            Some(local) => {
                drop(pending);
                publish_local(local, &frame);
            }
            None => {
                let mut pending = pending;
                pending.push(frame);
            }
        }
    }
}

fn publish_local(local: &Local, frame: &Frame) {
    // A full subscriber in real time drops (the plant counts the miss); a send error
    // here has nobody better to tell than the counters of the plant and the monitor.
    let _ = match frame {
        Frame::Torque { torque, .. } => {
            let sent = publish(&local.torque, *torque);
            let _ = local.torque_ready.notify();
            sent
        }
        Frame::Telemetry(m) => publish(&local.telemetry, *m),
        Frame::Announce(a) => publish(&local.control, *a),
        Frame::Event(e) => publish(&local.events, *e),
        _ => Ok(()),
    };
}

fn latency(h: &Histogram<u64>) -> LatencyUs {
    let us = |q: f64| h.value_at_quantile(q) as f64 / 1e3;
    LatencyUs {
        p50: us(0.5),
        p99: us(0.99),
        p999: us(0.999),
        p9999: us(0.9999),
        max: h.max() as f64 / 1e3,
    }
}

pub struct Outcome {
    pub wire: Wire,
    pub watch: PeerWatch,
    pub events: Vec<ipc_types::messages::EventRecord>,
    pub network: Option<NetworkShare>,
}

pub fn run(args: &BridgeArgs, me: Identity, delays: Vec<crate::delay::Window>) -> Result<Outcome> {
    let run_id = &args.run.run_id;
    let lossless = args.run.mode == runtime::cli::Mode::Lockstep;
    let endpoint = args
        .link
        .listen
        .clone()
        .or_else(|| args.link.connect.clone())
        .unwrap_or_default();
    let session = zenoh::Wait::wait(zenoh::open(link::config(&args.link)?))
        .map_err(|e| anyhow::anyhow!("cannot open the zenoh session at {endpoint}: {e}"))?;
    let wire = Wire::new(&session, run_id, Side::Plant, lossless, delays)?;
    let histogram = || Histogram::new_with_bounds(1, 10_000_000_000, 3).expect("bounds");
    let inbound = Arc::new(Inbound {
        watch: PeerWatch::new(),
        local: OnceLock::new(),
        pending: Mutex::new(Vec::new()),
        departures: Crossings::new(),
        share: Mutex::new(Share {
            round_trip: histogram(),
            controller_host: histogram(),
            network: histogram(),
        }),
        controller_hello: AtomicBool::new(false),
        controller_goodbye: AtomicBool::new(false),
        events: OnceLock::new(),
    });
    let receiver = inbound.clone();
    let _subscriber = zenoh::Wait::wait(
        session
            .declare_subscriber(runtime::two_host::key(run_id, "**"))
            .callback(move |sample| receiver.on_bytes(&sample.payload().to_bytes())),
    )
    .map_err(|e| anyhow::anyhow!("cannot subscribe to the run's keys: {e}"))?;

    let peer_timeout = Duration::from_secs_f64(args.link.peer_timeout);
    link::handshake(&wire, &inbound.watch, &me, &endpoint, peer_timeout)?;
    runtime::say!("hil-bridge: connected to the controller's host at {endpoint}");
    // The plant may start only against a controller that is there.
    let start = Instant::now();
    while !inbound.controller_hello.load(Ordering::Acquire) {
        if runtime::termination::requested() {
            bail!("interrupted while waiting for the remote controller");
        }
        if start.elapsed() > peer_timeout {
            bail!(
                "the controller on the other host did not say hello within {:.0} s",
                peer_timeout.as_secs_f64()
            );
        }
        wire.send(&Frame::Heartbeat { count: 0 });
        std::thread::sleep(Duration::from_millis(5));
    }

    let link_ts = local::open(run_id, args.run.mode.delivery())?;
    let states: Sub<State, Ts> = link_ts.subscriber(16)?;
    let control_in: Sub<Announce, Ts> = link_ts.subscriber(CONTROL_HISTORY)?;
    let events_in: Sub<Event, Ts> = link_ts.subscriber(MONITOR_BUFFER.min(1024))?;
    let events = Arc::new(BridgeEvents::new(&link_ts, me.rate_hz)?);
    let _ = inbound.events.set(events.clone());
    let control_out = link_ts.publisher()?;
    {
        let mut pending = inbound.pending.lock().expect("pending lock");
        let local = Local {
            torque: link_ts.publisher()?,
            telemetry: link_ts.publisher()?,
            control: control_out,
            events: link_ts.publisher()?,
            torque_ready: link_ts.notifier(Wake::TorqueReady)?,
        };
        for frame in pending.drain(..) {
            publish_local(&local, &frame);
        }
        let _ = inbound.local.set(local);
    }
    let local = inbound.local.get().expect("just set");
    publish(
        &local.control,
        runtime::link::announce(Process::Bridge, AnnounceKind::Hello, me.instance_id, 0),
    )?;
    let waiter: Waiter<Ts> = Waiter::new(
        WaitStrategy::Event,
        link_ts.listener(Wake::StateReady)?,
        0,
        runtime::margin::WakeMargin::new(runtime::margin::MarginMode::Fixed, 0),
    );
    forward(
        args,
        &link_ts,
        &wire,
        &inbound,
        &events,
        &states,
        &control_in,
        &events_in,
        &waiter,
    )?;

    let share = inbound.share.lock().expect("share lock");
    let network = (!share.round_trip.is_empty()).then(|| NetworkShare {
        cycles: share.round_trip.len(),
        bridge_round_trip_us: latency(&share.round_trip),
        controller_host_us: latency(&share.controller_host),
        network_us: latency(&share.network),
        share_of_latency_p50: None,
    });
    drop(share);
    let kept = events.kept.lock().expect("events lock").clone();
    drop(_subscriber);
    let inbound = Arc::try_unwrap(inbound).ok();
    let watch = inbound.map(|i| i.watch).unwrap_or_else(PeerWatch::new);
    Ok(Outcome {
        wire,
        watch,
        events: kept,
        network,
    })
}

/// The sending loop: states out as they come, announcements and events of this host's
/// processes, heartbeats; watches the peer's silence and the end of the run.
#[allow(clippy::too_many_arguments)]
fn forward(
    args: &BridgeArgs,
    link_ts: &Link<Ts>,
    wire: &Wire,
    inbound: &Inbound,
    events: &BridgeEvents,
    states: &Sub<State, Ts>,
    control_in: &Sub<Announce, Ts>,
    events_in: &Sub<Event, Ts>,
    waiter: &Waiter<Ts>,
) -> Result<()> {
    let heartbeat_ns = args.link.heartbeat_ms.max(1) * 1_000_000;
    let silence_ns = (args.link.peer_silence * 1e9) as u64;
    let mut last_heartbeat = 0;
    let mut run_end: Option<Instant> = None;
    let mut plant_started = false;
    let mut plant_gone: Option<Instant> = None;
    let mut last_peer_check = Instant::now();
    loop {
        match waiter.wait(None, Some(now_ns() + heartbeat_ns), || receive(states))? {
            WaitOutcome::Ready(state) => {
                let departure = wire.send(&Frame::State(state));
                inbound.departures.put(state.seq, departure);
                events.last_seq.store(state.seq, Ordering::Relaxed);
            }
            WaitOutcome::Interrupted => bail!("interrupted"),
            WaitOutcome::TimedOut | WaitOutcome::PeerClosed => {}
        }
        while let Some(a) = receive(control_in)? {
            // Only this host's processes go out: what came in is published here too.
            if a.process == Process::Plant as u32 || a.process == Process::Monitor as u32 {
                wire.send(&Frame::Announce(a));
            }
            if a.process == Process::Plant as u32 {
                match AnnounceKind::from_u32(a.kind) {
                    Some(AnnounceKind::Started) => {
                        plant_started = true;
                        wire.t0_ns.store(a.stamp_ns, Ordering::Relaxed);
                    }
                    Some(AnnounceKind::RunEnd) => run_end = Some(Instant::now()),
                    _ => {}
                }
            }
        }
        while let Some(e) = receive(events_in)? {
            let local = [Process::Plant, Process::Monitor, Process::Supervisor];
            if local.iter().any(|p| *p as u32 == e.source) {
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
        if let Some(at) = run_end {
            // The controller's goodbye comes after its last telemetry: then the monitor
            // has every cycle. A peer that never says it is not waited for forever.
            if inbound.controller_goodbye.load(Ordering::Acquire)
                || at.elapsed() > Duration::from_secs(5)
            {
                std::thread::sleep(Duration::from_millis(20));
                return Ok(());
            }
        }
        if plant_started && last_peer_check.elapsed() > Duration::from_millis(100) {
            last_peer_check = Instant::now();
            match runtime::namespace::peer(link_ts.run_id(), Process::Plant)? {
                PeerState::Alive(_) => plant_gone = None,
                PeerState::Dead(_) | PeerState::Absent => {
                    let since = *plant_gone.get_or_insert_with(Instant::now);
                    if since.elapsed() > Duration::from_secs(1) {
                        runtime::say!("hil-bridge: the plant is gone; leaving");
                        return Ok(());
                    }
                }
            }
        }
    }
}
