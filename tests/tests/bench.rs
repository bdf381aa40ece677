//! The benchmark runs in quick mode and writes well-formed results. No timing
//! thresholds: those are what the benchmark reports, not what a test may assert.

use hil_tests::*;
use serde_json::Value;
use std::time::Duration;

fn ordered(x: &Value, what: &str) {
    let keys = ["p50_us", "p99_us", "p999_us", "max_us"];
    let values: Vec<f64> = keys
        .iter()
        .map(|k| {
            x[k].as_f64()
                .unwrap_or_else(|| panic!("{what}.{k} missing: {x}"))
        })
        .collect();
    assert!(values[0] > 0.0, "{what}: p50 is zero");
    assert!(
        values.windows(2).all(|w| w[0] <= w[1]),
        "{what}: percentiles out of order: {values:?}"
    );
}

#[test]
fn quick_bench_writes_well_formed_results() {
    let _rt = realtime_lock();
    let dir = TempDir::new("bench");
    let out = dir.path().to_string_lossy().into_owned();
    let mut args: Vec<&str> = "bench --quick --duration 1 --round-trips 2000 --rates 1000,10000"
        .split(' ')
        .collect();
    args.extend(["--out", &out]);
    let output = hil(&args, Duration::from_secs(300));
    assert_success(&output, "hil bench --quick");
    let b = read_json(&dir.path().join("bench.json"));
    assert!(b["machine"]["cpu"].is_string() && b["machine"]["kernel"].is_string());
    assert!(b["machine"]["cores"].as_u64().unwrap() >= 1);
    for key in ["floor", "iceoryx2_raw", "iceoryx2_event", "uds_raw"] {
        ordered(&b[key], key);
        assert_eq!(b[key]["samples"], 2000, "{key}");
    }
    for (rate, cycles) in [("1000", 1000), ("10000", 10_000)] {
        let r = &b["realtime"][rate];
        ordered(r, &format!("realtime.{rate}"));
        assert_eq!(
            r["cycles"], cycles,
            "realtime.{rate}: cycles = rate x duration"
        );
        assert_eq!(r["wait"], "hybrid");
        assert!(r["misses"].as_u64().unwrap() <= cycles);
        // The pause floor needs no tool: every real-time row has one, each a range
        // from pauses of both cores at once to independent ones.
        let floor = &r["host_pause_floor_us"];
        let us = |k: &str| {
            floor[k]
                .as_f64()
                .unwrap_or_else(|| panic!("realtime.{rate}.host_pause_floor_us.{k}: {floor}"))
        };
        for (together, independent) in [
            ("p99_together_us", "p99_independent_us"),
            ("p999_together_us", "p999_independent_us"),
        ] {
            assert!(
                0.0 <= us(together) && us(together) <= us(independent),
                "realtime.{rate}: {floor}"
            );
        }
        assert!(
            us("p99_independent_us") <= us("p999_independent_us"),
            "{floor}"
        );
        // A late wake-up passes at least one deadline.
        if let (Some(late), Some(passed)) = (
            r["host_misses_expected"].as_u64(),
            r["host_deadlines_passed"].as_u64(),
        ) {
            assert!(
                late <= passed,
                "realtime.{rate}: {late} late, {passed} passed"
            );
        }
        // The host's steal: never negative; scaled only from enough of it beside the run.
        let steal = &r["host_steal_ms"];
        let scaled = &r["host_deadlines_at_run_steal"];
        if steal.is_null() {
            assert!(scaled.is_null(), "realtime.{rate}: {scaled} without steal");
        } else {
            let (run, beside) = (
                steal["run_ms"].as_f64().unwrap(),
                steal["cyclictest_ms"].as_f64().unwrap(),
            );
            assert!(run >= 0.0 && beside >= 0.0, "realtime.{rate}: {steal}");
            let unscalable = beside < 50.0 || r["host_deadlines_passed"].is_null();
            assert_eq!(
                scaled.is_null(),
                unscalable,
                "realtime.{rate}: {steal} {scaled}"
            );
            if let (Some(x), Some(passed)) = (scaled.as_f64(), r["host_deadlines_passed"].as_u64())
            {
                assert!((x - passed as f64 * run / beside).abs() < 1e-6, "{x}");
            }
        }
        // Present when the run's miss streaks keep to one phase of a period.
        let periodic = &r["miss_streaks_periodic"];
        assert!(
            periodic.is_null() || periodic["in_window"].as_u64() <= periodic["stalls"].as_u64(),
            "{periodic}"
        );
        for cpu in ["cpu_plant", "cpu_controller"] {
            let share = r[cpu].as_f64().unwrap();
            assert!(
                (0.0..=1.05).contains(&share),
                "realtime.{rate}.{cpu} = {share}"
            );
        }
    }
    for transport in ["uds", "iceoryx2-local"] {
        let t = &b["transports"][transport];
        ordered(&t["latency"], transport);
        assert_eq!(t["cycles"], 1000, "{transport}");
        // The round trip by hop, as for the runs of `hil run`.
        for hop in ["state_hop", "answer", "torque_hop"] {
            let p50 = t["hops_us"][hop]["p50"].as_f64();
            assert!(
                p50.is_some_and(|x| x > 0.0),
                "{transport}.hops_us.{hop}: {t}"
            );
        }
    }
    for v in [
        "realtime-1000-no-monitor",
        "realtime-1000-spin",
        "realtime-1000-event",
        "realtime-1000-hog",
    ] {
        assert_eq!(b["variants"][v]["cycles"], 1000, "{v}");
    }
    // The controller in other languages, on the client library: C where a compiler is,
    // Python where the venv is (both in CI), each a whole 1 kHz run; the Python
    // constant-torque row is judged against the built-in one.
    let mut foreign = Vec::new();
    if std::process::Command::new("cc")
        .arg("--version")
        .output()
        .is_ok()
    {
        foreign.push("realtime-1000-c-smdob");
    } else {
        cannot_run("the bench's C row needs cc");
    }
    if python().is_some() {
        foreign.extend([
            "realtime-1000-python-smdob",
            "realtime-1000-python-constant",
        ]);
    }
    for v in &foreign {
        assert_eq!(
            b["variants"][v]["cycles"], 1000,
            "{v}: {}",
            b["variants"][v]
        );
        ordered(&b["variants"][v], v);
    }
    let judged_python = b["targets"].as_array().unwrap().iter().any(|t| {
        t["target"]
            .as_str()
            .is_some_and(|s| s.contains("Python constant-torque controller"))
    });
    assert_eq!(judged_python, python().is_some(), "{}", b["targets"]);
    let l = &b["lockstep"];
    for key in [
        "three_processes_cycles_per_s",
        "no_monitor_cycles_per_s",
        "threads_cycles_per_s",
        "uds_cycles_per_s",
        "in_process_cycles_per_s",
    ] {
        assert!(l[key].as_f64().unwrap() > 0.0, "lockstep.{key}: {l}");
    }
    // --quick runs each lockstep row once: the median is that run.
    for (median, runs) in [
        ("three_processes_cycles_per_s", "three_processes_runs"),
        ("no_monitor_cycles_per_s", "no_monitor_runs"),
    ] {
        assert_eq!(l[runs].as_array().unwrap().len(), 1, "{runs}: {l}");
        assert_eq!(l[runs][0], l[median], "{median}: {l}");
    }
    for (name, window) in b["host"]["windows"].as_object().unwrap() {
        for probe in ["probe_before", "probe_after"] {
            let phase = &window[probe]["periodic_stalls"];
            assert!(
                phase.is_null() || phase["in_window"].as_u64() <= phase["stalls"].as_u64(),
                "{name}.{probe}: {phase}"
            );
        }
    }
    let settings = b["host"]["settings"].as_array().unwrap();
    assert!(settings.len() >= 10, "{settings:?}");
    for s in settings {
        for key in ["setting", "found", "wanted"] {
            assert!(s[key].as_str().is_some_and(|t| !t.is_empty()), "{s}");
        }
        assert!(s["ok"].is_boolean() || s["ok"].is_null(), "{s}");
    }
    let targets = b["targets"].as_array().unwrap();
    assert!(targets.len() >= 6 && targets.iter().all(|t| t["reached"].is_boolean()));
    let md = std::fs::read_to_string(dir.path().join("bench.md")).unwrap();
    assert!(md.contains("## Targets") && md.contains("iceoryx2 raw, busy-poll"));
    assert!(md.contains("pause floor p99") && md.contains("what the host's pauses alone impose"));
    assert!(
        md.contains("### The host's real-time settings") && md.contains("| kernel preemption |")
    );
    assert!(md.contains("miss streaks at one phase") && md.contains("The probes' stalls kept to"));
    assert!(md.contains("steal ms beside / run") && md.contains("at the run's steal"));
    assert!(
        md.contains("| iceoryx2-local loop, no monitor | "),
        "hop rows of the transports"
    );
    assert!(
        std::fs::metadata(dir.path().join("latency.png"))
            .unwrap()
            .len()
            > 1000
    );
}
