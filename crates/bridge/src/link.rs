//! The zenoh side of a bridge: the session (only the endpoints it is told, no
//! scouting), one publisher per key of the run, the handshake with the peer's bridge,
//! and the peer watch (heartbeats out, silence in).

use crate::wire::{self, Frame, Hello, Identity, Side, WIRE_VERSION};
use anyhow::{Result, anyhow, bail};
use runtime::clock::now_ns;
use runtime::two_host::{FrameCounts, LinkArgs, key};
use std::sync::Mutex;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::{Duration, Instant};
use zenoh::Wait;
use zenoh::pubsub::Publisher;
use zenoh::qos::{CongestionControl, Priority};

/// The session's configuration: peer mode on exactly the endpoints given. Multicast
/// scouting and gossip are off, so a bridge sends nothing to any address but its peer's.
pub fn config(args: &LinkArgs) -> Result<zenoh::Config> {
    let mut config = zenoh::Config::default();
    let set = |config: &mut zenoh::Config, key: &str, value: String| {
        config
            .insert_json5(key, &value)
            .map_err(|e| anyhow!("zenoh config {key} = {value}: {e}"))
    };
    set(&mut config, "mode", "\"peer\"".into())?;
    set(&mut config, "scouting/multicast/enabled", "false".into())?;
    set(&mut config, "scouting/gossip/enabled", "false".into())?;
    let list = |e: &Option<String>| {
        serde_json::to_string(&e.iter().collect::<Vec<_>>()).expect("strings serialise")
    };
    set(&mut config, "listen/endpoints", list(&args.listen))?;
    set(&mut config, "connect/endpoints", list(&args.connect))?;
    // Keep retrying the peer (its host may start later), every 100 ms to 1 s.
    set(&mut config, "connect/timeout_ms", "-1".into())?;
    set(&mut config, "connect/exit_on_failure", "false".into())?;
    // `retry` is absent from the default configuration: set as one object, not by field.
    set(
        &mut config,
        "connect/retry",
        "{period_init_ms: 100, period_max_ms: 1000, period_increase_factor: 2}".into(),
    )?;
    Ok(config)
}

/// Zenoh's publisher options for a key: lossless (lockstep) blocks when the link is
/// full, real time drops; every data-path key is express (never held for batching).
fn publisher(
    session: &zenoh::Session,
    key: String,
    lossless: bool,
    priority: Priority,
) -> Result<Publisher<'static>> {
    session
        .declare_publisher(key.clone())
        .congestion_control(if lossless {
            CongestionControl::Block
        } else {
            CongestionControl::Drop
        })
        .priority(priority)
        .express(true)
        .wait()
        .map_err(|e| anyhow!("cannot declare the zenoh publisher of {key}: {e}"))
}

/// This bridge's outgoing half.
pub struct Wire {
    pub side: Side,
    loop_data: Publisher<'static>,
    telemetry: Publisher<'static>,
    events: Publisher<'static>,
    control: Publisher<'static>,
    bridge: Publisher<'static>,
    sent: Counts,
    pub send_errors: AtomicU64,
    /// Emulated wire delays (run-time windows), for kernels without netem.
    delays: Vec<crate::delay::Window>,
    /// Cycle 0's instant on this host's clock, once known (for the delay windows).
    pub t0_ns: AtomicU64,
}

impl Wire {
    pub fn new(
        session: &zenoh::Session,
        run_id: &str,
        side: Side,
        lossless: bool,
        delays: Vec<crate::delay::Window>,
    ) -> Result<Wire> {
        let data_topic = match side {
            Side::Plant => "state",
            Side::Controller => "torque",
        };
        let k = |topic: &str| key(run_id, topic);
        Ok(Wire {
            side,
            loop_data: publisher(session, k(data_topic), lossless, Priority::RealTime)?,
            telemetry: publisher(session, k("telemetry"), lossless, Priority::InteractiveHigh)?,
            events: publisher(
                session,
                k(&format!("events/{}", side.as_str())),
                lossless,
                Priority::InteractiveHigh,
            )?,
            // Announcements are rare and each one matters (hello, run end, goodbye):
            // they wait for room even in real time.
            control: publisher(
                session,
                k(&format!("control/{}", side.as_str())),
                true,
                Priority::InteractiveHigh,
            )?,
            bridge: publisher(
                session,
                k(&format!("bridge/{}", side.as_str())),
                false,
                Priority::RealTime,
            )?,
            sent: Counts::default(),
            send_errors: AtomicU64::new(0),
            delays,
            t0_ns: AtomicU64::new(0),
        })
    }

    /// Sends `frame`, departing now; returns the departure instant (this host's clock).
    pub fn send(&self, frame: &Frame) -> u64 {
        let departure_ns = now_ns();
        let bytes = wire::encode(frame, self.side, departure_ns);
        self.delay(departure_ns);
        let publisher = match frame {
            Frame::State(_) | Frame::Torque { .. } => &self.loop_data,
            Frame::Telemetry(_) => &self.telemetry,
            Frame::Event(_) => &self.events,
            Frame::Announce(_) => &self.control,
            Frame::Hello(_) | Frame::Heartbeat { .. } => &self.bridge,
        };
        match publisher.put(bytes).wait() {
            Ok(()) => self.sent.count(frame),
            Err(_) => {
                self.send_errors.fetch_add(1, Ordering::Relaxed);
            }
        }
        departure_ns
    }

    /// Holds the frame for an emulated delay in force at `now_ns`: after the departure
    /// stamp, so the delay is the wire's and counts in the network share.
    fn delay(&self, now_ns: u64) {
        let t0 = self.t0_ns.load(Ordering::Relaxed);
        if self.delays.is_empty() || t0 == 0 || now_ns < t0 {
            return;
        }
        let run_time_ns = now_ns - t0;
        if let Some(w) = self.delays.iter().find(|w| w.contains(run_time_ns)) {
            runtime::clock::sleep_then_spin_until_ns(now_ns + w.delay_ns, 60_000);
        }
    }

    pub fn sent(&self) -> FrameCounts {
        self.sent.get()
    }
}

/// Frame counters, shared between threads.
#[derive(Default)]
pub struct Counts([AtomicU64; 6]);

impl Counts {
    pub fn count(&self, frame: &Frame) {
        let i = match frame {
            Frame::State(_) => 0,
            Frame::Torque { .. } => 1,
            Frame::Telemetry(_) => 2,
            Frame::Event(_) => 3,
            Frame::Announce(_) => 4,
            Frame::Hello(_) | Frame::Heartbeat { .. } => 5,
        };
        self.0[i].fetch_add(1, Ordering::Relaxed);
    }

    pub fn get(&self) -> FrameCounts {
        let n = |i: usize| self.0[i].load(Ordering::Relaxed);
        FrameCounts {
            state: n(0),
            torque: n(1),
            telemetry: n(2),
            events: n(3),
            control: n(4),
            heartbeat: n(5),
        }
    }
}

/// A frame of the peer's, as [`PeerWatch::arrive`] let it in.
pub struct Arrived {
    pub arrival_ns: u64,
    pub frame: Frame,
    /// The silence (ns) this frame ended, if the link was counted lost.
    pub restored_after_ns: Option<u64>,
}

/// What a bridge knows of its peer: when it was last heard, whether the link is
/// counted lost, and its hello.
pub struct PeerWatch {
    pub last_heard_ns: AtomicU64,
    pub lost: AtomicBool,
    pub hello: Mutex<Option<Hello>>,
    pub received: Counts,
    pub decode_errors: AtomicU64,
}

impl PeerWatch {
    pub fn new() -> PeerWatch {
        PeerWatch {
            last_heard_ns: AtomicU64::new(0),
            lost: AtomicBool::new(false),
            hello: Mutex::new(None),
            received: Counts::default(),
            decode_errors: AtomicU64::new(0),
        }
    }

    /// A frame arrived at `arrival_ns`: returns the silence it ended (ns) if the link
    /// was counted lost.
    pub fn heard(&self, arrival_ns: u64) -> Option<u64> {
        let last = self.last_heard_ns.swap(arrival_ns, Ordering::AcqRel);
        self.lost
            .swap(false, Ordering::AcqRel)
            .then(|| arrival_ns.saturating_sub(last))
    }

    /// Bytes from zenoh, arrived now: the peer's frame, counted as received, unless it is
    /// damaged (counted) or `own` side's publication coming back; with the silence it
    /// ended if the link was counted lost.
    pub fn arrive(&self, bytes: &[u8], own: Side) -> Option<Arrived> {
        let arrival_ns = now_ns();
        let Ok((side, frame)) = wire::decode(bytes, arrival_ns) else {
            self.decode_errors.fetch_add(1, Ordering::Relaxed);
            return None;
        };
        if side == own {
            return None;
        }
        let restored_after_ns = self.heard(arrival_ns);
        self.received.count(&frame);
        Some(Arrived {
            arrival_ns,
            frame,
            restored_after_ns,
        })
    }

    /// The link's silence at `now_ns` once it exceeds `silence_ns` for the first time.
    pub fn newly_silent(&self, now_ns: u64, silence_ns: u64) -> Option<u64> {
        let last = self.last_heard_ns.load(Ordering::Acquire);
        let silent = now_ns.saturating_sub(last);
        (last != 0 && silent > silence_ns && !self.lost.swap(true, Ordering::AcqRel))
            .then_some(silent)
    }
}

/// Environment variable making a bridge claim another contract version in its hello
/// (and expect it of its peer): the tests' stand-in for a host built from another
/// version. Unset, the contract is this build's.
pub const CLAIM_CONTRACT_ENV: &str = "HIL_BRIDGE_CLAIM_CONTRACT";

/// The contract version this bridge speaks (see [`CLAIM_CONTRACT_ENV`]).
pub fn contract() -> u32 {
    std::env::var(CLAIM_CONTRACT_ENV)
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(ipc_types::CONTRACT_VERSION)
}

impl Identity {
    /// What this bridge says in its hello.
    pub fn hello(&self, heard_peer: bool) -> Hello {
        Hello {
            wire_version: WIRE_VERSION,
            heard_peer,
            identity: self.clone(),
        }
    }

    /// Refuses a peer that does not run the same run: contract, encoding, run id, mode
    /// and the scenario's shape must all agree.
    pub fn check(&self, hello: &Hello) -> Result<()> {
        let mode = |m: u8| if m == 0 { "lockstep" } else { "realtime" };
        let peer = &hello.identity;
        if peer.contract != self.contract {
            bail!(
                "the peer's bridge speaks contract version {}, this one {}: build both hosts from the same version",
                peer.contract,
                self.contract
            );
        }
        if hello.wire_version != WIRE_VERSION {
            bail!(
                "the peer's bridge uses wire version {}, this one {}",
                hello.wire_version,
                WIRE_VERSION
            );
        }
        if peer.run_id != self.run_id {
            bail!(
                "the peer's bridge is of run `{}`, not `{}`",
                peer.run_id,
                self.run_id
            );
        }
        if peer.mode != self.mode {
            bail!(
                "the peer runs in {} mode, this host in {}: give both the same --mode",
                mode(peer.mode),
                mode(self.mode)
            );
        }
        if peer.dof != self.dof || peer.rate_hz != self.rate_hz || peer.cycles != self.cycles {
            bail!(
                "the peer's scenario differs: {} joints at {} Hz for {} cycles there, {} at {} Hz for {} here; give both hosts the same scenario and --rate/--duration",
                peer.dof,
                peer.rate_hz,
                peer.cycles,
                self.dof,
                self.rate_hz,
                self.cycles
            );
        }
        Ok(())
    }
}

/// Says hello until the peer's bridge has answered and heard ours (so neither side
/// starts forwarding before the other listens), then checks it. A peer that does not
/// answer in `timeout` is an error naming the endpoint, never a hang.
pub fn handshake(
    wire: &Wire,
    watch: &PeerWatch,
    me: &Identity,
    endpoint: &str,
    timeout: Duration,
) -> Result<Hello> {
    let start = Instant::now();
    loop {
        let peer = watch.hello.lock().expect("hello lock").clone();
        if let Some(peer) = &peer
            && let Err(refused) = me.check(peer)
        {
            // Our hello before leaving, so the peer can say what differs on its side too
            // (a peer that connected late has not heard one yet).
            for _ in 0..5 {
                wire.send(&Frame::Hello(me.hello(true)));
                std::thread::sleep(Duration::from_millis(20));
            }
            return Err(refused.context(format!("refusing the peer at {endpoint}")));
        }
        wire.send(&Frame::Hello(me.hello(peer.is_some())));
        if let Some(peer) = peer
            && peer.heard_peer
        {
            // One more hello with `heard_peer`, so the peer ends its handshake too.
            wire.send(&Frame::Hello(me.hello(true)));
            return Ok(peer);
        }
        if runtime::termination::requested() {
            bail!("interrupted while waiting for the peer's bridge");
        }
        if start.elapsed() > timeout {
            bail!(
                "no bridge of run `{}` answered at {endpoint} within {:.0} s: is the other host's side running (and the port open)?",
                me.run_id,
                timeout.as_secs_f64()
            );
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn me() -> Identity {
        Identity {
            run_id: "r1".into(),
            contract: ipc_types::CONTRACT_VERSION,
            instance_id: 1,
            mode: 1,
            dof: 2,
            rate_hz: 1000.0,
            cycles: 10_000,
        }
    }

    /// Every key is one this zenoh knows (an unknown key is an error at run time only).
    #[test]
    fn the_configuration_is_accepted_by_zenoh() {
        for (listen, connect) in [
            (Some("tcp/127.0.0.1:7447"), None),
            (None, Some("tcp/127.0.0.1:7447")),
        ] {
            let args = LinkArgs {
                listen: listen.map(String::from),
                connect: connect.map(String::from),
                peer_timeout: 1.0,
                peer_silence: 0.05,
                heartbeat_ms: 5,
            };
            let config = config(&args).unwrap();
            let retry = config.get_json("connect/retry").unwrap();
            assert!(retry.contains("\"period_init_ms\":100"), "{retry}");
        }
    }

    #[test]
    fn a_peer_of_another_contract_run_or_scenario_is_refused_in_one_line() {
        let mine = me();
        assert!(mine.check(&mine.hello(false)).is_ok());
        let older = Identity {
            contract: ipc_types::CONTRACT_VERSION - 1,
            ..me()
        }
        .hello(false);
        let err = mine.check(&older).unwrap_err().to_string();
        assert!(err.contains("contract version"), "{err}");
        assert_eq!(err.lines().count(), 1);
        for (peer, needle) in [
            (
                Identity {
                    run_id: "r2".into(),
                    ..me()
                }
                .hello(false),
                "of run",
            ),
            (Identity { mode: 0, ..me() }.hello(false), "--mode"),
            (
                Identity {
                    rate_hz: 500.0,
                    ..me()
                }
                .hello(false),
                "same scenario",
            ),
            (
                Hello {
                    wire_version: WIRE_VERSION + 1,
                    ..mine.hello(false)
                },
                "wire version",
            ),
        ] {
            let err = mine.check(&peer).unwrap_err().to_string();
            assert!(err.contains(needle), "{err}");
        }
    }
}
