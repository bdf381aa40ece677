//! One host's half of the bridge, whichever host: the zenoh session, the handshake, this
//! host's ports and the sending loop are the same on both; a [`Spec`] declares what
//! differs (which services go out, which frames come in, which wake is raised, and the
//! few steps only one side takes). The plant's and the controller's sides are the two
//! implementations.

use crate::delay::Window;
use crate::inbound::{Inbound, Local};
use crate::link::{self, PeerWatch, Wire};
use crate::local::{self, BridgeEvents, Ts};
use crate::wire::{Frame, Identity, Side};
use anyhow::{Result, bail};
use ipc_types::messages::{
    Announce, AnnounceKind, Event, EventKind, EventRecord, Process, Telemetry,
};
use ipc_types::services::{CONTROL_HISTORY, Topic, Wake};
use runtime::clock::now_ns;
use runtime::link::{Link, Message, Sub, publish, receive};
use runtime::namespace::PeerState;
use runtime::transport::monitoring::Incoming;
use runtime::two_host::{BridgeArgs, NetworkShare};
use runtime::wait::{WaitOutcome, WaitStrategy, Waiter};
use std::sync::Arc;
use std::sync::atomic::Ordering;
use std::time::{Duration, Instant};

/// What one side of the bridge is. A side is a type parameter, so its hooks are static
/// calls, and the shared code adds no allocation or lock to the loop's frames (the
/// sample out, the sample in).
pub trait Spec: Send + Sync + Sized + 'static {
    /// This side on the wire.
    const SIDE: Side;
    /// The process this side stands in for the other host's: it ends the bridge's run.
    const SERVES: Process;
    /// This host's processes whose announcements go out (what came in is published
    /// here too, and must not go back).
    const ANNOUNCERS: &'static [Process];
    /// This host's processes whose events go out.
    const EVENT_SOURCES: &'static [Process];
    /// This host's telemetry goes out (otherwise the other host's comes in).
    const SENDS_TELEMETRY: bool;
    /// Queue of the subscriber of the sample that goes out.
    const OUT_BUFFER: usize;
    /// This host's ports exist before the peer is heard (otherwise only once
    /// [`Spec::before_start`] returned).
    const PORTS_FIRST: bool;

    /// The loop's sample this host sends, and the one it receives (each woken on its
    /// topic's wake).
    type Out: Message;
    type In: Message;

    /// The sample `frame` carries for this host's services, if it is the loop's.
    fn incoming(frame: &Frame) -> Option<Self::In>;
    /// Sends this host's loop sample.
    fn send(&self, wire: &Wire, events: &BridgeEvents, sample: Self::Out);
    /// A peer's frame, in zenoh's thread, before it is published here.
    fn arrived(&self, arrival_ns: u64, frame: &Frame, events: Option<&BridgeEvents>);
    /// The link came back after a silence counted lost.
    fn restored(&self, _wire: &Wire) {}
    /// Between the handshake and this host's start.
    fn before_start(&self, _wire: &Wire, _timeout: Duration) -> Result<()> {
        Ok(())
    }
    /// An announcement of [`Spec::SERVES`], as it went out.
    fn served_announced(&self, a: &Announce, progress: &mut Progress);
    /// The run is over for this side: how long to let the last frames cross.
    fn finished(&self, progress: &Progress) -> Option<Duration>;
    /// [`Spec::SERVES`] is watched for its end.
    fn watches_served(&self, _progress: &Progress) -> bool {
        true
    }
    /// [`Spec::SERVES`] is gone: whether the bridge leaves (`long_silence`: the other
    /// host was not heard for the peer timeout).
    fn leaves_without_served(&self, progress: &Progress, long_silence: bool) -> bool;
    /// The side's measure of the network's share, once the run is over.
    fn network(&self) -> Option<NetworkShare> {
        None
    }
}

/// What the sending loop saw of this host's run.
#[derive(Debug, Default)]
pub struct Progress {
    /// The plant announced its start.
    pub plant_started: bool,
    /// When this host's plant announced the run's end.
    pub run_end: Option<Instant>,
    /// This host's controller said goodbye (and no hello since).
    pub goodbye: bool,
}

impl Progress {
    /// Takes in one of this host's announcements; a plant's start fixes `t0_ns`.
    fn saw(&mut self, a: &Announce, t0_ns: &std::sync::atomic::AtomicU64) {
        if a.process == Process::Plant as u32 && a.kind == AnnounceKind::Started as u32 {
            self.plant_started = true;
            t0_ns.store(a.stamp_ns, Ordering::Relaxed);
        }
    }
}

/// The wake raised for the samples of `topic`.
pub fn wake_of(topic: Topic) -> Wake {
    Wake::ALL
        .into_iter()
        .find(|w| w.topic() == topic)
        .expect("the loop's topics have a wake")
}

/// One of `processes`.
fn among(processes: &[Process], process: u32) -> bool {
    processes.iter().any(|p| *p as u32 == process)
}

/// What a side hands back for the bridge's report.
pub struct Outcome {
    pub wire: Arc<Wire>,
    pub watch: PeerWatch,
    pub events: Vec<EventRecord>,
    pub network: Option<NetworkShare>,
}

/// This host's services that go out, and this bridge's events.
struct Ports<S: Spec> {
    link: Link<Ts>,
    out: Sub<S::Out, Ts>,
    /// In lockstep the controller batches its telemetry; the far side's monitor gets it
    /// one by one (the network carries frames, not batches).
    telemetry: Option<Incoming<Telemetry, Ts>>,
    control: Sub<Announce, Ts>,
    events: Sub<Event, Ts>,
    bridge_events: Arc<BridgeEvents>,
}

impl<S: Spec> Ports<S> {
    /// Opens this host's ports, and the receiving half's, which then publishes.
    fn open(args: &BridgeArgs, rate_hz: f64, inbound: &Inbound<S>) -> Result<Ports<S>> {
        let link = local::open(&args.run.run_id, args.run.mode.delivery())?;
        let out = link.subscriber(S::OUT_BUFFER)?;
        let telemetry = S::SENDS_TELEMETRY
            .then(|| Incoming::open(&link, 1024, true))
            .transpose()?;
        let control = link.subscriber(CONTROL_HISTORY)?;
        let events = link.subscriber(1024)?;
        let bridge_events = Arc::new(BridgeEvents::new(&link, rate_hz)?);
        inbound.open(Local::open(&link)?, bridge_events.clone());
        Ok(Ports {
            link,
            out,
            telemetry,
            control,
            events,
            bridge_events,
        })
    }
}

pub fn run<S: Spec>(
    spec: S,
    args: &BridgeArgs,
    endpoint: &str,
    me: Identity,
    delays: Vec<Window>,
) -> Result<Outcome> {
    let run_id = &args.run.run_id;
    let lossless = args.run.mode == runtime::cli::Mode::Lockstep;
    let session = zenoh::Wait::wait(zenoh::open(link::config(&args.link)?))
        .map_err(|e| anyhow::anyhow!("cannot open the zenoh session at {endpoint}: {e}"))?;
    let wire = Arc::new(Wire::new(&session, run_id, S::SIDE, lossless, delays)?);
    let inbound = Arc::new(Inbound::new(spec, wire.clone()));
    let first = S::PORTS_FIRST
        .then(|| Ports::open(args, me.rate_hz, &inbound))
        .transpose()?;
    let receiver = inbound.clone();
    let subscriber = zenoh::Wait::wait(
        session
            .declare_subscriber(runtime::two_host::key(run_id, "**"))
            .callback(move |sample| receiver.on_bytes(&sample.payload().to_bytes())),
    )
    .map_err(|e| anyhow::anyhow!("cannot subscribe to the run's keys: {e}"))?;
    let peer_timeout = Duration::from_secs_f64(args.link.peer_timeout);
    link::handshake(&wire, &inbound.watch, &me, endpoint, peer_timeout)?;
    runtime::say!(
        "hil-bridge: connected to the {}'s host at {endpoint}",
        S::SIDE.peer().as_str()
    );
    inbound.spec.before_start(&wire, peer_timeout)?;
    let ports = match first {
        Some(ports) => ports,
        None => Ports::open(args, me.rate_hz, &inbound)?,
    };
    let local = inbound.local.get().expect("opened with the ports");
    publish(
        &local.control,
        runtime::link::announce(Process::Bridge, AnnounceKind::Hello, me.instance_id, 0),
    )?;
    let waiter: Waiter<Ts> = Waiter::new(
        WaitStrategy::Event,
        ports.link.listener(wake_of(S::Out::TOPIC))?,
        0,
        runtime::margin::WakeMargin::new(runtime::margin::MarginMode::Fixed, 0),
    );
    let result = forward(args, &ports, &inbound, &waiter);
    let events = ports
        .bridge_events
        .kept
        .lock()
        .expect("events lock")
        .clone();
    drop(subscriber);
    result?;
    let network = inbound.spec.network();
    let watch = Arc::try_unwrap(inbound)
        .ok()
        .map(|i| i.watch)
        .unwrap_or_else(PeerWatch::new);
    Ok(Outcome {
        wire,
        watch,
        events,
        network,
    })
}

/// The sending loop: this host's loop samples out as they come, its telemetry,
/// announcements and events, heartbeats; watches the peer's silence and the end of the
/// run.
fn forward<S: Spec>(
    args: &BridgeArgs,
    ports: &Ports<S>,
    inbound: &Inbound<S>,
    waiter: &Waiter<Ts>,
) -> Result<()> {
    let (spec, wire, events) = (&inbound.spec, &*inbound.wire, &*ports.bridge_events);
    let heartbeat_ns = args.link.heartbeat_ms.max(1) * 1_000_000;
    let silence_ns = (args.link.peer_silence * 1e9) as u64;
    let peer_timeout_ns = (args.link.peer_timeout * 1e9) as u64;
    let mut last_heartbeat = 0;
    let mut progress = Progress::default();
    let mut served_gone: Option<Instant> = None;
    let mut last_peer_check = Instant::now();
    loop {
        match waiter.wait(None, Some(now_ns() + heartbeat_ns), || receive(&ports.out))? {
            WaitOutcome::Ready(sample) => spec.send(wire, events, sample),
            WaitOutcome::Interrupted => bail!("interrupted"),
            WaitOutcome::TimedOut | WaitOutcome::PeerClosed => {}
        }
        // Telemetry before announcements: the goodbye must follow the last cycle's.
        if let Some(telemetry) = &ports.telemetry {
            telemetry.drain(|m| {
                wire.send(&Frame::Telemetry(*m));
            })?;
        }
        while let Some(a) = receive(&ports.control)? {
            if among(S::ANNOUNCERS, a.process) {
                wire.send(&Frame::Announce(a));
                if a.process == S::SERVES as u32 {
                    spec.served_announced(&a, &mut progress);
                }
            }
            progress.saw(&a, &wire.t0_ns);
        }
        while let Some(e) = receive(&ports.events)? {
            if among(S::EVENT_SOURCES, e.source) {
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
        if let Some(linger) = spec.finished(&progress) {
            std::thread::sleep(linger);
            return Ok(());
        }
        if spec.watches_served(&progress) && last_peer_check.elapsed() > Duration::from_millis(100)
        {
            last_peer_check = Instant::now();
            match runtime::namespace::peer(ports.link.run_id(), S::SERVES)? {
                PeerState::Alive(_) => served_gone = None,
                PeerState::Dead(_) | PeerState::Absent => {
                    let since = *served_gone.get_or_insert_with(Instant::now);
                    let silent =
                        now.saturating_sub(inbound.watch.last_heard_ns.load(Ordering::Acquire));
                    if since.elapsed() > Duration::from_secs(1)
                        && spec.leaves_without_served(&progress, silent > peer_timeout_ns)
                    {
                        return Ok(());
                    }
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::controller_side::ControllerSide;
    use crate::plant_side::PlantSide;
    use ipc_types::messages::{State, Torque};
    use std::sync::atomic::AtomicU64;

    /// What one side sends on its loop is what the other publishes and wakes on, and no
    /// process's announcements or events go out from both (they would come back).
    #[test]
    fn each_side_publishes_what_the_other_sends_and_nothing_goes_both_ways() {
        let _: fn(<PlantSide as Spec>::Out) -> <ControllerSide as Spec>::In = |s| s;
        let _: fn(<ControllerSide as Spec>::Out) -> <PlantSide as Spec>::In = |t| t;
        assert_eq!(wake_of(Topic::State), Wake::StateReady);
        assert_eq!(wake_of(Topic::Torque), Wake::TorqueReady);
        assert_ne!(PlantSide::SENDS_TELEMETRY, ControllerSide::SENDS_TELEMETRY);
        assert_eq!(PlantSide::SIDE.peer(), ControllerSide::SIDE);
        assert_eq!(ControllerSide::SIDE.peer(), PlantSide::SIDE);
        for (mine, theirs) in [
            (PlantSide::ANNOUNCERS, ControllerSide::ANNOUNCERS),
            (PlantSide::EVENT_SOURCES, ControllerSide::EVENT_SOURCES),
        ] {
            assert!(
                mine.iter().all(|p| !theirs.contains(p)),
                "{mine:?} {theirs:?}"
            );
        }
        assert!(among(PlantSide::ANNOUNCERS, PlantSide::SERVES as u32));
        assert!(among(
            ControllerSide::ANNOUNCERS,
            ControllerSide::SERVES as u32
        ));

        let state = State {
            seq: 7,
            ..Default::default()
        };
        let torque = Frame::Torque {
            torque: Torque {
                answers: 7,
                ..Default::default()
            },
            residence_ns: 1,
        };
        assert_eq!(ControllerSide::incoming(&Frame::State(state)), Some(state));
        assert_eq!(PlantSide::incoming(&torque).map(|t| t.answers), Some(7));
        assert_eq!(PlantSide::incoming(&Frame::State(state)), None);
        assert_eq!(ControllerSide::incoming(&torque), None);
    }

    #[test]
    fn the_plants_start_fixes_cycle_zero_and_no_other_announcement_does() {
        let t0 = AtomicU64::new(0);
        let mut progress = Progress::default();
        let at = |process, kind| Announce {
            stamp_ns: 1234,
            ..runtime::link::announce(process, kind, 1, 0)
        };
        progress.saw(&at(Process::Controller, AnnounceKind::Started), &t0);
        progress.saw(&at(Process::Plant, AnnounceKind::Hello), &t0);
        assert!(!progress.plant_started);
        assert_eq!(t0.load(Ordering::Relaxed), 0);
        progress.saw(&at(Process::Plant, AnnounceKind::Started), &t0);
        assert!(progress.plant_started);
        assert_eq!(t0.load(Ordering::Relaxed), 1234);
    }
}
