//! The recording tools stream: `hil inspect`, `report`, `export` and `replay` of a
//! recording of a million cycles stay within a fixed memory bound (README, "Replay,
//! export and report a recording"), where holding the run whole takes about 2 GB per
//! million cycles. The recording is written directly with the recording writer.

use hil_tests::*;
use monitor::{CycleRecord, RecordItem, RecordingHeader, RecordingWriter, SegmentEnd};
use std::path::Path;
use std::time::Duration;

/// Peak resident memory any of the tools may reach, whatever the recording's length.
const BOUND_MIB: u64 = 96;
const CYCLES: u64 = 1_000_000;
const LONG: Duration = Duration::from_secs(600);

/// A clean two-link recording of `cycles` cycles at 1 kHz (with an event every 10 000
/// cycles) as `dir/recording-0.bin`.
fn write_recording(dir: &Path, cycles: u64) {
    let mut s = scenario::Scenario::load(scenario("two_link")).unwrap();
    s.run.duration_s = cycles as f64 / s.run.rate_hz;
    let header = RecordingHeader::new(&s, "smdob", "lockstep", 0, "recording-memory");
    let path = dir.join(monitor::recording::segment_file(0));
    let mut w = RecordingWriter::spawn(path, header, 1 << 16).unwrap();
    for k in 0..cycles {
        let t = k as f64 * 1e-3;
        let mut r = CycleRecord::zeroed(k, t, 2);
        for j in 0..2 {
            let phase = t * (1.0 + j as f64);
            r.q[j] = phase.sin();
            r.dq[j] = phase.cos();
            r.qd[j] = phase.sin() + 1e-3;
            r.e1[j] = 1e-3 * (7.0 * phase).sin();
            r.u[j] = 40.0 * phase.cos();
            r.u_cmd[j] = r.u[j];
            r.dhat[j] = 0.1 * (3.0 * phase).sin();
            r.qdd_true[j] = -phase.sin();
        }
        r.controller_id = 1;
        r.latency_ns = 2000 + k % 5000;
        // The writer drops nothing while it keeps up; wait when it is behind.
        while w.send(RecordItem::Cycle(r)).is_err() {
            std::thread::sleep(Duration::from_millis(1));
        }
        if k % 10_000 == 0 {
            let e = monitor::EventRecord {
                cycle: k,
                t,
                stamp_ns: k * 1_000_000,
                kind: ipc_types::messages::EventKind::DeadlineMissed,
                source: ipc_types::messages::Process::Plant,
                value: 1,
            };
            while w.send(RecordItem::Event(e)).is_err() {
                std::thread::sleep(Duration::from_millis(1));
            }
        }
    }
    let end = SegmentEnd {
        run_end: Some(cycles),
        ..Default::default()
    };
    let stats = w.finish_with(end).unwrap();
    assert_eq!((stats.cycles, stats.dropped), (cycles, 0));
}

#[test]
fn the_recording_tools_of_a_million_cycles_stay_within_a_fixed_memory_bound() {
    let dir = TempDir::new("recording-memory");
    write_recording(dir.path(), CYCLES);
    let run = dir.path().to_string_lossy().into_owned();
    let segment = dir.path().join("recording-0.bin");
    let segment = segment.to_string_lossy().into_owned();
    let tools: [&[&str]; 5] = [
        &["inspect", &segment],
        &["report", &run],
        &["export", &run, "--format", "csv"],
        &["export", &run, "--format", "mcap"],
        &["replay", &run],
    ];
    for args in tools {
        let m = hil_peak_rss(args, LONG);
        assert!(m.status.success(), "hil {args:?}: {}", m.stderr);
        let mib = m.max_rss_kib / 1024;
        assert!(
            mib < BOUND_MIB,
            "hil {args:?} peaked at {mib} MiB of resident memory (bound {BOUND_MIB} MiB)"
        );
        eprintln!("hil {args:?}: peak {mib} MiB");
    }
    let summary = read_json(&dir.path().join("summary.json"));
    assert_eq!(summary["recording"]["samples"], CYCLES, "{summary}");
    assert_eq!(summary["recording"]["unrecorded"], 0, "{summary}");
}
