//! MCAP: one channel per stream of the run (`/hil/state`, `/hil/torque`,
//! `/hil/telemetry`, `/hil/truth`, `/hil/events`), each message a JSON object described
//! by a JSON Schema, logged at the cycle's run time in ns; the recording's header as the
//! file's metadata. `/hil/telemetry` is the controller's telemetry as it was sent (its
//! claims); `/hil/truth` has the plant's truth and the figures the monitor computed from
//! it (`qd`, `e1`, `nominal_acc`, `dtilde`).

use super::{joints, t_ns};
use crate::recording::RecordingHeader;
use crate::{CycleRecord, EventRecord};
use ::mcap::records::{MessageHeader, Metadata};
use ::mcap::{McapError, WriteOptions};
use serde_json::{Map, Value, json};
use std::collections::BTreeMap;
use std::io::{Seek, Write};

/// The channels, in the order they are added.
pub const TOPICS: [&str; 5] = [
    "/hil/state",
    "/hil/torque",
    "/hil/telemetry",
    "/hil/truth",
    "/hil/events",
];

/// A message field: its name and JSON Schema type.
#[derive(Clone, Copy)]
enum Field {
    Int(&'static str),
    Num(&'static str),
    Joints(&'static str),
    Text(&'static str),
}

const STATE: &[Field] = &[
    Field::Int("cycle"),
    Field::Num("t"),
    Field::Int("plant_flags"),
    Field::Joints("q"),
    Field::Joints("dq"),
    Field::Int("state_sent_ns"),
];
const TORQUE: &[Field] = &[
    Field::Int("cycle"),
    Field::Num("t"),
    Field::Joints("u_cmd"),
    Field::Joints("u_applied"),
    Field::Int("answered"),
    Field::Int("latency_ns"),
    Field::Int("state_received_ns"),
    Field::Int("torque_sent_ns"),
    Field::Int("torque_seen_ns"),
    Field::Int("deadline_ns"),
];
const TELEMETRY: &[Field] = &[
    Field::Int("cycle"),
    Field::Num("t"),
    Field::Joints("qd"),
    Field::Joints("e1"),
    Field::Joints("dhat"),
    Field::Joints("xhat"),
    Field::Joints("nominal_acc"),
    Field::Int("controller_id"),
];
const TRUTH: &[Field] = &[
    Field::Int("cycle"),
    Field::Num("t"),
    Field::Int("flags"),
    Field::Joints("qdd_true"),
    Field::Joints("disturbance"),
    Field::Joints("applied_u"),
    Field::Joints("qd"),
    Field::Joints("e1"),
    Field::Joints("nominal_acc"),
    Field::Joints("dtilde"),
    Field::Int("tick_ns"),
];
const EVENT: &[Field] = &[
    Field::Int("cycle"),
    Field::Num("t"),
    Field::Int("stamp_ns"),
    Field::Text("kind"),
    Field::Text("source"),
    Field::Int("value"),
];

fn schema(title: &str, fields: &[Field]) -> Vec<u8> {
    let mut properties = Map::new();
    for f in fields {
        let (name, ty) = match *f {
            Field::Int(n) => (n, json!({"type": "integer"})),
            Field::Num(n) => (n, json!({"type": "number"})),
            Field::Joints(n) => (n, json!({"type": "array", "items": {"type": "number"}})),
            Field::Text(n) => (n, json!({"type": "string"})),
        };
        properties.insert(name.to_string(), ty);
    }
    let names: Vec<&str> = fields
        .iter()
        .map(|f| match *f {
            Field::Int(n) | Field::Num(n) | Field::Joints(n) | Field::Text(n) => n,
        })
        .collect();
    serde_json::to_vec(&json!({
        "title": title,
        "type": "object",
        "properties": properties,
        "required": names,
    }))
    .expect("a schema serializes")
}

/// Writes the run (`records` in cycle order, `events`) as MCAP to `out`.
pub fn write_mcap<W: Write + Seek>(
    out: W,
    header: &RecordingHeader,
    records: &[CycleRecord],
    events: &[EventRecord],
) -> Result<(), McapError> {
    let mut w = McapExport::new(out, header, false)?;
    let mut events = events.iter().peekable();
    for r in records {
        // Events go in time order among the cycles (MCAP readers expect log-time order).
        while let Some(e) = events.next_if(|e| e.t <= r.t) {
            w.event(e)?;
        }
        w.cycle(r)?;
    }
    for e in events {
        w.event(e)?;
    }
    w.finish()
}

/// An MCAP file written message by message: the caller gives the cycles in cycle
/// order and each event before the first cycle later than it (log-time order).
pub struct McapExport<W: Write + Seek> {
    w: ::mcap::Writer<W>,
    ids: [u16; 5],
    dof: usize,
}

impl<W: Write + Seek> McapExport<W> {
    /// Starts the file: the channels and the recording's header as metadata.
    /// `no_seek`: `out` cannot seek (a pipe wrapped in `mcap::write::NoSeek`).
    pub fn new(out: W, header: &RecordingHeader, no_seek: bool) -> Result<Self, McapError> {
        // Uncompressed: readable by every MCAP reader without a codec.
        let mut w = WriteOptions::new()
            .compression(None)
            .profile("")
            .disable_seeking(no_seek)
            .create(out)?;
        let channel = |w: &mut ::mcap::Writer<W>, topic: &str, name: &str, fields: &[Field]| {
            let id = w.add_schema(name, "jsonschema", &schema(name, fields))?;
            w.add_channel(id, topic, "json", &BTreeMap::new())
        };
        let ids = [
            channel(&mut w, TOPICS[0], "hil.State", STATE)?,
            channel(&mut w, TOPICS[1], "hil.Torque", TORQUE)?,
            channel(&mut w, TOPICS[2], "hil.Telemetry", TELEMETRY)?,
            channel(&mut w, TOPICS[3], "hil.Truth", TRUTH)?,
            channel(&mut w, TOPICS[4], "hil.Event", EVENT)?,
        ];
        w.write_metadata(&Metadata {
            name: "hil.recording".into(),
            metadata: metadata(header),
        })?;
        Ok(McapExport {
            w,
            ids,
            dof: header.dof as usize,
        })
    }

    fn put(&mut self, channel: u16, seq: u32, t: u64, v: Value) -> Result<(), McapError> {
        let header = MessageHeader {
            channel_id: channel,
            sequence: seq,
            log_time: t,
            publish_time: t,
        };
        self.w
            .write_to_known_channel(&header, &serde_json::to_vec(&v).expect("json"))
    }

    pub fn event(&mut self, e: &EventRecord) -> Result<(), McapError> {
        self.put(self.ids[4], e.cycle as u32, t_ns_of(e.t), event(e))
    }

    /// The cycle's state, torque, telemetry (if the controller answered) and truth.
    pub fn cycle(&mut self, r: &CycleRecord) -> Result<(), McapError> {
        let (ids, dof) = (self.ids, self.dof);
        let t = t_ns(r);
        let seq = r.cycle as u32;
        let s = &r.stamps;
        self.put(
            ids[0],
            seq,
            t,
            json!({"cycle": r.cycle, "t": r.t, "plant_flags": r.state_flags,
                "q": joints(&r.q, dof), "dq": joints(&r.dq, dof),
                "state_sent_ns": s.state_sent_ns}),
        )?;
        self.put(
            ids[1],
            seq,
            t,
            json!({"cycle": r.cycle, "t": r.t, "u_cmd": joints(&r.u_cmd, dof),
                "u_applied": joints(&r.u, dof), "answered": u8::from(r.has_telemetry()),
                "latency_ns": r.latency_ns, "state_received_ns": s.state_received_ns,
                "torque_sent_ns": s.torque_sent_ns, "torque_seen_ns": s.torque_seen_ns,
                "deadline_ns": s.deadline_ns}),
        )?;
        if r.has_telemetry() {
            self.put(
                ids[2],
                seq,
                t,
                json!({"cycle": r.cycle, "t": r.t, "qd": joints(&r.claimed_qd, dof),
                    "e1": joints(&r.claimed_e1, dof), "dhat": joints(&r.dhat, dof),
                    "xhat": joints(&r.xhat, dof),
                    "nominal_acc": joints(&r.claimed_nominal_acc, dof),
                    "controller_id": r.controller_id}),
            )?;
        }
        self.put(
            ids[3],
            seq,
            t,
            json!({"cycle": r.cycle, "t": r.t, "flags": r.flags,
                "qdd_true": joints(&r.qdd_true, dof), "disturbance": joints(&r.disturbance, dof),
                "applied_u": joints(&r.u, dof), "qd": joints(&r.qd, dof),
                "e1": joints(&r.e1, dof), "nominal_acc": joints(&r.nominal_acc, dof),
                "dtilde": joints(&r.dtilde(), dof), "tick_ns": s.tick_ns}),
        )
    }

    /// Writes the summary and the footer.
    pub fn finish(mut self) -> Result<(), McapError> {
        self.w.finish()?;
        Ok(())
    }
}

fn t_ns_of(t: f64) -> u64 {
    (t * 1e9).round().max(0.0) as u64
}

fn event(e: &EventRecord) -> Value {
    json!({"cycle": e.cycle, "t": e.t, "stamp_ns": e.stamp_ns, "kind": e.kind.as_str(),
        "source": e.source.as_str(), "value": e.value})
}

fn metadata(h: &RecordingHeader) -> BTreeMap<String, String> {
    [
        ("run_id", h.run_id.clone()),
        ("scenario", h.scenario.clone()),
        ("controller", h.controller.clone()),
        ("mode", h.mode.clone()),
        ("rate_hz", h.rate_hz.to_string()),
        ("dof", h.dof.to_string()),
        ("git_revision", h.git_revision.clone()),
        ("host_cpu", h.host.cpu.clone()),
        ("host_cores", h.host.cores.to_string()),
        ("host_kernel", h.host.kernel.clone()),
        ("start_unix_ns", h.start_unix_ns.to_string()),
        ("scenario_toml", h.scenario_toml.clone()),
    ]
    .into_iter()
    .map(|(k, v)| (k.to_string(), v))
    .collect()
}
