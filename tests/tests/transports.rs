//! `hil run --transport`: the paper scenarios in lockstep over a Unix socket (`uds`) and
//! with the controller called in the plant's process (`local`) equal the iceoryx2 run
//! bit for bit: every cycle's physics in the recording, and the summary's metrics. A
//! short real-time run over each transport completes with its cycle count.

use hil_tests::*;
use monitor::CycleRecord;
use serde_json::Value;
use std::path::Path;
use std::time::Duration;

const LONG: Duration = Duration::from_secs(180);

fn records(dir: &Path) -> Vec<CycleRecord> {
    monitor::read_recording_status(dir.join("recording-0.bin"))
        .expect("read the recording")
        .cycles()
}

/// `hil run` of scenario `name` over `transport` for `duration` seconds with `extra`;
/// its recording and summary. Asserts it succeeded and left nothing behind.
fn run_over(
    name: &str,
    transport: &str,
    duration: &str,
    extra: &[&str],
) -> (Vec<CycleRecord>, Value) {
    let dir = TempDir::new(&format!("{name}-{transport}"));
    let id = run_id(&format!("tr-{transport}"));
    let sc = scenario(name).to_string_lossy().into_owned();
    let mut more = vec!["--scenario", &sc, "--transport", transport];
    more.extend_from_slice(extra);
    let args = run_args(&id, dir.path(), duration, &more);
    let out = hil(&args.iter().map(String::as_str).collect::<Vec<_>>(), LONG);
    assert_success(&out, &format!("{name} over {transport}"));
    assert_nothing_left(&id);
    assert!(
        !runtime::deploy::socket_path(&id).exists(),
        "the socket of {id} is left"
    );
    (
        records(dir.path()),
        read_json(&dir.path().join("summary.json")),
    )
}

#[test]
fn lockstep_over_uds_and_local_equals_iceoryx2_bit_for_bit_for_both_paper_scenarios() {
    // Lockstep keeps both cores busy: not beside a real-time run.
    let _rt = realtime_lock();
    for name in ["two_link", "one_link"] {
        let lockstep = ["--mode", "lockstep"];
        let (reference, reference_summary) = run_over(name, "iceoryx2", "3", &lockstep);
        let cycles = reference_summary["cycles"].as_u64().unwrap();
        assert!(cycles > 0, "{name}: no cycles");
        assert_eq!(reference.len() as u64, cycles, "{name}: cycles recorded");
        for transport in ["uds", "local"] {
            let (recorded, summary) = run_over(name, transport, "3", &lockstep);
            let run = format!("{name} over {transport}");
            assert_eq!(summary["mode"], "lockstep", "{run}");
            assert_eq!(recorded.len(), reference.len(), "{run}: cycles recorded");
            assert_eq!(summary["recording"]["lost"], 0, "{run}");
            for (a, b) in reference.iter().zip(&recorded) {
                let (a, b) = (a.physics(), b.physics());
                assert_eq!(a, b, "{run}: cycle {} differs", a.cycle);
                for (u, v) in a.u.iter().zip(&b.u) {
                    assert_eq!(u.to_bits(), v.to_bits(), "{run}: cycle {}", a.cycle);
                }
            }
            assert_eq!(
                bit_for_bit_numbers(&summary),
                bit_for_bit_numbers(&reference_summary),
                "{run}: metrics differ"
            );
        }
    }
}

#[test]
fn a_short_real_time_run_over_each_transport_completes_with_its_cycle_count() {
    let _rt = realtime_lock();
    for transport in ["iceoryx2", "uds", "local"] {
        let mut extra = vec!["--mode", "realtime"];
        extra.extend_from_slice(&TOLERATE_HOST_PAUSES);
        let (recorded, summary) = run_over("two_link", transport, "1", &extra);
        let expected = (summary["rate_hz"].as_f64().unwrap() * 1.0).round() as u64;
        assert_eq!(summary["mode"], "realtime", "{transport}");
        assert_eq!(summary["cycles"], expected, "{transport}: cycles run");
        assert_eq!(
            summary["recording"]["samples"], expected,
            "{transport}: cycles recorded"
        );
        assert_eq!(recorded.len() as u64, expected, "{transport}: recording");
    }
}

#[test]
fn a_bad_transport_is_one_line_naming_the_flag() {
    let dir = TempDir::new("bad-transport");
    let id = run_id("bad-transport");
    let args = run_args(&id, dir.path(), "1", &["--transport", "pigeon"]);
    let out = hil(&args.iter().map(String::as_str).collect::<Vec<_>>(), LONG);
    assert!(!out.status.success(), "a bad --transport was accepted");
    let stderr = text(&out.stderr);
    let lines: Vec<&str> = stderr.lines().filter(|l| !l.trim().is_empty()).collect();
    assert_eq!(lines.len(), 1, "{stderr}");
    assert!(
        lines[0].contains("--transport pigeon") && lines[0].contains("iceoryx2, uds or local"),
        "{stderr}"
    );
    assert_nothing_left(&id);
}
