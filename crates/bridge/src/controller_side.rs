//! The bridge on the controller's host. To the controller it is the plant: it
//! publishes the states (and wakes the controller on them), the plant's announcements
//! and events, and carries the torques, the telemetry and the controller's
//! announcements and events back. It measures how long this host held each cycle,
//! from the state's arrival to the torque's departure, and sends that with the torque.
//!
//! When the link comes back after a partition it repeats the controller's hello: the
//! braked plant re-arms only for a controller that announced itself, and this one is
//! alive and was never at fault.

use crate::link::Wire;
use crate::local::{BridgeEvents, Crossings};
use crate::side::{Progress, Spec};
use crate::wire::{Frame, NO_RESIDENCE, Side};
use ipc_types::messages::{Announce, AnnounceKind, Process, State, Torque};
use ipc_types::services::PLANT_TORQUE_BUFFER;
use runtime::clock::now_ns;
use std::sync::Mutex;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

#[derive(Default)]
pub struct ControllerSide {
    arrivals: Crossings,
    run_end: AtomicBool,
    /// The local controller's last hello, repeated when the link comes back.
    controller_hello: Mutex<Option<Announce>>,
}

impl Spec for ControllerSide {
    const SIDE: Side = Side::Controller;
    const ANNOUNCERS: &'static [Process] = &[Process::Controller];
    const EVENT_SOURCES: &'static [Process] = &[Process::Controller];
    const SENDS_TELEMETRY: bool = true;
    // The peer forwards as soon as it has heard us: nothing it sends may find this side
    // without its publishers.
    const PORTS_FIRST: bool = true;

    type Out = Torque;
    const OUT_BUFFER: usize = PLANT_TORQUE_BUFFER;
    fn send(&self, wire: &Wire, _: &BridgeEvents, torque: Torque) {
        let residence_ns = self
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

    type In = State;
    fn incoming(frame: &Frame) -> Option<State> {
        let Frame::State(state) = frame else {
            return None;
        };
        Some(*state)
    }

    fn arrived(&self, arrival_ns: u64, frame: &Frame, events: Option<&BridgeEvents>) {
        match frame {
            Frame::State(state) => {
                self.arrivals.put(state.seq, arrival_ns);
                if let Some(events) = events {
                    events.last_seq.store(state.seq, Ordering::Relaxed);
                }
            }
            Frame::Announce(a)
                if a.process == Process::Plant as u32 && a.kind == AnnounceKind::RunEnd as u32 =>
            {
                self.run_end.store(true, Ordering::Release);
            }
            _ => {}
        }
    }

    fn restored(&self, wire: &Wire) {
        let hello = *self.controller_hello.lock().expect("hello lock");
        if let Some(hello) = hello {
            wire.send(&Frame::Announce(hello));
        }
    }

    const SERVES: Process = Process::Controller;
    fn served_announced(&self, a: &Announce, progress: &mut Progress) {
        match AnnounceKind::from_u32(a.kind) {
            Some(AnnounceKind::Hello) => {
                *self.controller_hello.lock().expect("hello lock") = Some(*a);
                progress.goodbye = false;
            }
            Some(AnnounceKind::Goodbye) => progress.goodbye = true,
            _ => {}
        }
    }

    /// Let the goodbye cross before the session closes.
    fn finished(&self, progress: &Progress) -> Option<Duration> {
        (self.run_end.load(Ordering::Acquire) && progress.goodbye)
            .then_some(Duration::from_millis(50))
    }

    /// A killed controller may be restarted; after the run's end, or a long silence of
    /// the plant's host, nobody is left to serve.
    fn leaves_without_served(&self, _: &Progress, long_silence: bool) -> bool {
        self.run_end.load(Ordering::Acquire) || long_silence
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn announce(process: Process, kind: AnnounceKind) -> Announce {
        runtime::link::announce(process, kind, 1, 0)
    }

    #[test]
    fn the_run_ends_at_the_plants_run_end_and_a_goodbye_not_taken_back() {
        let side = ControllerSide::default();
        let mut progress = Progress::default();
        side.served_announced(
            &announce(Process::Controller, AnnounceKind::Goodbye),
            &mut progress,
        );
        assert_eq!(side.finished(&progress), None, "no run end yet");
        assert!(!side.leaves_without_served(&progress, false));
        assert!(side.leaves_without_served(&progress, true));
        side.arrived(
            1,
            &Frame::Announce(announce(Process::Plant, AnnounceKind::RunEnd)),
            None,
        );
        assert_eq!(side.finished(&progress), Some(Duration::from_millis(50)));
        assert!(side.leaves_without_served(&progress, false));
        // A restarted controller's hello takes the goodbye back, and is kept to repeat.
        let hello = announce(Process::Controller, AnnounceKind::Hello);
        side.served_announced(&hello, &mut progress);
        assert_eq!(side.finished(&progress), None);
        assert_eq!(*side.controller_hello.lock().unwrap(), Some(hello));
    }

    #[test]
    fn a_states_arrival_is_kept_for_its_torque() {
        let side = ControllerSide::default();
        let state = State {
            seq: 12,
            ..Default::default()
        };
        side.arrived(5_000, &Frame::State(state), None);
        assert_eq!(side.arrivals.get(12), Some(5_000));
        assert_eq!(side.arrivals.get(13), None);
        side.arrived(
            6_000,
            &Frame::Announce(announce(Process::Plant, AnnounceKind::Started)),
            None,
        );
        assert!(!side.run_end.load(Ordering::Acquire));
    }
}
