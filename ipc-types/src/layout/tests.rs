//! The contract's form checked against the types it is read off.

use super::*;
use crate::messages::{BATCH, State, Torque, Truth};
use std::mem::offset_of;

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

/// The iceoryx2 type name a port declares is the one the contract lists (the marker is
/// generated from the same declaration), and a struct without one keeps the default.
#[cfg(feature = "iceoryx2")]
#[test]
fn the_zero_copy_type_names_are_the_contracts() {
    use crate::ZeroCopySend;
    fn name<T: ZeroCopySend>() -> &'static str {
        // SAFETY: reading the name has no precondition.
        unsafe { <T as ZeroCopySend>::type_name() }
    }
    let c = contract();
    let listed = |n: &str| c.types.iter().find(|t| t.name == n).unwrap().type_name;
    for (rust, marker) in [
        ("State", name::<State>()),
        ("Torque", name::<Torque>()),
        ("Truth", name::<Truth>()),
        ("Telemetry", name::<Telemetry>()),
        ("TruthBatch", name::<TruthBatch>()),
        ("TelemetryBatch", name::<TelemetryBatch>()),
        ("Event", name::<Event>()),
        ("Announce", name::<Announce>()),
    ] {
        assert_eq!(listed(rust), Some(marker), "{rust}");
        assert_eq!(marker, format!("hil::{rust}"));
    }
    assert_eq!(name::<CycleStamps>(), "ipc_types::messages::CycleStamps");
}
