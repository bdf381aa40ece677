//! The same loop across two "hosts": two network namespaces on one machine joined by a
//! veth pair, each side with its own iceoryx2 tag, the bridges between them over zenoh.
//! Needs root (namespaces, veth, nftables). Real-time runs hold the shared real-time
//! lock, so they never overlap another real-time test on this machine.

mod common;

use common::{
    Hosts, PLANT_ADDR, PORT, TempDir, assert_ok, read_json, realtime_lock, scenario, text,
};
use ipc_types::messages::cycle_flags;
use monitor::CycleRecord;
use serde_json::Value;
use std::path::Path;
use std::time::Duration;

fn records(dir: &Path) -> Vec<CycleRecord> {
    monitor::read_recording_status(dir.join("recording-0.bin"))
        .expect("read the recording")
        .cycles()
}

fn two_link() -> String {
    scenario("two_link").to_string_lossy().into_owned()
}

/// One real-time run of the two-link SMDOB across the two hosts, both sides ended well.
struct RealTimeRun {
    hosts: Hosts,
    plant: TempDir,
    controller: TempDir,
    /// The plant host's summary.
    summary: Value,
}

/// Runs `duration` seconds over `proto` with a scenario holding `hold_misses` misses and
/// `plant_args` on the plant's host (its faults).
fn real_time_run(
    test: &str,
    proto: &str,
    hold_misses: u32,
    duration: &str,
    plant_args: &[&str],
) -> RealTimeRun {
    real_time_run_of(
        test,
        &two_link(),
        proto,
        hold_misses,
        duration,
        "1000",
        plant_args,
    )
}

/// [`real_time_run`] of the scenario file `sc` at `rate` Hz on both hosts.
fn real_time_run_of(
    test: &str,
    sc: &str,
    proto: &str,
    hold_misses: u32,
    duration: &str,
    rate: &str,
    plant_args: &[&str],
) -> RealTimeRun {
    let (plant, controller) = (
        TempDir::new(&format!("{test}-p")),
        TempDir::new(&format!("{test}-c")),
    );
    // Five processes share this VM's two cores and it pauses its vCPUs now and then, so
    // a run of ten late answers (the paper scenario's brake) is not rare here, and the
    // brake is latched. These tests are about the network's faults, not the host's.
    let hold = hold_misses.to_string();
    let common = [
        "--scenario",
        sc,
        "--duration",
        duration,
        "--hold-misses",
        &hold,
        "--rate",
        rate,
    ];
    let mut hosts = Hosts::new(test);
    let (p, c) = hosts.run(
        proto,
        plant.path(),
        controller.path(),
        &common,
        plant_args,
        &[],
        Duration::from_secs(120),
    );
    if !(p.status.success() && c.status.success()) {
        // What a failure on another machine needs to be understood from its log alone.
        for dir in [plant.path(), controller.path()] {
            eprintln!("{}", side_report(dir));
        }
    }
    assert_ok(&p, "plant host");
    assert_ok(&c, "controller host");
    let summary = read_json(&plant.path().join("summary.json"));
    RealTimeRun {
        hosts,
        plant,
        controller,
        summary,
    }
}

/// One side's faults section and the last lines of each process log in `dir`.
fn side_report(dir: &Path) -> String {
    let mut report = format!("== {}\n", dir.display());
    if let Ok(summary) = std::fs::read_to_string(dir.join("summary.json"))
        && let Ok(summary) = serde_json::from_str::<Value>(&summary)
    {
        report += &format!("faults: {:#}\n", summary["faults"]);
    }
    let mut logs: Vec<_> = std::fs::read_dir(dir)
        .into_iter()
        .flatten()
        .flatten()
        .map(|e| e.path())
        .filter(|p| p.extension().is_some_and(|e| e == "log"))
        .collect();
    logs.sort();
    for log in logs {
        let text = std::fs::read_to_string(&log).unwrap_or_default();
        let lines: Vec<&str> = text.lines().collect();
        report += &format!("-- {}\n", log.display());
        for line in &lines[lines.len().saturating_sub(15)..] {
            report += line;
            report.push('\n');
        }
    }
    report
}

/// The two-link SMDOB in lockstep across the bridge equals the single-host lockstep
/// run bit for bit: every cycle of the recording and every metric of the summary.
#[test]
fn lockstep_across_the_bridge_equals_the_single_host_run_bit_for_bit() {
    // Lockstep keeps both cores busy: not beside a real-time run.
    let _rt = realtime_lock();
    let (single, plant, controller) = (
        TempDir::new("single"),
        TempDir::new("lp"),
        TempDir::new("lc"),
    );
    let sc = two_link();
    let common = ["--scenario", &sc, "--mode", "lockstep", "--duration", "10"];
    let id = hil_tests::run_id("single");
    let args = hil_tests::run_args(
        &id,
        single.path(),
        "10",
        &["--scenario", &sc, "--mode", "lockstep"],
    );
    let out = hil_tests::hil(
        &args.iter().map(String::as_str).collect::<Vec<_>>(),
        Duration::from_secs(120),
    );
    hil_tests::assert_success(&out, "single-host lockstep");

    let mut hosts = Hosts::new("lockstep");
    let (p, c) = hosts.run(
        "tcp",
        plant.path(),
        controller.path(),
        &common,
        &[],
        &[],
        Duration::from_secs(180),
    );
    assert_ok(&p, "plant host");
    assert_ok(&c, "controller host");

    let (a, b) = (records(single.path()), records(plant.path()));
    assert_eq!(a.len(), 10_000);
    assert_eq!(a.len(), b.len(), "cycles recorded");
    for (x, y) in a.iter().zip(&b) {
        let (x, y) = (x.physics(), y.physics());
        assert_eq!(x, y, "cycle {} differs", x.cycle);
        for (u, v) in x.u.iter().zip(&y.u) {
            assert_eq!(u.to_bits(), v.to_bits(), "cycle {}", x.cycle);
        }
    }
    let (sa, sb) = (
        read_json(&single.path().join("summary.json")),
        read_json(&plant.path().join("summary.json")),
    );
    for group in ["tracking", "estimation", "effort"] {
        assert_eq!(sa[group], sb[group], "{group}");
    }
    assert_eq!(sb["recording"]["lost"], 0);
    // Every torque crossed with its stamps ordered on the plant's clock.
    assert_honest(&sb);
    // The controller's side carried every cycle, and nothing is left on either side.
    let bridge = read_json(&controller.path().join("bridge_controller.json"));
    assert_eq!(bridge["sent"]["torque"], 10_000);
    assert_eq!(bridge["received"]["state"], 10_000);
    hosts.assert_nothing_left();
    drop(hosts);
    hil_tests::assert_nothing_left(&id);
}

/// Why each missed cycle missed, from the plant's recording: no torque at all (lost,
/// or the controller's host paused), a torque sent after the deadline, or the plant
/// itself late.
fn classify(records: &[CycleRecord]) -> (u64, u64, u64) {
    let (mut missing, mut late, mut stale) = (0, 0, 0);
    for r in records
        .iter()
        .filter(|r| r.flags & cycle_flags::MISSED != 0)
    {
        if r.flags & cycle_flags::LATE_REJECTED != 0 {
            late += 1;
        } else if r.flags & cycle_flags::STALE_REJECTED != 0 {
            stale += 1;
        } else {
            missing += 1;
        }
    }
    (missing, late, stale)
}

/// No torque broke the contract: the bridge puts a torque's stamps on the plant's
/// clock, so the plant's stamp checks hold across hosts.
fn assert_honest(summary: &Value) {
    let t = &summary["timing"];
    assert_eq!(t["impossible_stamp_torques"], 0, "{t}");
    assert_eq!(t["future_torques"], 0, "{t}");
}

fn timing(summary: &Value) -> (u64, f64, f64) {
    let t = &summary["timing"];
    (
        t["deadline_misses"].as_u64().expect("misses"),
        t["latency_us"]["p50"].as_f64().expect("p50"),
        t["latency_us"]["p99"].as_f64().expect("p99"),
    )
}

/// In real time at 1 kHz over the veth link for 20 s: every cycle accounted for, the
/// misses counted and classified, and the network's share of the latency reported.
#[test]
fn real_time_at_1_khz_over_the_veth_for_20_s() {
    let _rt = realtime_lock();
    let run = real_time_run("realtime", "tcp", 1000, "20", &[]);
    assert_eq!(run.summary["cycles"], 20_000);
    let (misses, p50, p99) = timing(&run.summary);
    let recs = records(run.plant.path());
    let (missing, late, stale) = classify(&recs);
    let network = &run.summary["network"];
    eprintln!(
        "cross-namespace loop, 1 kHz, 20 s: latency p50 {p50:.1} us, p99 {p99:.1} us, \
         p99.9 {} us; {misses} misses ({missing} without a torque, {late} late, {stale} stale); \
         network p50 {} us, p99 {} us, share of p50 {}",
        run.summary["timing"]["latency_us"]["p999"],
        network["network_us"]["p50"],
        network["network_us"]["p99"],
        network["share_of_latency_p50"]
    );
    assert_eq!(
        missing + late + stale,
        misses,
        "every miss is classified (recorded cycles {})",
        recs.len()
    );
    assert_eq!(recs.len(), 20_000, "every cycle recorded");
    // The network's share is measured on most cycles and is part of the latency.
    assert!(network["cycles"].as_u64().unwrap() > 19_000, "{network}");
    let net_p50 = network["network_us"]["p50"].as_f64().unwrap();
    assert!(
        net_p50 > 0.0 && net_p50 < p50,
        "network {net_p50} us, loop {p50} us"
    );
    assert!(
        run.summary.get("safe_stop_at_end").is_none(),
        "{}",
        run.summary
    );
    assert_honest(&run.summary);
    run.hosts.assert_nothing_left();
}

fn injected(summary: &Value, action: &str) -> Value {
    summary["faults"]["injected"]
        .as_array()
        .expect("fault rows")
        .iter()
        .find(|f| f["action"] == action)
        .unwrap_or_else(|| panic!("no {action} row in {}", summary["faults"]))
        .clone()
}

/// A 200 ms partition: the plant holds, then brakes; the bridge reports the link lost
/// and restored; the controller's hello is repeated and the plant re-arms; tracking
/// re-converges; the run ends normally.
#[test]
fn a_partition_brakes_the_plant_and_the_link_coming_back_rearms_it() {
    // 16 s: the tracking error left under the brake decays over seconds (the observer
    // restarts at the re-arm), and reconvergence is judged on the last quarter.
    let _rt = realtime_lock();
    // A two-namespace loop at 1 kHz on a shared VM misses deadlines now and then (the
    // README's results), so a re-arm after the paper scenario's 100 on-time torques in a
    // row is luck there. The re-arm's own rule is tested in the plant's crate; here the
    // chain across the bridge is, with 20.
    let scenario_dir = TempDir::new("partition-scenario");
    let rearm_20 = scenario_dir.path().join("two_link_rearm_20.toml");
    let text = std::fs::read_to_string(two_link()).expect("read the two-link scenario");
    assert!(
        text.contains("rearm_on_time = 100"),
        "the scenario's re-arm changed"
    );
    std::fs::write(
        &rearm_20,
        text.replace("rearm_on_time = 100", "rearm_on_time = 20"),
    )
    .expect("write the scenario");
    let run = real_time_run_of(
        "partition",
        &rearm_20.to_string_lossy(),
        "tcp",
        50,
        "16",
        // At 500 Hz a slow CI host's round trip across the veth leaves the deadline
        // room, so the 20 on-time torques of the re-arm and the reconvergence after it
        // depend on the partition, not on the host. 50 misses at 500 Hz are 100 ms: the
        // 200 ms partition brakes.
        "500",
        &["--fault", "partition@3:200ms"],
    );
    let row = injected(&run.summary, "partition");
    eprintln!("partition: {row:#}");
    assert_eq!(row["network"]["mechanism"], "nftables");
    assert!(
        row["network"]["dropped_in"].as_u64().unwrap()
            + row["network"]["dropped_out"].as_u64().unwrap()
            > 0
    );
    let detected = &row["detected"];
    assert_eq!(detected["event"], "deadline_missed", "{row}");
    // The fault's instant is when the supervisor starts `nft`; its rules take effect a
    // few milliseconds later (5 in one run here), and the first cycle after that misses.
    assert!(detected["after_cycles"].as_i64().unwrap() <= 20, "{row}");
    assert_eq!(row["safe_reaction"]["event"], "brake_engaged", "{row}");
    let lost = &row["network"]["link_lost"];
    assert_eq!(lost["by"], "bridge", "{row}");
    assert!(row["network"]["link_restored"].is_object(), "{row}");
    let rearmed = &row["network"]["rearmed"];
    assert!(
        rearmed.is_object(),
        "the plant must re-arm after the link returns: {row}"
    );
    // Ordering: missed, braked, link lost, restored, re-armed.
    let cycle = |v: &Value| v["cycle"].as_u64().unwrap();
    assert!(cycle(detected) <= cycle(&row["safe_reaction"]));
    assert!(cycle(&row["network"]["link_restored"]) <= cycle(rearmed));
    assert_eq!(
        run.summary["faults"]["reconverged"], true,
        "{}",
        run.summary["faults"]
    );
    assert!(run.summary.get("safe_stop_at_end").is_none());
    run.hosts.assert_nothing_left();
}

/// 300 us of added delay on the plant's host for 3 s: the latency of those cycles rises
/// to at least the delay, and the network's share carries it.
#[test]
fn added_delay_raises_the_latency_and_counts_in_the_network_share() {
    let _rt = realtime_lock();
    let run = real_time_run(
        "delay",
        "tcp",
        // A test of the latency a delay adds, not of the brake: a slow host whose round
        // trip plus the delay passes the 1 ms deadline for 100 cycles in a row (seen on
        // a CI machine) must not end it in a safe stop.
        100_000,
        "8",
        &["--fault", "netdelay@3:3:300us"],
    );
    let row = injected(&run.summary, "netdelay");
    let recs = records(run.plant.path());
    let median = |from: f64, to: f64| {
        let mut l: Vec<u64> = recs
            .iter()
            .filter(|r| r.t >= from && r.t < to && r.latency_ns > 0)
            .map(|r| r.latency_ns)
            .collect();
        l.sort_unstable();
        l[l.len() / 2] as f64 / 1e3
    };
    let (before, during) = (median(1.0, 3.0), median(3.2, 5.8));
    let network = &run.summary["network"]["network_us"];
    eprintln!(
        "netdelay 300 us ({}): latency p50 {before:.1} us before, {during:.1} us during; network {network}",
        row["network"]["mechanism"]
    );
    // Every delayed frame waits the delay out, so the median round trip cannot fall
    // below it. It rises by less than the delay above what it was: the bridge ends
    // each hold spinning, awake, and the hops after it no longer pay the event wake-ups
    // a sleeping bridge pays.
    assert!(
        during >= 300.0 && during - before > 100.0,
        "a 300 us delay must show: {before:.1} -> {during:.1} us"
    );
    // 3 s of 8 were delayed: the network's p99 has the delay, its median does not.
    let (n50, n99) = (
        network["p50"].as_f64().unwrap(),
        network["p99"].as_f64().unwrap(),
    );
    assert!(n99 - n50 > 200.0, "network share {network}");
    // The held frames' stamps still land in order on the plant's clock.
    assert_honest(&run.summary);
    assert_eq!(row["detection_required"], false);
    run.hosts.assert_nothing_left();
}

/// 1 % loss both ways over UDP for 4 s: every state or torque the network lost is a
/// counted miss, nothing hangs, and the run ends normally.
#[test]
fn one_percent_loss_is_counted_as_misses_and_nothing_hangs() {
    // Lost torques come one or two in a row; a host stall of 100 ms (seen once on this
    // VM, the plant itself late at its ticks) must not brake a test about the network.
    let _rt = realtime_lock();
    let run = real_time_run("loss", "udp", 1000, "8", &["--fault", "netloss@2:4:1%"]);
    let (misses, _, _) = timing(&run.summary);
    let bp = read_json(&run.plant.path().join("bridge_plant.json"));
    let bc = read_json(&run.controller.path().join("bridge_controller.json"));
    let n = |v: &Value| v.as_u64().unwrap();
    let lost_states = n(&bp["sent"]["state"]) - n(&bc["received"]["state"]);
    let lost_torques = n(&bc["sent"]["torque"]) - n(&bp["received"]["torque"]);
    let row = injected(&run.summary, "netloss");
    eprintln!(
        "1 % loss: {lost_states} states and {lost_torques} torques lost, {misses} misses; kernel dropped {} in, {} out",
        row["network"]["dropped_in"], row["network"]["dropped_out"]
    );
    assert!(lost_states + lost_torques > 0, "the loss must have acted");
    // A lost state is never answered and a lost torque never arrives: distinct cycles,
    // each one a miss.
    assert!(
        misses >= lost_states + lost_torques,
        "{misses} misses for {lost_states} + {lost_torques} lost"
    );
    assert!(
        run.summary.get("safe_stop_at_end").is_none(),
        "{}",
        run.summary
    );
    run.hosts.assert_nothing_left();
}

/// SIGKILL of the controller host's bridge in the middle of a run: that host's run fails
/// in one line naming the bridge and the signal; the plant's host, whose torques stop,
/// holds, brakes and ends its run in a safe stop; neither host leaves a process or
/// shared memory behind.
#[test]
fn a_sigkilled_bridge_fails_its_host_s_run_and_the_plant_brakes() {
    let _rt = realtime_lock();
    let (plant, controller) = (TempDir::new("bkill-p"), TempDir::new("bkill-c"));
    let mut hosts = Hosts::new("bkill");
    let endpoint = format!("tcp/{PLANT_ADDR}:{PORT}");
    let sc = two_link();
    let common = [
        "--scenario",
        &sc,
        "--duration",
        "8",
        "--hold-misses",
        "100",
        "--peer-timeout",
        "30",
    ];
    let p = hosts.side_args(plant.path(), true, &endpoint, &common);
    let c = hosts.side_args(controller.path(), false, &endpoint, &common);
    let (ip, ic) = (hosts.spawn_hil(true, &p), hosts.spawn_hil(false, &c));
    hil_tests::wait_for_plant(&hosts.run_id);
    // Two seconds into the loop (the plant's host starts its plant last).
    std::thread::sleep(Duration::from_secs(2));
    let bridges: Vec<(u32, String)> = hil_tests::processes_mentioning(&hosts.run_id)
        .into_iter()
        .filter(|(_, cmd)| cmd.contains("hil-bridge") && cmd.contains("--role controller"))
        .collect();
    assert_eq!(
        bridges.len(),
        1,
        "the controller host's bridge: {bridges:?}"
    );
    // SAFETY: kill(2) on a pid this test just listed; no memory is involved.
    assert_eq!(unsafe { libc::kill(bridges[0].0 as i32, libc::SIGKILL) }, 0);

    let c = hosts.wait(ic, Duration::from_secs(60), false);
    let said = text(&c.stdout);
    assert!(!c.status.success(), "the controller's host: {said}");
    let last = said.lines().last().unwrap_or("");
    assert!(
        last.contains("bridge") && last.contains("killed by signal 9"),
        "the controller host's last line: {last}"
    );
    let p = hosts.wait(ip, Duration::from_secs(60), true);
    assert_eq!(p.status.code(), Some(3), "{}", text(&p.stdout));
    let summary = read_json(&plant.path().join("summary.json"));
    assert!(summary["safe_stop_at_end"].is_object(), "{summary}");
    hosts.assert_nothing_left();
}
