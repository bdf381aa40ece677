//! The targets' verdicts and how one rule renders.

use super::targets::{Bound, Rule, Unit, judge};
use super::*;

fn latency(name: &str, p50: f64, p99: f64) -> LatencyResult {
    LatencyResult {
        name: name.into(),
        p50_us: p50,
        p99_us: p99,
        p999_us: 2.0 * p99,
        p9999_us: 3.0 * p99,
        max_us: 4.0 * p99,
        samples: 1000,
        pinned: String::new(),
        notes: String::new(),
        curve: Vec::new(),
    }
}

fn run(name: &str, misses: u64, cpu: f64) -> ProcessRun {
    ProcessRun {
        name: name.into(),
        wait: WaitStrategy::Hybrid,
        p50_us: 10.0,
        p99_us: 20.0,
        p999_us: 40.0,
        p9999_us: 50.0,
        max_us: 60.0,
        send_to_send_p50_us: 5.0,
        send_to_send_p99_us: 9.0,
        hops_us: None,
        misses,
        max_consecutive_misses: 1,
        cycles: 60_000,
        overruns: 0,
        wall_s: 60.0,
        cpu_plant: cpu,
        cpu_controller: cpu,
        lost: 0,
        realtime: RealtimeReport::default(),
        latency_curve_us: Vec::new(),
        misses_by_cause: MissCauses::default(),
        host: HostFloor {
            misses: Some(3),
            ..HostFloor::default()
        },
        recorded: 60_000,
    }
}

fn report(realtime: Vec<ProcessRun>, variants: Vec<ProcessRun>) -> BenchReport {
    let mut report = BenchReport {
        machine: Machine {
            cpu: "test".into(),
            cores: 2,
            kernel: String::new(),
        },
        duration_s: 60.0,
        round_trips: 1000,
        floor: latency("floor", 0.2, 0.5),
        iceoryx2_raw: latency("raw", 2.0, 4.0),
        iceoryx2_event: latency("event", 20.0, 40.0),
        uds_raw: latency("uds", 30.0, 50.0),
        lockstep: Lockstep {
            three_processes_cycles_per_s: 150_000.0,
            three_processes_runs: vec![150_000.0],
            no_monitor_cycles_per_s: 200_000.0,
            no_monitor_runs: vec![200_000.0],
            cycles: 100,
            recorded: 100,
            lost: 1,
            threads_cycles_per_s: 300_000.0,
            uds_cycles_per_s: 50_000.0,
            in_process_cycles_per_s: 1e6,
        },
        realtime,
        variants,
        transports: Vec::new(),
        host: HostGroup {
            cyclictest: "cyclictest not found".into(),
            stress_ng: String::new(),
            settings: Vec::new(),
            windows: BTreeMap::new(),
        },
        targets: Vec::new(),
    };
    report.targets = report.judge();
    report
}

fn verdict(report: &BenchReport, name: &str) -> Option<bool> {
    report
        .targets
        .iter()
        .find(|t| t.target == name)
        .unwrap_or_else(|| panic!("no target `{name}` in {:?}", report.targets))
        .reached
}

#[test]
fn each_target_is_judged_against_its_threshold() {
    let r = report(
        vec![run("realtime-1000", 2, 0.1), run("realtime-10000", 4, 0.8)],
        vec![run("realtime-1000-fixed-margin", 0, 0.2)],
    );
    let yes = [
        "1 kHz misses over 60 s with the monitor within the host's expected",
        "plant and controller each below 15% of a core at 1 kHz (hybrid)",
        "1 kHz p99 below the Unix socket's p50",
        "realtime-1000: adaptive margins cost less CPU than fixed",
        "lockstep at least 100 000 cycles/s with three processes",
        "lockstep: the monitor recorded every cycle",
        "10 kHz misses over 60 s within 1.5x the host's expected",
        "realtime-1000: adaptive margins miss no more than fixed + the host's expected",
    ];
    for name in yes {
        assert_eq!(verdict(&r, name), Some(true), "{name}");
    }
    let no = [
        // 10 us against 2 x 2 us.
        "1 kHz p50 within 2x of raw iceoryx2 busy-poll",
        // None of the misses has a cause.
        "every 1 kHz miss classified",
        "plant and controller each below 70% of a core at 10 kHz",
        "lockstep: the monitor lost no sample",
        // 150 000 against 0.5 x 500 000.
        "lockstep, three processes, at least 0.5x the raw busy-poll round-trip rate",
    ];
    for name in no {
        assert_eq!(verdict(&r, name), Some(false), "{name}");
    }
    // Without cyclictest's windows its comparisons are not measured, and say why.
    let unmeasured = r
        .targets
        .iter()
        .find(|t| t.target == "1 kHz p99.9 within cyclictest's p99.9 (same cores, same run)")
        .unwrap();
    assert_eq!(unmeasured.reached, None);
    assert_eq!(unmeasured.detail, "not measured: cyclictest not found");
    assert_eq!(r.targets.len(), 16);
}

#[test]
fn one_rule_renders_its_value_bound_threshold_and_text() {
    let rule = Rule {
        name: "p99".into(),
        value: 12.345,
        bound: Bound::Below,
        threshold: Some(150.0),
        unit: Unit::Us,
        text: "the socket's p50".into(),
    };
    let t = judge(&rule, "-");
    assert_eq!(t.reached, Some(true));
    assert_eq!(t.detail, "12.35 us vs below 150 us: the socket's p50");
    let at_the_threshold = judge(
        &Rule {
            value: 150.0,
            ..rule.clone()
        },
        "-",
    );
    assert_eq!(at_the_threshold.reached, Some(false));
    let share = judge(
        &Rule {
            unit: Unit::CoreShare,
            value: 0.125,
            threshold: Some(0.15),
            bound: Bound::AtMost,
            text: String::new(),
            ..rule
        },
        "-",
    );
    assert_eq!(share.detail, "12.5% of a core vs at most 15.0% of a core");
}

#[test]
fn the_markdown_lists_every_target_with_its_verdict() {
    let r = report(vec![run("realtime-1000", 2, 0.1)], Vec::new());
    let md = r.markdown();
    assert!(md.contains(
        "| 1 kHz p50 within 2x of raw iceoryx2 busy-poll | **no** | 10.00 us vs at most 4.00 us"
    ));
    assert!(md.contains("| not measured | not measured: cyclictest not found |"));
}
