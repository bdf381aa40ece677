use super::*;
use crate::record::NO_TELEMETRY;
use crate::recording::{Host, RECORDING_FORMAT_VERSION, RecordingHeader};
use ipc_types::messages::{EventKind, EventRecord, Process};
use std::collections::BTreeMap;

fn header() -> RecordingHeader {
    RecordingHeader {
        format_version: RECORDING_FORMAT_VERSION,
        scenario: "two_link".into(),
        scenario_toml: String::new(),
        controller: "smdob".into(),
        gains: String::new(),
        mode: "realtime".into(),
        rate_hz: 1000.0,
        dof: 2,
        segment: 0,
        run_id: "r".into(),
        git_revision: "abc".into(),
        host: Host::default(),
        start_unix_ns: 0,
    }
}

fn records(n: u64) -> Vec<CycleRecord> {
    (0..n)
        .map(|k| {
            let mut r = CycleRecord::zeroed(k, k as f64 * 1e-3, 2);
            r.q[..2].copy_from_slice(&[0.1 * k as f64, -1.0 / (k as f64 + 3.0)]);
            r.u_cmd[..2].copy_from_slice(&[1.0 + k as f64, std::f64::consts::PI]);
            r.u = r.u_cmd;
            r.dhat[0] = 1e-17 * k as f64;
            r.e1[0] = 0.5 + k as f64;
            r.claimed_e1[0] = -0.25;
            r.latency_ns = 5_000 + k;
            if k == 7 {
                r.flags |= NO_TELEMETRY;
            }
            r
        })
        .collect()
}

fn events() -> Vec<EventRecord> {
    vec![EventRecord {
        cycle: 4,
        t: 0.004,
        stamp_ns: 99,
        kind: EventKind::DeadlineMissed,
        source: Process::Plant,
        value: 1,
    }]
}

#[test]
fn csv_has_units_and_every_cycle_with_exact_values() {
    let recs = records(20);
    let mut out = Vec::new();
    write_csv(&mut out, &recs, 2).unwrap();
    let text = String::from_utf8(out).unwrap();
    let mut lines = text.lines();
    let head: Vec<&str> = lines.next().unwrap().split(',').collect();
    assert_eq!(&head[..3], ["cycle", "t [s]", "latency [ns]"]);
    assert!(head.contains(&"q_2 [rad]") && head.contains(&"u_cmd_1 [N m]"));
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    assert_eq!(rows.len(), 20);
    let col = |name: &str| head.iter().position(|h| *h == name).unwrap();
    for (r, row) in recs.iter().zip(&rows) {
        assert_eq!(row.len(), head.len());
        assert_eq!(row[0].parse::<u64>().unwrap(), r.cycle);
        let q2: f64 = row[col("q_2 [rad]")].parse().unwrap();
        assert_eq!(
            q2.to_bits(),
            r.q[1].to_bits(),
            "the text reads back exactly"
        );
        let dhat1: f64 = row[col("dhat_1 [rad/s^2]")].parse().unwrap();
        assert_eq!(dhat1.to_bits(), r.dhat[0].to_bits());
        let e1: f64 = row[col("e1_1 [rad]")].parse().unwrap();
        let claimed: f64 = row[col("claimed_e1_1 [rad]")].parse().unwrap();
        assert_eq!((e1, claimed), (r.e1[0], r.claimed_e1[0]));
    }
}

#[test]
fn mcap_reads_back_with_the_mcap_reader() {
    let recs = records(50);
    let mut buf = std::io::Cursor::new(Vec::new());
    write_mcap(&mut buf, &header(), &recs, &events()).unwrap();
    let bytes = buf.into_inner();
    let mut per_topic: BTreeMap<String, Vec<serde_json::Value>> = BTreeMap::new();
    let mut last_time = 0;
    for m in ::mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        let schema = m.channel.schema.as_ref().unwrap();
        assert_eq!(
            (
                schema.encoding.as_str(),
                m.channel.message_encoding.as_str()
            ),
            ("jsonschema", "json")
        );
        assert!(m.log_time >= last_time, "messages in log-time order");
        last_time = m.log_time;
        per_topic
            .entry(m.channel.topic.clone())
            .or_default()
            .push(serde_json::from_slice(&m.data).unwrap());
    }
    let count = |t: &str| per_topic.get(t).map_or(0, Vec::len);
    assert_eq!(count("/hil/state"), 50);
    assert_eq!(count("/hil/torque"), 50);
    assert_eq!(count("/hil/truth"), 50);
    assert_eq!(count("/hil/telemetry"), 49, "cycle 7 had no telemetry");
    assert_eq!(count("/hil/events"), 1);
    let state = &per_topic["/hil/state"][33];
    assert_eq!(state["cycle"], 33);
    // serde_json parses floats to within an ulp (Python's json reads them exactly).
    let q = state["q"][1].as_f64().unwrap();
    assert!((q - recs[33].q[1]).abs() <= 1e-15 * q.abs(), "{q}");
    let torque = &per_topic["/hil/torque"][12];
    assert_eq!(torque["u_cmd"][1].as_f64().unwrap(), std::f64::consts::PI);
    assert_eq!(per_topic["/hil/events"][0]["kind"], "deadline_missed");
    // The telemetry channel is the controller's claim, the truth channel the monitor's.
    assert_eq!(
        per_topic["/hil/telemetry"][3]["e1"][0].as_f64(),
        Some(-0.25)
    );
    assert_eq!(per_topic["/hil/truth"][3]["e1"][0].as_f64(), Some(3.5));
}
