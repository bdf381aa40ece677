//! The contract in machine-readable form, for processes written in other languages: every
//! payload's size, alignment and fields with their offsets, the enumerations and flag
//! bits, the constants, and the service names and QoS a foreign process must match
//! (`hil contract --json` prints [`contract`]). Everything is read off the Rust types
//! here (`offset_of!`, `size_of`, `align_of`, the type names), by the one declaration of
//! each message ([`crate::message!`]), so a binding can be checked against the build it
//! talks to instead of trusted; docs/CONTRACT.md explains what the numbers mean.

use crate::declare::Message;
use crate::kinds::{AnnounceKind, EventKind, Process, StampFault};
use crate::messages::{
    Announce, BATCH, CycleStamps, Event, State, Telemetry, TelemetryBatch, Torque, Truth,
    TruthBatch, cycle_flags, plant_flags, torque_flags,
};
use crate::services::{self, Topic, Wake};
use crate::{CONTRACT_VERSION, MAX_DOF};
use serde::Serialize;
use std::mem::{align_of, size_of};

/// The whole contract of this build.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Contract {
    pub contract_version: u32,
    pub max_dof: usize,
    /// Cycles a batch payload holds at most ([`crate::messages::BATCH`]).
    pub batch: usize,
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
    /// The declaration's doc lines (for the C header; not in the JSON).
    #[serde(skip)]
    pub doc: &'static [&'static str],
}

impl TypeLayout {
    /// The layout of declared message `T` from its fields (sorted into offset order).
    pub fn of<T: Message>(mut fields: Vec<FieldLayout>) -> TypeLayout {
        fields.sort_by_key(|f| f.offset);
        TypeLayout {
            name: T::NAME,
            type_name: T::TYPE_NAME,
            size: size_of::<T>(),
            align: align_of::<T>(),
            fields,
            doc: T::DOC,
        }
    }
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
    /// The field's doc lines (for the C header; not in the JSON).
    #[serde(skip)]
    pub doc: &'static [&'static str],
}

impl FieldLayout {
    /// A field of type `F` at `offset`.
    pub fn of<F: FieldType>(
        name: &'static str,
        offset: usize,
        doc: &'static [&'static str],
    ) -> FieldLayout {
        FieldLayout {
            name,
            offset,
            size: size_of::<F>(),
            ty: F::TYPE,
            count: F::COUNT,
            doc,
        }
    }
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

/// How a field's Rust type appears in the contract: `COUNT` elements of `TYPE` (a
/// primitive, or a declared struct, which implements it by its name).
pub trait FieldType {
    const TYPE: &'static str;
    const COUNT: usize = 1;
}

impl FieldType for u32 {
    const TYPE: &'static str = "u32";
}
impl FieldType for u64 {
    const TYPE: &'static str = "u64";
}
impl FieldType for f64 {
    const TYPE: &'static str = "f64";
}
/// A joint vector or a batch's items: arrays of one element type.
impl<T: FieldType, const N: usize> FieldType for [T; N] {
    const TYPE: &'static str = T::TYPE;
    const COUNT: usize = N * T::COUNT;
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

fn bits(all: &[(&'static str, u32)]) -> Vec<Named> {
    all.iter()
        .map(|&(name, value)| Named {
            name,
            value: u64::from(value),
        })
        .collect()
}

/// The contract of this build.
pub fn contract() -> Contract {
    let types = vec![
        CycleStamps::layout(),
        State::layout(),
        Torque::layout(),
        Truth::layout(),
        Telemetry::layout(),
        TruthBatch::layout(),
        TelemetryBatch::layout(),
        Event::layout(),
        Announce::layout(),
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
    let flags = vec![
        FlagSet {
            name: "plant_flags",
            field: "State.flags",
            bits: bits(plant_flags::ALL),
        },
        FlagSet {
            name: "cycle_flags",
            field: "Truth.flags",
            bits: bits(cycle_flags::ALL),
        },
        FlagSet {
            name: "torque_flags",
            field: "Torque.flags",
            bits: bits(torque_flags::ALL),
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
        batch: BATCH,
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
mod tests;
