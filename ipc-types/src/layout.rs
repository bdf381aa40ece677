//! The contract in machine-readable form, for processes written in other languages: every
//! payload's size, alignment and fields with their offsets, the enumerations and flag
//! bits, the constants, and the service names and QoS a foreign process must match
//! (`hil contract --json` prints [`contract`]). Everything is read off the Rust types
//! here (`offset_of!`, `size_of`, `align_of`, the `#[type_name]`s), so a binding can be
//! checked against the build it talks to instead of trusted; docs/CONTRACT.md explains
//! what the numbers mean.

use crate::kinds::{AnnounceKind, EventKind, Process, StampFault};
use crate::messages::{
    Announce, BATCH, CycleStamps, Event, State, Telemetry, TelemetryBatch, Torque, Truth,
    TruthBatch, cycle_flags, plant_flags, torque_flags,
};
use crate::services::{self, Topic, Wake};
use crate::{CONTRACT_VERSION, Joints, MAX_DOF};
use iceoryx2::prelude::ZeroCopySend;
use serde::Serialize;
use std::mem::{align_of, offset_of, size_of};

/// The whole contract of this build.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Contract {
    pub contract_version: u32,
    pub max_dof: usize,
    /// Every number is in the machine's byte order; the processes of a run share one host.
    pub byte_order: &'static str,
    /// The clock of every `*_ns` stamp.
    pub clock: &'static str,
    /// Payloads and the structs nested in them, in dependency order (nested first).
    pub types: Vec<TypeLayout>,
    pub enums: Vec<EnumLayout>,
    pub flags: Vec<FlagSet>,
    pub services: ServiceLayout,
}

/// One `#[repr(C)]` struct.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TypeLayout {
    /// The Rust name (`State`).
    pub name: &'static str,
    /// The iceoryx2 type name a port must declare (`hil::State`); `None` for a struct that
    /// only travels inside a payload.
    pub type_name: Option<&'static str>,
    pub size: usize,
    pub align: usize,
    /// In offset order; they tile the struct (no padding in any of them).
    pub fields: Vec<FieldLayout>,
}

/// One field: `count` elements of `ty` (a primitive such as `u64`, or a struct of
/// [`Contract::types`]) at `offset`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FieldLayout {
    pub name: &'static str,
    pub offset: usize,
    pub size: usize,
    #[serde(rename = "type")]
    pub ty: &'static str,
    pub count: usize,
}

/// An enumeration carried as `u32`: its names (as in JSON files) and values.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct EnumLayout {
    pub name: &'static str,
    pub values: Vec<Named>,
}

/// A named number.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Named {
    pub name: &'static str,
    pub value: u64,
}

/// The bits of a `flags` field.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FlagSet {
    pub name: &'static str,
    /// `Type.field` that carries them.
    pub field: &'static str,
    pub bits: Vec<Named>,
}

/// How a run's services are named and configured.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ServiceLayout {
    /// The iceoryx2 config's `global.prefix`; `{run_id}` stands for the run id.
    pub prefix: String,
    /// Service names; `{topic}` is a topic's or a wake-up event's name.
    pub service_name: String,
    pub max_run_id_len: usize,
    /// The characters a run id may have, besides ASCII letters and digits.
    pub run_id_extra_chars: &'static str,
    /// Each process's iceoryx2 node is named after its role (the [`Process`] names):
    /// liveness (a dead node) is read from that name.
    pub node_names: Vec<&'static str>,
    /// The user header of every pub-sub service (none).
    pub user_header: &'static str,
    pub topics: Vec<TopicLayout>,
    pub wake: Vec<WakeLayout>,
    pub max_publishers: usize,
    pub max_subscribers: usize,
    pub max_nodes: usize,
    pub subscriber_max_buffer_size: usize,
    pub subscriber_max_borrowed_samples: usize,
    pub publisher_max_loaned_samples: usize,
    pub max_notifiers: usize,
    pub max_listeners: usize,
    /// Per mode (`lockstep`, `realtime`).
    pub delivery: Vec<DeliveryLayout>,
    /// Queue depth each role's subscriber asks for.
    pub subscriber_buffers: Vec<Named>,
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TopicLayout {
    pub topic: &'static str,
    /// The Rust name of its payload type (see [`Contract::types`]).
    pub payload: &'static str,
    pub history_size: usize,
    /// The service's `subscriber_max_buffer_size` for this topic.
    pub subscriber_max_buffer_size: usize,
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct WakeLayout {
    /// The event service's topic part (`state.wake`).
    pub name: &'static str,
    /// The pub-sub topic whose samples it announces.
    pub announces: &'static str,
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DeliveryLayout {
    pub mode: &'static str,
    pub safe_overflow: bool,
    /// `retry_until_delivered` or `discard_data`.
    pub backpressure: &'static str,
    /// 1: truths and telemetry one by one; more: in batches of up to this many.
    pub monitor_batch: usize,
}

/// How a field's Rust type appears in the contract.
trait Wire {
    const TYPE: &'static str;
    const COUNT: usize = 1;
}

impl Wire for u32 {
    const TYPE: &'static str = "u32";
}
impl Wire for u64 {
    const TYPE: &'static str = "u64";
}
impl Wire for f64 {
    const TYPE: &'static str = "f64";
}
impl Wire for Joints {
    const TYPE: &'static str = "f64";
    const COUNT: usize = MAX_DOF;
}
impl Wire for CycleStamps {
    const TYPE: &'static str = "CycleStamps";
}
impl Wire for State {
    const TYPE: &'static str = "State";
}
impl Wire for [Truth; BATCH] {
    const TYPE: &'static str = "Truth";
    const COUNT: usize = BATCH;
}
impl Wire for [Telemetry; BATCH] {
    const TYPE: &'static str = "Telemetry";
    const COUNT: usize = BATCH;
}

/// A field of `T` at `offset`; `probe` only names the field, for its type.
fn field<T, F: Wire>(name: &'static str, offset: usize, _probe: fn(&T) -> &F) -> FieldLayout {
    FieldLayout {
        name,
        offset,
        size: size_of::<F>(),
        ty: F::TYPE,
        count: F::COUNT,
    }
}

/// The iceoryx2 type name of a payload.
fn type_name<T: ZeroCopySend>() -> &'static str {
    // SAFETY: reading the name has no precondition; the trait marks it unsafe for
    // implementors, who must keep names unique.
    unsafe { <T as ZeroCopySend>::type_name() }
}

/// The layout of a struct from its field list. The destructuring pattern (no `..`) makes
/// a field missing from the list a compile error, so the layout cannot fall behind.
macro_rules! layout {
    ($ty:ident, $type_name:expr, { $($field:ident),+ $(,)? }) => {{
        #[allow(dead_code)]
        fn every_field_is_listed(v: &$ty) {
            let $ty { $($field: _),+ } = v;
        }
        let mut fields = vec![$(field::<$ty, _>(stringify!($field), offset_of!($ty, $field), |v| &v.$field)),+];
        fields.sort_by_key(|f| f.offset);
        TypeLayout {
            name: stringify!($ty),
            type_name: $type_name,
            size: size_of::<$ty>(),
            align: align_of::<$ty>(),
            fields,
        }
    }};
}

fn enumeration<E: Copy>(
    name: &'static str,
    all: &[E],
    value: fn(E) -> u32,
    text: fn(E) -> &'static str,
) -> EnumLayout {
    EnumLayout {
        name,
        values: all
            .iter()
            .map(|&v| Named {
                name: text(v),
                value: u64::from(value(v)),
            })
            .collect(),
    }
}

macro_rules! bits {
    ($module:ident :: { $($bit:ident),+ $(,)? }) => {
        vec![$(Named { name: stringify!($bit), value: u64::from($module::$bit) }),+]
    };
}

/// The contract of this build.
pub fn contract() -> Contract {
    let types = vec![
        layout!(CycleStamps, None, {
            tick_ns, state_sent_ns, state_received_ns, torque_sent_ns, torque_seen_ns, deadline_ns,
        }),
        layout!(State, Some(type_name::<State>()), { seq, stamp_ns, t, dof, flags, q, dq }),
        layout!(Torque, Some(type_name::<Torque>()), {
            answers, stamp_ns, received_ns, controller_id, dof, flags, u,
        }),
        layout!(Truth, Some(type_name::<Truth>()), {
            seq, stamp_ns, t, dof, flags, latency_ns, stamps, qdd, disturbance, applied_u,
            state,
        }),
        layout!(Telemetry, Some(type_name::<Telemetry>()), {
            seq, stamp_ns, t, count, controller_id, dof, _reserved, qd, e1, dhat, xhat,
            nominal_acc, u,
        }),
        layout!(TruthBatch, Some(type_name::<TruthBatch>()), { len, _reserved, items }),
        layout!(TelemetryBatch, Some(type_name::<TelemetryBatch>()), {
            len, _reserved, items,
        }),
        layout!(Event, Some(type_name::<Event>()), { seq, stamp_ns, t, kind, source, value }),
        layout!(Announce, Some(type_name::<Announce>()), {
            process, kind, pid, contract, instance_id, stamp_ns, cycles,
        }),
    ];
    let enums = vec![
        enumeration("Process", Process::ALL, |v| v as u32, Process::as_str),
        enumeration(
            "AnnounceKind",
            AnnounceKind::ALL,
            |v| v as u32,
            AnnounceKind::as_str,
        ),
        enumeration("EventKind", EventKind::ALL, |v| v as u32, EventKind::as_str),
        enumeration(
            "StampFault",
            StampFault::ALL,
            |v| v as u32,
            StampFault::as_str,
        ),
    ];
    // A new flag bit is added here too.
    let flags = vec![
        FlagSet {
            name: "plant_flags",
            field: "State.flags",
            bits: bits!(plant_flags::{ BRAKED }),
        },
        FlagSet {
            name: "cycle_flags",
            field: "Truth.flags",
            bits: bits!(cycle_flags::{
                MISSED, STALE_REJECTED, NONFINITE_REJECTED, SATURATED, BRAKED,
                MALFORMED_REJECTED, LATE_REJECTED, HOST_STALL, FUTURE_REJECTED,
                STAMPS_REJECTED,
            }),
        },
        FlagSet {
            name: "torque_flags",
            field: "Torque.flags",
            bits: bits!(torque_flags::{ HOST_STALL }),
        },
    ];
    let delivery = |mode, qos: services::DeliveryQos| DeliveryLayout {
        mode,
        safe_overflow: qos.safe_overflow,
        backpressure: if qos.retry_until_delivered {
            "retry_until_delivered"
        } else {
            "discard_data"
        },
        monitor_batch: qos.monitor_batch,
    };
    let buffer = |name, value: usize| Named {
        name,
        value: value as u64,
    };
    let services = ServiceLayout {
        prefix: services::run_prefix("{run_id}"),
        service_name: services::service_name("{run_id}", "{topic}"),
        max_run_id_len: services::MAX_RUN_ID_LEN,
        run_id_extra_chars: "_-",
        node_names: Process::ALL.iter().map(|p| p.as_str()).collect(),
        user_header: "()",
        topics: Topic::ALL
            .iter()
            .map(|&t| TopicLayout {
                topic: t.as_str(),
                payload: t.payload(),
                history_size: t.history_size(),
                subscriber_max_buffer_size: t.max_buffer(),
            })
            .collect(),
        wake: Wake::ALL
            .iter()
            .map(|&w| WakeLayout {
                name: w.as_str(),
                announces: w.topic().as_str(),
            })
            .collect(),
        max_publishers: services::MAX_PUBLISHERS,
        max_subscribers: services::MAX_SUBSCRIBERS,
        max_nodes: services::MAX_NODES,
        subscriber_max_buffer_size: services::MONITOR_BUFFER,
        subscriber_max_borrowed_samples: services::SUBSCRIBER_MAX_BORROWED_SAMPLES,
        publisher_max_loaned_samples: services::PUBLISHER_MAX_LOANED_SAMPLES,
        max_notifiers: services::MAX_NOTIFIERS,
        max_listeners: services::MAX_LISTENERS,
        delivery: vec![
            delivery("lockstep", services::LOCKSTEP_DELIVERY),
            delivery("realtime", services::REALTIME_DELIVERY),
        ],
        subscriber_buffers: vec![
            buffer("controller_state", services::CONTROLLER_STATE_BUFFER),
            buffer("plant_torque", services::PLANT_TORQUE_BUFFER),
            buffer("monitor", services::MONITOR_BUFFER),
            buffer("monitor_batch", services::MONITOR_BATCH_BUFFER),
            buffer("control", services::CONTROL_HISTORY),
        ],
    };
    Contract {
        contract_version: CONTRACT_VERSION,
        max_dof: MAX_DOF,
        byte_order: if cfg!(target_endian = "little") {
            "little"
        } else {
            "big"
        },
        clock: "CLOCK_MONOTONIC",
        types,
        enums,
        flags,
        services,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn layout(name: &str) -> TypeLayout {
        contract()
            .types
            .into_iter()
            .find(|t| t.name == name)
            .unwrap_or_else(|| panic!("{name} missing"))
    }

    /// Fields tile each struct: consecutive, no gap, no overlap, up to its size. A
    /// foreign mirror with the same fields in order then has the same layout with any
    /// C-like packing rule.
    #[test]
    fn fields_tile_every_struct_without_padding() {
        for t in contract().types {
            let mut end = 0;
            for f in &t.fields {
                assert_eq!(
                    f.offset, end,
                    "{}.{} starts at {}",
                    t.name, f.name, f.offset
                );
                assert_eq!(f.offset % t.align.min(f.size), 0, "{}.{}", t.name, f.name);
                end = f.offset + f.size;
            }
            assert_eq!(
                end, t.size,
                "{} ends at {end}, its size is {}",
                t.name, t.size
            );
        }
    }

    /// Spot checks against the types themselves, so the generator is tested too.
    #[test]
    fn the_layout_is_read_off_the_types() {
        let torque = layout("Torque");
        assert_eq!(torque.type_name, Some("hil::Torque"));
        assert_eq!(torque.size, size_of::<Torque>());
        let u = torque.fields.iter().find(|f| f.name == "u").unwrap();
        assert_eq!(
            (u.offset, u.size, u.ty, u.count),
            (offset_of!(Torque, u), 8 * MAX_DOF, "f64", MAX_DOF)
        );
        let truth = layout("Truth");
        let stamps = truth.fields.iter().find(|f| f.name == "stamps").unwrap();
        assert_eq!(
            (stamps.ty, stamps.size),
            ("CycleStamps", size_of::<CycleStamps>())
        );
        assert_eq!(layout("CycleStamps").type_name, None);
        let batch = layout("TruthBatch");
        let items = batch.fields.iter().find(|f| f.name == "items").unwrap();
        assert_eq!(
            (items.offset, items.ty, items.count, batch.size),
            (8, "Truth", BATCH, 8 + BATCH * size_of::<Truth>())
        );
        // Every payload has a type name of its own (iceoryx2 matches ports by it).
        let c = contract();
        let mut names: Vec<_> = c.types.iter().filter_map(|t| t.type_name).collect();
        assert_eq!(names.len(), c.services.topics.len());
        names.dedup();
        assert_eq!(names.len(), c.services.topics.len());
    }

    #[test]
    fn enums_flags_and_services_are_complete() {
        let c = contract();
        let values = |name: &str| {
            c.enums
                .iter()
                .find(|e| e.name == name)
                .unwrap()
                .values
                .iter()
                .map(|v| (v.name, v.value))
                .collect::<Vec<_>>()
        };
        assert_eq!(values("Process").len(), Process::ALL.len());
        assert!(values("Process").contains(&("controller", Process::Controller as u64)));
        assert!(values("EventKind").contains(&("brake_engaged", EventKind::BrakeEngaged as u64)));
        assert!(values("AnnounceKind").contains(&("hello", AnnounceKind::Hello as u64)));
        // The contract violations a binding may see in the plant's events and flags.
        for (name, kind) in [
            ("future_torque", EventKind::FutureTorque),
            ("impossible_stamps", EventKind::ImpossibleStamps),
        ] {
            assert!(values("EventKind").contains(&(name, kind as u64)), "{name}");
        }
        assert_eq!(values("StampFault").len(), StampFault::ALL.len());
        assert!(values("StampFault").contains(&("zero", StampFault::Zero as u64)));
        // The cycle flags are distinct single bits from bit 0 up.
        let cycle = &c
            .flags
            .iter()
            .find(|f| f.name == "cycle_flags")
            .unwrap()
            .bits;
        let mut all = 0;
        for (i, b) in cycle.iter().enumerate() {
            assert_eq!(b.value, 1 << i, "{}", b.name);
            all |= b.value;
        }
        assert_eq!(all, (1 << cycle.len()) - 1);
        for name in ["FUTURE_REJECTED", "STAMPS_REJECTED"] {
            assert!(cycle.iter().any(|b| b.name == name), "{name}");
        }
        // Every topic's payload is a listed type; every wake-up announces a topic.
        for t in &c.services.topics {
            assert!(
                c.types.iter().any(|ty| ty.name == t.payload),
                "{}",
                t.payload
            );
        }
        for w in &c.services.wake {
            assert!(c.services.topics.iter().any(|t| t.topic == w.announces));
        }
        // A batch topic queues the same cycles as a one-by-one topic, in fewer samples.
        let buffer = |name: &str| {
            let t = c.services.topics.iter().find(|t| t.topic == name).unwrap();
            t.subscriber_max_buffer_size
        };
        assert_eq!(buffer("truth.batch") * BATCH, buffer("truth"));
        assert_eq!(buffer("telemetry.batch") * BATCH, buffer("telemetry"));
        let lockstep = c.services.delivery.iter().find(|d| d.mode == "lockstep");
        assert_eq!(lockstep.unwrap().monitor_batch, BATCH);
        assert_eq!(c.services.service_name, "hil/{run_id}/{topic}");
        assert_eq!(c.services.prefix, "hil_{run_id}_");
    }

    /// The JSON form keeps field order and names a foreign reader relies on.
    #[test]
    fn the_json_form_names_every_field() {
        let json = serde_json::to_value(contract()).unwrap();
        let state = json["types"]
            .as_array()
            .unwrap()
            .iter()
            .find(|t| t["name"] == "State")
            .unwrap();
        assert_eq!(state["type_name"], "hil::State");
        assert_eq!(state["size"], size_of::<State>());
        let fields: Vec<&str> = state["fields"]
            .as_array()
            .unwrap()
            .iter()
            .map(|f| f["name"].as_str().unwrap())
            .collect();
        assert_eq!(fields, ["seq", "stamp_ns", "t", "dof", "flags", "q", "dq"]);
        assert_eq!(state["fields"][6]["type"], "f64");
        assert_eq!(state["fields"][6]["offset"], offset_of!(State, dq));
        assert_eq!(json["contract_version"], CONTRACT_VERSION);
    }
}
