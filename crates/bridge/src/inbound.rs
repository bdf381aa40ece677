//! A side's receiving half: runs in zenoh's thread, one frame at a time. It lets the
//! peer's frames in, hands each to the side's own bookkeeping, and publishes it on this
//! host's services; frames that arrive before those ports exist wait for them.

use crate::link::{Arrived, PeerWatch, Wire};
use crate::local::{BridgeEvents, Ts};
use crate::side::Spec;
use crate::wire::Frame;
use iceoryx2::port::notifier::Notifier;
use ipc_types::messages::{Announce, Event, EventKind, Telemetry};
use runtime::link::{Link, Message, Pub, publish};
use std::sync::{Arc, Mutex, OnceLock};

/// What this host receives from the other, published here.
pub struct Local<S: Spec> {
    /// The loop's sample from the other host (the state or the torque).
    data: Pub<S::In, Ts>,
    /// Woken on each `data` sample.
    data_ready: Notifier<Ts>,
    /// The other host's telemetry, on the side that receives it.
    telemetry: Option<Pub<Telemetry, Ts>>,
    pub control: Pub<Announce, Ts>,
    events: Pub<Event, Ts>,
}

impl<S: Spec> Local<S> {
    pub fn open(link: &Link<Ts>) -> anyhow::Result<Local<S>> {
        Ok(Local {
            data: link.publisher()?,
            data_ready: link.notifier(crate::side::wake_of(S::In::TOPIC))?,
            telemetry: (!S::SENDS_TELEMETRY)
                .then(|| link.publisher())
                .transpose()?,
            control: link.publisher()?,
            events: link.publisher()?,
        })
    }

    fn publish(&self, frame: &Frame) {
        // A full subscriber in real time drops (the served process counts the miss); a
        // send error here has nobody better to tell than the counters of this host's
        // processes.
        let _ = match frame {
            Frame::Telemetry(m) => self.telemetry.as_ref().map_or(Ok(()), |t| publish(t, *m)),
            Frame::Announce(a) => publish(&self.control, *a),
            Frame::Event(e) => publish(&self.events, *e),
            frame => S::incoming(frame).map_or(Ok(()), |sample| {
                let sent = publish(&self.data, sample);
                let _ = self.data_ready.notify();
                sent
            }),
        };
    }
}

/// A destination that may not exist yet: what arrives before it opens waits in order,
/// and is handed over when it does, before anything newer.
pub struct Gate<L> {
    open: OnceLock<L>,
    pending: Mutex<Vec<Frame>>,
}

impl<L> Gate<L> {
    pub fn new() -> Gate<L> {
        Gate {
            open: OnceLock::new(),
            pending: Mutex::new(Vec::new()),
        }
    }

    pub fn get(&self) -> Option<&L> {
        self.open.get()
    }

    /// Hands `frame` to the destination, or keeps it until it opens. Once open, no lock.
    pub fn pass(&self, frame: Frame, take: impl FnOnce(&L, &Frame)) {
        if let Some(to) = self.open.get() {
            return take(to, &frame);
        }
        let mut pending = self.pending.lock().expect("pending lock");
        match self.open.get() {
            Some(to) => {
                drop(pending);
                take(to, &frame);
            }
            None => pending.push(frame),
        }
    }

    /// Opens the gate on `to`, handing it what waited first.
    pub fn open(&self, to: L, take: impl Fn(&L, &Frame)) {
        let mut pending = self.pending.lock().expect("pending lock");
        for frame in pending.drain(..) {
            take(&to, &frame);
        }
        let _ = self.open.set(to);
    }
}

/// The receiving half, shared between zenoh's thread and the sending loop.
pub struct Inbound<S: Spec> {
    pub spec: S,
    pub watch: PeerWatch,
    pub wire: Arc<Wire>,
    pub local: Gate<Local<S>>,
    pub events: OnceLock<Arc<BridgeEvents>>,
}

impl<S: Spec> Inbound<S> {
    pub fn new(spec: S, wire: Arc<Wire>) -> Inbound<S> {
        Inbound {
            spec,
            watch: PeerWatch::new(),
            wire,
            local: Gate::new(),
            events: OnceLock::new(),
        }
    }

    pub fn on_bytes(&self, bytes: &[u8]) {
        let Some(Arrived {
            arrival_ns,
            frame,
            restored_after_ns,
        }) = self.watch.arrive(bytes, S::SIDE)
        else {
            return;
        };
        if let Some(silence) = restored_after_ns {
            if let Some(events) = self.events.get() {
                events.raise(EventKind::PeerBridgeRestored, silence);
            }
            self.spec.restored(&self.wire);
        }
        match frame {
            Frame::Hello(hello) => *self.watch.hello.lock().expect("hello lock") = Some(hello),
            Frame::Heartbeat { .. } => {}
            frame => {
                self.spec
                    .arrived(arrival_ns, &frame, self.events.get().map(Arc::as_ref));
                self.local.pass(frame, Local::publish);
            }
        }
    }

    /// This host's ports exist: what waited for them is published, then all that comes.
    pub fn open(&self, local: Local<S>, events: Arc<BridgeEvents>) {
        let _ = self.events.set(events);
        self.local.open(local, Local::publish);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use ipc_types::messages::{AnnounceKind, Process};

    /// An announcement told apart by `seq` alone (its clock stamp cleared).
    fn announce(seq: u64) -> Frame {
        let mut a = runtime::link::announce(Process::Controller, AnnounceKind::Hello, 1, seq);
        a.stamp_ns = 0;
        Frame::Announce(a)
    }

    fn record(to: &Mutex<Vec<Frame>>, frame: &Frame) {
        to.lock().unwrap().push(frame.clone());
    }

    #[test]
    fn frames_before_the_gate_opens_are_handed_over_first_and_in_order() {
        let gate: Gate<Mutex<Vec<Frame>>> = Gate::new();
        gate.pass(announce(1), record);
        gate.pass(announce(2), record);
        assert!(gate.get().is_none());
        gate.open(Mutex::new(vec![]), record);
        gate.pass(announce(3), record);
        let got = gate.get().unwrap().lock().unwrap().clone();
        assert_eq!(got, vec![announce(1), announce(2), announce(3)]);
        assert!(gate.pending.lock().unwrap().is_empty());
    }

    #[test]
    fn frames_racing_the_opening_are_each_handed_over_once() {
        let gate: Arc<Gate<Mutex<Vec<Frame>>>> = Arc::new(Gate::new());
        let sender = {
            let gate = gate.clone();
            std::thread::spawn(move || (0..2000).for_each(|i| gate.pass(announce(i), record)))
        };
        std::thread::sleep(std::time::Duration::from_micros(200));
        gate.open(Mutex::new(vec![]), record);
        sender.join().unwrap();
        let got = gate.get().unwrap().lock().unwrap().clone();
        assert_eq!(got, (0..2000).map(announce).collect::<Vec<_>>());
    }
}
