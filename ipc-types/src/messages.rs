//! Message layouts. All are `#[repr(C)]`, fixed size and `ZeroCopySend` with a stable
//! type name, so a sample is written in place in shared memory and never serialised.
//! Every message carries the cycle it belongs to (`seq`), a `CLOCK_MONOTONIC` stamp in
//! nanoseconds taken when it was sent, and the number of joints used (`dof`).
//! Each is declared once ([`crate::message!`]); its layout, codec and C mirror follow.

use crate::Joints;
use crate::codec::{WireCodec, WireError, WireRead, WireWrite};
use crate::declare::Message;
pub use crate::kinds::{AnnounceKind, EventKind, Process, StampFault};
use crate::layout::{FieldLayout, FieldType, TypeLayout};
use crate::message;
use std::mem::offset_of;

message! {
    /// Measured joint state of cycle `seq`, what a real robot's encoders give (plant -> controller).
    #[type_name("hil::State")]
    pub struct State {
        pub seq: u64,
        pub stamp_ns: u64 as stamp,
        /// Simulation time of this sample (s).
        pub t: f64,
        pub dof: u32 as dof,
        /// [`plant_flags`] of the plant at this sample.
        pub flags: u32,
        pub q: Joints as lanes,
        pub dq: Joints as lanes,
    }
}

message! {
    /// Torque command answering state `answers` (controller -> plant).
    #[type_name("hil::Torque")]
    pub struct Torque {
        /// The state seq this torque answers; the plant rejects any other as stale.
        pub answers: u64,
        /// When the controller sent it: the plant judges the deadline by this stamp.
        pub stamp_ns: u64 as stamp,
        /// When the controller received the state it answers (the first hop ends here).
        pub received_ns: u64 as stamp,
        /// Identifies one controller incarnation (pid and start time); a new value after a
        /// restart is how the plant knows a fresh controller took over.
        pub controller_id: u64,
        pub dof: u32 as dof,
        /// [`torque_flags`] of the controller for this answer.
        pub flags: u32,
        pub u: Joints as lanes,
    }
}

message! {
    /// Ground truth of cycle `seq` for evaluation only (plant -> monitor). The controller
    /// must never subscribe to it.
    #[type_name("hil::Truth")]
    pub struct Truth {
        pub seq: u64,
        pub stamp_ns: u64 as stamp,
        pub t: f64,
        pub dof: u32 as dof,
        /// [`cycle_flags`] describing what happened in this cycle.
        pub flags: u32,
        /// State sent -> answering torque sent (ns), for an on-time torque; 0 otherwise.
        pub latency_ns: u64,
        pub stamps: CycleStamps,
        /// True acceleration at (t_k, x_k) with the torque applied in this cycle.
        pub qdd: Joints as lanes,
        /// External disturbance d(t_k).
        pub disturbance: Joints as lanes,
        /// Torque the plant applied this cycle (accepted, held or zero when braked).
        pub applied_u: Joints as lanes,
        /// The state sent this cycle, as the controller received it: the monitor records it
        /// from here rather than subscribing to `state` (one subscriber less for the plant
        /// to deliver to, and one receive less per cycle for the monitor).
        pub state: State,
    }
}

message! {
    /// When each step of a cycle happened (`CLOCK_MONOTONIC` ns; 0 for a step that did not
    /// happen): the hops of its latency, and what a miss is explained by.
    #[derive(serde::Serialize, serde::Deserialize)]
    pub struct CycleStamps {
        /// When the cycle was due (in lockstep: when it started).
        pub tick_ns: u64 as stamp,
        /// The plant sent the state.
        pub state_sent_ns: u64 as stamp,
        /// The controller received the state (from the torque's `received_ns`).
        pub state_received_ns: u64 as stamp,
        /// The controller sent the torque.
        pub torque_sent_ns: u64 as stamp,
        /// The plant saw the torque.
        pub torque_seen_ns: u64 as stamp,
        /// The cycle's deadline (0 in lockstep, which has none).
        pub deadline_ns: u64 as stamp,
    }
}

impl CycleStamps {
    /// Why the answer's stamps are impossible, if they are: every process reads the
    /// same clock, so state sent <= received <= torque sent <= torque seen, and a
    /// controller that set its stamps sets neither to 0.
    pub fn answer_fault(&self) -> Option<StampFault> {
        let (sent, received, torque, seen) = (
            self.state_sent_ns,
            self.state_received_ns,
            self.torque_sent_ns,
            self.torque_seen_ns,
        );
        if received == 0 || torque == 0 {
            Some(StampFault::Zero)
        } else if torque < sent {
            Some(StampFault::SentBeforeStateSent)
        } else if received < sent {
            Some(StampFault::ReceivedBeforeStateSent)
        } else if received > torque {
            Some(StampFault::ReceivedAfterSent)
        } else if torque > seen {
            Some(StampFault::SentAfterSeen)
        } else {
            None
        }
    }
}

message! {
    /// Controller telemetry answering state `seq` (controller -> monitor).
    #[type_name("hil::Telemetry")]
    pub struct Telemetry {
        pub seq: u64,
        pub stamp_ns: u64 as stamp,
        pub t: f64,
        /// Messages this controller incarnation has sent, counting from 0: a gap means a
        /// telemetry sample was lost (a gap in `seq` may only mean a skipped state).
        pub count: u64,
        pub controller_id: u64,
        pub dof: u32 as dof,
        pub _reserved: u32,
        pub qd: Joints as lanes,
        pub e1: Joints as lanes,
        /// Disturbance estimate used in this torque.
        pub dhat: Joints as lanes,
        /// Observer's velocity estimate.
        pub xhat: Joints as lanes,
        /// f0(x_k) + B0(x_k) u_k: the nominal model's acceleration with this torque.
        pub nominal_acc: Joints as lanes,
        pub u: Joints as lanes,
    }
}

message! {
    /// Something worth recording that is not a per-cycle sample: plant safety reactions,
    /// injected faults, process announcements (any process -> monitor).
    #[type_name("hil::Event")]
    pub struct Event {
        /// Plant cycle the event refers to (or the last one the sender saw).
        pub seq: u64,
        pub stamp_ns: u64 as stamp,
        pub t: f64,
        /// [`EventKind`] as u32.
        pub kind: u32,
        /// [`Process`] that raised it, as u32.
        pub source: u32,
        /// Kind-specific number (e.g. a count, a pid, a duration in ns).
        pub value: u64,
    }
}

message! {
    /// Start-up and liveness announcements on the `control` service.
    #[type_name("hil::Announce")]
    pub struct Announce {
        /// [`Process`] as u32.
        pub process: u32,
        /// [`AnnounceKind`] as u32.
        pub kind: u32,
        pub pid: u32,
        /// [`crate::CONTRACT_VERSION`] of the sender: a peer of another contract is refused.
        pub contract: u32,
        pub instance_id: u64,
        pub stamp_ns: u64 as stamp,
        /// For `RunEnd`: the last cycle the plant ran.
        pub cycles: u64,
    }
}

/// Cycles a lockstep batch of the monitoring streams holds at most: the monitor pays one
/// receive per batch instead of one per cycle, which on two cores is what it costs the
/// loop most (each receive contends for the queue's cache line with the sender).
pub const BATCH: usize = 32;

/// Up to [`BATCH`] consecutive messages of one monitoring stream in one sample: in
/// lockstep the plant sends its truths as [`TruthBatch`]es and the built-in controller
/// its telemetry as [`TelemetryBatch`]es (real time sends them one by one, at once).
/// `items[..len]` are used, in the order they were sent; the rest are zero.
#[derive(Debug, Clone, Copy, PartialEq)]
#[repr(C)]
pub struct Batch<T> {
    /// Messages used, 1 to [`BATCH`].
    pub len: u32,
    pub _reserved: u32,
    pub items: [T; BATCH],
}

/// The one generic message: each batch type names its items and its iceoryx2 type
/// name once here, and gets its marker and layout from its fields below.
macro_rules! batch {
    ($(#[doc = $doc:literal])* $alias:ident = Batch<$item:ident>, $type_name:literal) => {
        $(#[doc = $doc])*
        pub type $alias = Batch<$item>;

        crate::__zero_copy_send!($alias, [$type_name], [u32, [$item; BATCH]]);

        impl FieldType for $alias {
            const TYPE: &'static str = stringify!($alias);
        }

        impl Message for $alias {
            const NAME: &'static str = stringify!($alias);
            const TYPE_NAME: Option<&'static str> = Some($type_name);
            const DOC: &'static [&'static str] = &[$($doc),*];
            fn layout() -> TypeLayout {
                TypeLayout::of::<Self>(vec![
                    FieldLayout::of::<u32>("len", offset_of!($alias, len), BATCH_LEN_DOC),
                    FieldLayout::of::<u32>("_reserved", offset_of!($alias, _reserved), &[]),
                    FieldLayout::of::<[$item; BATCH]>("items", offset_of!($alias, items), &[]),
                ])
            }
        }
    };
}

const BATCH_LEN_DOC: &[&str] = &[" Messages used, 1 to [`BATCH`]."];

batch!(
    /// Truths of up to [`BATCH`] cycles (plant -> monitor, lockstep).
    TruthBatch = Batch<Truth>,
    "hil::TruthBatch"
);
batch!(
    /// Telemetry of up to [`BATCH`] cycles (controller -> monitor, lockstep).
    TelemetryBatch = Batch<Telemetry>,
    "hil::TelemetryBatch"
);

/// Field by field, as [`Batch`] declares them: every item, used or not, so the plain
/// form keeps the fixed size of the struct.
impl<T: WireCodec + Copy + Default> WireCodec for Batch<T> {
    fn write_to<W: WireWrite + ?Sized>(&self, w: &mut W) {
        self.len.write_to(w);
        self._reserved.write_to(w);
        self.items.write_to(w);
    }

    fn read_from<R: WireRead + ?Sized>(r: &mut R) -> Result<Self, WireError> {
        Ok(Batch {
            len: u32::read_from(r)?,
            _reserved: u32::read_from(r)?,
            items: <[T; BATCH]>::read_from(r)?,
        })
    }
}

impl<T: Copy + Default> Default for Batch<T> {
    fn default() -> Self {
        Batch {
            len: 0,
            _reserved: 0,
            items: [T::default(); BATCH],
        }
    }
}

impl<T: Copy> Batch<T> {
    /// The messages used, in order (a `len` beyond [`BATCH`] from a foreign sender is
    /// read as a full batch, never past the end).
    pub fn items(&self) -> &[T] {
        &self.items[..(self.len as usize).min(BATCH)]
    }

    /// Appends `item`; `true` when the batch is now full.
    pub fn push(&mut self, item: T) -> bool {
        let at = (self.len as usize).min(BATCH - 1);
        self.items[at] = item;
        self.len = (at + 1) as u32;
        at + 1 == BATCH
    }

    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    pub fn clear(&mut self) {
        self.len = 0;
    }
}

/// A set of flag bits, declared once: the constants and the list of them by name (for
/// the contract's JSON and C header).
macro_rules! flag_bits {
    ($(#[doc = $doc:literal])* $module:ident { $($(#[doc = $bdoc:literal])* $bit:ident = $value:expr,)+ }) => {
        $(#[doc = $doc])*
        pub mod $module {
            $($(#[doc = $bdoc])* pub const $bit: u32 = $value;)+
            /// Every bit, by name, lowest first.
            pub const ALL: &[(&str, u32)] = &[$((stringify!($bit), $bit)),+];
        }
    };
}

flag_bits!(
    /// Bits of [`State::flags`].
    plant_flags {
        /// The brake is engaged and `safe_stop` latched.
        BRAKED = 1 << 0,
    }
);

flag_bits!(
    /// Bits of [`Torque::flags`].
    torque_flags {
        /// The controller noticed its clock jump (a host stall) while waiting for or
        /// answering this state.
        HOST_STALL = 1 << 0,
    }
);

flag_bits!(
    /// Bits of [`Truth::flags`].
    cycle_flags {
        /// No valid torque arrived before the deadline; the previous one was held.
        MISSED = 1 << 0,
        /// A torque answering an older state was received and rejected in this cycle.
        STALE_REJECTED = 1 << 1,
        /// A non-finite torque was received and rejected in this cycle.
        NONFINITE_REJECTED = 1 << 2,
        /// The applied torque was clipped at the actuator limit.
        SATURATED = 1 << 3,
        /// The brake was engaged during this cycle.
        BRAKED = 1 << 4,
        /// A torque of the wrong dimension was received and rejected.
        MALFORMED_REJECTED = 1 << 5,
        /// The torque answering this cycle was sent after its deadline and rejected.
        LATE_REJECTED = 1 << 6,
        /// A process noticed its clock jump (a host stall) during this cycle.
        HOST_STALL = 1 << 7,
        /// A torque claiming to answer a cycle not sent yet was received and dropped.
        FUTURE_REJECTED = 1 << 8,
        /// The torque answering this cycle had impossible stamps and was rejected.
        STAMPS_REJECTED = 1 << 9,
    }
);

impl Event {
    /// The event with its kinds decoded; `None` for a kind or source this build does not
    /// know (a peer of a newer contract).
    pub fn record(&self) -> Option<EventRecord> {
        Some(EventRecord {
            cycle: self.seq,
            t: self.t,
            stamp_ns: self.stamp_ns,
            kind: EventKind::from_u32(self.kind)?,
            source: Process::from_u32(self.source)?,
            value: self.value,
        })
    }
}

/// An [`Event`] as files and recordings keep it: kinds by name.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct EventRecord {
    pub cycle: u64,
    pub t: f64,
    pub stamp_ns: u64,
    pub kind: EventKind,
    pub source: Process,
    pub value: u64,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn answer_stamps_out_of_order_or_zero_are_faults() {
        let stamps = |sent, received, torque, seen| CycleStamps {
            state_sent_ns: sent,
            state_received_ns: received,
            torque_sent_ns: torque,
            torque_seen_ns: seen,
            ..Default::default()
        };
        assert_eq!(stamps(10, 20, 30, 40).answer_fault(), None);
        // The in-process transport: no time passes between send and answer.
        assert_eq!(stamps(10, 10, 10, 10).answer_fault(), None);
        let cases = [
            (stamps(10, 0, 30, 40), StampFault::Zero),
            (stamps(10, 20, 0, 40), StampFault::Zero),
            (stamps(10, 5, 8, 40), StampFault::SentBeforeStateSent),
            (stamps(10, 5, 30, 40), StampFault::ReceivedBeforeStateSent),
            (stamps(10, 35, 30, 40), StampFault::ReceivedAfterSent),
            (stamps(10, 20, 50, 40), StampFault::SentAfterSeen),
        ];
        for (s, fault) in cases {
            assert_eq!(s.answer_fault(), Some(fault), "{s:?}");
        }
    }

    /// A batch fills in order, says when it is full, and never reads past its end.
    #[test]
    fn a_batch_fills_in_order_and_reads_only_what_it_holds() {
        let mut batch = TruthBatch::default();
        assert!(batch.is_empty() && batch.items().is_empty());
        for seq in 0..BATCH as u64 {
            let full = batch.push(Truth {
                seq,
                ..Truth::default()
            });
            assert_eq!(full, seq + 1 == BATCH as u64);
        }
        let seqs: Vec<u64> = batch.items().iter().map(|t| t.seq).collect();
        assert_eq!(seqs, (0..BATCH as u64).collect::<Vec<_>>());
        batch.clear();
        assert!(batch.items().is_empty());
        batch.len = u32::MAX;
        assert_eq!(
            batch.items().len(),
            BATCH,
            "a bad length reads a full batch only"
        );
    }
}
