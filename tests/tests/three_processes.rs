//! The three processes over iceoryx2, started through `hil run` as a user would.

use hil_tests::*;
use std::time::Duration;

const LONG: Duration = Duration::from_secs(120);

#[test]
fn lockstep_equals_in_process_bit_for_bit_for_both_paper_scenarios() {
    let _rt = realtime_lock();
    for name in ["one_link", "two_link"] {
        for controller in ["smdob", "pd"] {
            let (lockstep, _dir, id) = lockstep_matching_in_process(name, controller);
            assert_eq!(lockstep["mode"], "lockstep");
            assert_eq!(lockstep["recording"]["samples"], lockstep["cycles"]);
            assert_eq!(lockstep["recording"]["lost"], 0);
            assert_claims_are_the_truth(&lockstep, &format!("{name}/{controller}"));
            for p in ["plant", "controller", "monitor"] {
                assert!(
                    lockstep["processes"][p].as_u64().is_some_and(|pid| pid > 0),
                    "{p} pid missing"
                );
            }
            assert_nothing_left(&id);
        }
    }
}

/// An honest controller in lockstep on a paper scenario (nothing saturates, every torque
/// acts as commanded): its telemetry's `e1` and `f0 + B0 u` are the monitor's figures
/// from the truth bit for bit, so the paper's results do not depend on which is used.
fn assert_claims_are_the_truth(s: &serde_json::Value, run: &str) {
    let claims = &s["controller_claims"];
    assert_eq!(claims["cycles"], s["cycles"], "{run}");
    for joint in 0..s["dof"].as_u64().unwrap() as usize {
        for key in ["max_abs_e1_error", "max_abs_nominal_acc_error"] {
            assert_eq!(claims[key][joint].as_f64(), Some(0.0), "{run} {key}");
        }
        for (group, key) in [
            ("tracking", "rms_e1_second_half"),
            ("estimation", "rms_dtilde_second_half"),
        ] {
            assert_eq!(s[group][key][joint], claims[key][joint], "{run} {key}");
        }
    }
}

#[test]
fn realtime_run_at_1khz_completes_with_consistent_counts() {
    let _rt = realtime_lock();
    let dir = TempDir::new("rt");
    let id = run_id("rt");
    let s = run_summary(
        &[
            "--duration",
            "3",
            "--scenario",
            &scenario("two_link").to_string_lossy(),
            TOLERATE_HOST_PAUSES[0],
            TOLERATE_HOST_PAUSES[1],
        ],
        dir.path(),
        &id,
    );
    assert_eq!(s["mode"], "realtime");
    assert_eq!(s["rate_hz"], 1000.0);
    assert_eq!(s["cycles"], 3000, "cycles = rate x duration");
    assert_eq!(s["recording"]["samples"], 3000, "one sample per cycle");
    assert_eq!(s["recording"]["lost"], 0);
    let l = &s["timing"]["latency_us"];
    let (p50, p99, p999, max) = (
        l["p50"].as_f64().unwrap(),
        l["p99"].as_f64().unwrap(),
        l["p999"].as_f64().unwrap(),
        l["max"].as_f64().unwrap(),
    );
    assert!(
        p50 > 0.0 && p50 <= p99 && p99 <= p999 && p999 <= max,
        "percentiles out of order: {l}"
    );
    let misses = s["timing"]["deadline_misses"].as_u64().unwrap();
    assert!(misses < 3000, "every cycle missed");
    // The plant's own counters agree with the summary.
    let plant = read_json(&dir.path().join("plant_timing.json"));
    assert_eq!(plant["cycles"], 3000);
    assert_eq!(
        plant["counters"]["deadline_misses"].as_u64().unwrap(),
        misses
    );
    for png in ["tracking.png", "effort.png"] {
        assert!(
            std::fs::metadata(dir.path().join(png))
                .map(|m| m.len() > 1000)
                .unwrap_or(false),
            "{png} missing"
        );
    }
    assert!(dir.path().join("recording-0.bin").exists());
    // `hil inspect` reads the recording back: a header line, then one line per cycle.
    let recording = dir.path().join("recording-0.bin");
    let inspect = hil(&["inspect", "--cycles", &recording.to_string_lossy()], LONG);
    assert_success(&inspect, "hil inspect");
    // Header lines start with `#` (the run, then its provenance); then the cycles.
    let all: Vec<String> = text(&inspect.stdout).lines().map(str::to_string).collect();
    let header = all.iter().take_while(|l| l.starts_with('#')).count();
    assert!(header >= 1, "{all:?}");
    let lines: Vec<String> = std::iter::once(all[0].clone())
        .chain(all[header..].iter().cloned())
        .collect();
    assert!(
        !lines.is_empty(),
        "no output; stderr: {}",
        text(&inspect.stderr)
    );
    assert!(lines[0].contains("3000 cycles"), "{}", lines[0]);
    assert_eq!(lines.len(), 3001);
    let cycles: Vec<u64> = lines[1..]
        .iter()
        .map(|l| l.split_whitespace().next().unwrap().parse().unwrap())
        .collect();
    assert_eq!(
        cycles,
        (0..3000).collect::<Vec<u64>>(),
        "cycles recorded in order, none missing"
    );
    assert_nothing_left(&id);
}

#[test]
fn two_simultaneous_runs_with_different_ids_both_succeed() {
    let _rt = realtime_lock();
    let (dir_a, dir_b) = (TempDir::new("a"), TempDir::new("b"));
    let (id_a, id_b) = (run_id("a"), run_id("b"));
    let start = |dir: &TempDir, id: &str, mode: &str| {
        let args = run_args(
            id,
            dir.path(),
            "2",
            &[&["--mode", mode], &TOLERATE_HOST_PAUSES[..]].concat(),
        );
        spawn("hil", &args.iter().map(String::as_str).collect::<Vec<_>>())
    };
    // One real-time and one lockstep run side by side: the lockstep one is as fast as
    // it can be, the worst neighbour for the real-time one.
    let a = start(&dir_a, &id_a, "realtime");
    let b = start(&dir_b, &id_b, "lockstep");
    let (out_a, out_b) = (a.wait_output(LONG), b.wait_output(LONG));
    assert_success(&out_a, "realtime run a");
    assert_success(&out_b, "lockstep run b");
    for dir in [&dir_a, &dir_b] {
        let s = read_json(&dir.path().join("summary.json"));
        assert_eq!(s["cycles"], 2000);
        assert_eq!(s["recording"]["samples"], 2000);
        assert_eq!(s["recording"]["lost"], 0);
    }
}

#[test]
fn a_run_after_a_sigkilled_run_with_the_same_id_succeeds() {
    let _rt = realtime_lock();
    let id = run_id("killed");
    let first = TempDir::new("killed1");
    let out = first.path().to_string_lossy().into_owned();
    let running = spawn_run(&id, std::path::Path::new(&out), "30");
    // Wait until the plant is running, then SIGKILL the whole run (supervisor and children).
    wait_for_plant(&id);
    std::thread::sleep(Duration::from_millis(500));
    kill_group(running.pgid);
    drop(running);
    std::thread::sleep(Duration::from_millis(100));
    assert!(
        processes_mentioning(&id).is_empty(),
        "killed run still has processes"
    );
    // An uncleanly killed run leaves its shared memory behind; the next run removes it.
    let stale = shared_memory_of(&id);

    let second = TempDir::new("killed2");
    let s = run_summary(
        &[&["--duration", "1"], &TOLERATE_HOST_PAUSES[..]].concat(),
        second.path(),
        &id,
    );
    assert_eq!(s["recording"]["samples"], 1000);
    assert!(
        !stale.is_empty(),
        "the SIGKILLed run left nothing to clean up: the test proves nothing"
    );
    assert_nothing_left(&id);
}

/// A spinning SCHED_FIFO loop is parked by the kernel's real-time throttling (50 ms of
/// every second by default): `hil run --wait spin` says so, and only when it is on.
#[test]
fn spin_wait_warns_of_real_time_throttling_exactly_when_it_is_on() {
    let _rt = realtime_lock();
    let dir = TempDir::new("spin-warn");
    let id = run_id("spin-warn");
    let out = dir.path().to_string_lossy().into_owned();
    let args = [
        "run",
        "--wait",
        "spin",
        "--duration",
        "0.2",
        "--out",
        &out,
        "--run-id",
        &id,
        TOLERATE_HOST_PAUSES[0],
        TOLERATE_HOST_PAUSES[1],
    ];
    let output = hil(&args, LONG);
    assert_success(&output, "hil run --wait spin");
    let read = |name: &str| -> i64 {
        std::fs::read_to_string(format!("/proc/sys/kernel/{name}"))
            .unwrap()
            .trim()
            .parse()
            .unwrap()
    };
    let (runtime, period) = (read("sched_rt_runtime_us"), read("sched_rt_period_us"));
    let throttled = (0..period).contains(&runtime);
    let stderr = text(&output.stderr);
    assert_eq!(
        stderr.contains("--wait spin: the kernel parks a real-time thread"),
        throttled,
        "sched_rt_runtime_us = {runtime}:\n{stderr}"
    );
    assert_nothing_left(&id);
}
