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

use crate::link::Wire;
use crate::local::{BridgeEvents, Crossings};
use crate::side::{Progress, Spec};
use crate::wire::{Frame, NO_RESIDENCE, Side};
use anyhow::{Result, bail};
use hdrhistogram::Histogram;
use ipc_types::messages::{Announce, AnnounceKind, Process, State, Torque};
use runtime::timing::LatencyUs;
use runtime::two_host::NetworkShare;
use std::sync::Mutex;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

/// Three histograms of a cycle's crossing, in ns.
struct Share {
    round_trip: Histogram<u64>,
    controller_host: Histogram<u64>,
    network: Histogram<u64>,
}

pub struct PlantSide {
    departures: Crossings,
    share: Mutex<Share>,
    controller_hello: AtomicBool,
    controller_goodbye: AtomicBool,
}

impl PlantSide {
    pub fn new() -> PlantSide {
        let histogram = || Histogram::new_with_bounds(1, 10_000_000_000, 3).expect("bounds");
        PlantSide {
            departures: Crossings::default(),
            share: Mutex::new(Share {
                round_trip: histogram(),
                controller_host: histogram(),
                network: histogram(),
            }),
            controller_hello: AtomicBool::new(false),
            controller_goodbye: AtomicBool::new(false),
        }
    }
}

impl Spec for PlantSide {
    const SIDE: Side = Side::Plant;
    const ANNOUNCERS: &'static [Process] = &[Process::Plant, Process::Monitor];
    const EVENT_SOURCES: &'static [Process] =
        &[Process::Plant, Process::Monitor, Process::Supervisor];
    const SENDS_TELEMETRY: bool = false;

    type Out = State;
    const OUT_BUFFER: usize = 16;
    fn send(&self, wire: &Wire, events: &BridgeEvents, state: State) {
        let departure = wire.send(&Frame::State(state));
        self.departures.put(state.seq, departure);
        events.last_seq.store(state.seq, Ordering::Relaxed);
    }

    type In = Torque;
    fn incoming(frame: &Frame) -> Option<Torque> {
        let Frame::Torque { torque, .. } = frame else {
            return None;
        };
        Some(*torque)
    }

    fn arrived(&self, arrival_ns: u64, frame: &Frame, _: Option<&BridgeEvents>) {
        match frame {
            Frame::Torque {
                torque,
                residence_ns,
            } => {
                if let Some(departure) = self.departures.get(torque.answers)
                    && *residence_ns != NO_RESIDENCE
                {
                    let round_trip = arrival_ns.saturating_sub(departure);
                    let residence = u64::from(*residence_ns);
                    let mut share = self.share.lock().expect("share lock");
                    share.round_trip.saturating_record(round_trip.max(1));
                    share.controller_host.saturating_record(residence.max(1));
                    share
                        .network
                        .saturating_record(round_trip.saturating_sub(residence).max(1));
                }
            }
            Frame::Announce(a) if a.process == Process::Controller as u32 => {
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
            _ => {}
        }
    }

    const PORTS_FIRST: bool = false;
    /// The plant may start only against a controller that is there.
    fn before_start(&self, wire: &Wire, timeout: Duration) -> Result<()> {
        let start = Instant::now();
        while !self.controller_hello.load(Ordering::Acquire) {
            if runtime::termination::requested() {
                bail!("interrupted while waiting for the remote controller");
            }
            if start.elapsed() > timeout {
                bail!(
                    "the controller on the other host did not say hello within {:.0} s",
                    timeout.as_secs_f64()
                );
            }
            wire.send(&Frame::Heartbeat { count: 0 });
            std::thread::sleep(Duration::from_millis(5));
        }
        Ok(())
    }

    const SERVES: Process = Process::Plant;
    fn served_announced(&self, a: &Announce, progress: &mut Progress) {
        if a.kind == AnnounceKind::RunEnd as u32 {
            progress.run_end = Some(Instant::now());
        }
    }

    /// The controller's goodbye comes after its last telemetry: then the monitor has
    /// every cycle. A peer that never says it is not waited for forever.
    fn finished(&self, progress: &Progress) -> Option<Duration> {
        let at = progress.run_end?;
        (self.controller_goodbye.load(Ordering::Acquire) || at.elapsed() > Duration::from_secs(5))
            .then_some(Duration::from_millis(20))
    }

    /// Watched once it started: before, its absence ends nothing.
    fn watches_served(&self, progress: &Progress) -> bool {
        progress.plant_started
    }

    fn leaves_without_served(&self, _: &Progress, _: bool) -> bool {
        runtime::say!("hil-bridge: the plant is gone; leaving");
        true
    }

    fn network(&self) -> Option<NetworkShare> {
        let share = self.share.lock().expect("share lock");
        (!share.round_trip.is_empty()).then(|| NetworkShare {
            cycles: share.round_trip.len(),
            bridge_round_trip_us: latency(&share.round_trip),
            controller_host_us: latency(&share.controller_host),
            network_us: latency(&share.network),
            share_of_latency_p50: None,
        })
    }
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

#[cfg(test)]
mod tests {
    use super::*;

    fn from_controller(kind: AnnounceKind) -> Frame {
        Frame::Announce(runtime::link::announce(Process::Controller, kind, 1, 0))
    }

    fn torque(answers: u64, residence_ns: u32) -> Frame {
        Frame::Torque {
            torque: Torque {
                answers,
                ..Default::default()
            },
            residence_ns,
        }
    }

    #[test]
    fn the_run_ends_at_the_controllers_goodbye_after_the_plants_run_end() {
        let side = PlantSide::new();
        let mut progress = Progress::default();
        side.arrived(1, &from_controller(AnnounceKind::Goodbye), None);
        assert_eq!(side.finished(&progress), None, "no run end yet");
        side.served_announced(
            &runtime::link::announce(Process::Plant, AnnounceKind::Started, 1, 0),
            &mut progress,
        );
        assert_eq!(side.finished(&progress), None);
        side.served_announced(
            &runtime::link::announce(Process::Plant, AnnounceKind::RunEnd, 1, 0),
            &mut progress,
        );
        assert_eq!(side.finished(&progress), Some(Duration::from_millis(20)));

        let waiting = PlantSide::new();
        assert_eq!(waiting.finished(&progress), None, "no goodbye yet");
        assert!(!waiting.controller_hello.load(Ordering::Acquire));
        waiting.arrived(1, &from_controller(AnnounceKind::Hello), None);
        assert!(waiting.controller_hello.load(Ordering::Acquire));
    }

    #[test]
    fn the_network_share_counts_the_torques_whose_state_left_here() {
        let side = PlantSide::new();
        assert!(side.network().is_none());
        side.departures.put(5, 1_000_000);
        side.departures.put(6, 2_000_000);
        side.arrived(1_600_000, &torque(5, 200_000), None);
        // Unmeasured on the other host, or answering a state this side never sent.
        side.arrived(2_600_000, &torque(6, NO_RESIDENCE), None);
        side.arrived(2_600_000, &torque(9, 200_000), None);
        let share = side.network().unwrap();
        assert_eq!(share.cycles, 1);
        assert!((share.bridge_round_trip_us.max - 600.0).abs() < 1.0);
        assert!((share.controller_host_us.max - 200.0).abs() < 1.0);
        assert!((share.network_us.max - 400.0).abs() < 1.0);
    }
}
