//! The iceoryx2 side of a bridge: ports of the `ipc_threadsafe` flavour (the same
//! services as every process's `ipc` ports, but usable from zenoh's receiving thread,
//! which publishes what arrives without a hop through another thread), and the tables
//! that pair a cycle's two crossings of the bridge.

use anyhow::Result;
use ipc_types::messages::{Event, EventKind, Process};
use runtime::clock::now_ns;
use runtime::link::{self, Delivery, Link, Pub};
use std::sync::Mutex;
use std::sync::atomic::{AtomicU64, Ordering};

/// Thread-safe inter-process ports.
pub type Ts = iceoryx2::prelude::ipc_threadsafe::Service;

/// This bridge's node in the run's namespace on this host (after removing what dead
/// processes of a killed run left).
pub fn open(run_id: &str, delivery: Delivery) -> Result<Link<Ts>> {
    runtime::namespace::remove_dead_nodes(run_id)?;
    Link::open_as(run_id, Process::Bridge, delivery)
}

/// When each recent cycle crossed this bridge, by cycle number: written when a state
/// crosses, read when its torque comes back. A slot holds `seq + 1` (0: empty) and the
/// instant; a reader that finds another cycle in the slot has no match.
pub struct Crossings {
    slots: Vec<(AtomicU64, AtomicU64)>,
}

impl Default for Crossings {
    fn default() -> Crossings {
        Crossings {
            slots: (0..Self::SLOTS)
                .map(|_| (AtomicU64::new(0), AtomicU64::new(0)))
                .collect(),
        }
    }
}

impl Crossings {
    const SLOTS: usize = 4096;

    pub fn put(&self, seq: u64, at_ns: u64) {
        let (tag, at) = &self.slots[seq as usize % Self::SLOTS];
        tag.store(0, Ordering::Release);
        at.store(at_ns, Ordering::Release);
        tag.store(seq + 1, Ordering::Release);
    }

    pub fn get(&self, seq: u64) -> Option<u64> {
        let (tag, at) = &self.slots[seq as usize % Self::SLOTS];
        let at_ns = at.load(Ordering::Acquire);
        (tag.load(Ordering::Acquire) == seq + 1).then_some(at_ns)
    }
}

/// The bridge's own events (link lost, link restored): published on the run's event
/// service for the recording, and kept for the bridge's report.
pub struct BridgeEvents {
    publisher: Pub<Event, Ts>,
    rate_hz: f64,
    /// The last cycle this bridge saw (what an event refers to).
    pub last_seq: AtomicU64,
    pub kept: Mutex<Vec<ipc_types::messages::EventRecord>>,
}

impl BridgeEvents {
    pub fn new(link: &Link<Ts>, rate_hz: f64) -> Result<BridgeEvents> {
        Ok(BridgeEvents {
            publisher: link.publisher()?,
            rate_hz,
            last_seq: AtomicU64::new(0),
            kept: Mutex::new(Vec::new()),
        })
    }

    pub fn raise(&self, kind: EventKind, value: u64) {
        let seq = self.last_seq.load(Ordering::Relaxed);
        let mut event = link::event(Process::Bridge, kind, seq, seq as f64 / self.rate_hz, value);
        event.stamp_ns = now_ns();
        let _ = link::publish(&self.publisher, event);
        if let Some(record) = event.record() {
            self.kept.lock().expect("events lock").push(record);
        }
        runtime::say!(
            "hil-bridge: {kind} at cycle {seq} ({:.1} ms)",
            value as f64 / 1e6
        );
    }
}
