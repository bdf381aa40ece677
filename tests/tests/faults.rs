//! Fault injection in real time at 1 kHz: kill and stop processes, check what the plant
//! did, what was detected, and that nothing is left behind. Assertions are on counts
//! and orderings, never on tight latencies: the machine is shared and noisy.

use hil_tests::*;
use serde_json::Value;
use std::path::Path;
use std::time::Duration;

const LONG: Duration = Duration::from_secs(120);

fn run_with_faults(dir: &Path, id: &str, duration: &str, faults: &[&str]) -> Value {
    run_holding_with_faults(None, dir, id, duration, faults)
}

/// A run of the two-link scenario with `faults`, its plant holding `hold_misses` misses
/// before it brakes (the scenario's 10 when `None`); the summary.
fn run_holding_with_faults(
    hold_misses: Option<u32>,
    dir: &Path,
    id: &str,
    duration: &str,
    faults: &[&str],
) -> Value {
    let mut extra = vec![
        "--scenario".to_string(),
        scenario("two_link").to_string_lossy().into_owned(),
    ];
    if let Some(hold) = hold_misses {
        extra.extend(["--hold-misses".to_string(), hold.to_string()]);
    }
    for f in faults {
        extra.extend(["--fault".to_string(), f.to_string()]);
    }
    let extra: Vec<&str> = extra.iter().map(String::as_str).collect();
    let args = run_args(id, dir, duration, &extra);
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    let output = hil(&args, LONG);
    let summary = read_json(&dir.join("summary.json"));
    // A run that ended braked says so in its last line and its exit status.
    if summary["safe_stop_at_end"].is_object() {
        let stderr = text(&output.stderr);
        assert_eq!(
            output.status.code(),
            Some(3),
            "a braked run exits 3: {stderr}"
        );
        let last = stderr.lines().last().unwrap_or("");
        assert!(
            last.contains("ended in a safe stop at cycle"),
            "last line: {last}"
        );
    } else {
        assert_success(&output, &format!("hil {}", args.join(" ")));
    }
    assert_nothing_left(id);
    summary
}

fn exits(dir: &Path) -> Vec<(String, String)> {
    let p = read_json(&dir.join("processes.json"));
    p["exits"]
        .as_array()
        .unwrap()
        .iter()
        .map(|e| {
            (
                e["process"].as_str().unwrap().to_string(),
                e["end"].as_str().unwrap().to_string(),
            )
        })
        .collect()
}

#[test]
fn killing_the_controller_engages_the_brake_within_n_plus_1_cycles_of_its_last_torque() {
    let _rt = realtime_lock();
    let dir = TempDir::new("killctl");
    // A host pause of `hold_misses` (10) periods before the kill would brake the run early and
    // for good (the brake is latched), so this run holds longer: the bound is the same
    // rule with its own n.
    const HOLD: u64 = 100;
    let s = run_holding_with_faults(
        Some(HOLD as u32),
        dir.path(),
        &run_id("killctl"),
        "4",
        &["kill:controller@2"],
    );
    assert_eq!(s["timing"]["safe_stop"], true);
    let plant = read_json(&dir.path().join("plant_timing.json"));
    assert_eq!(plant["cycles"], 4000, "the plant must run to the end");
    let brake = plant_events(dir.path(), "brake_engaged");
    assert_eq!(brake.len(), 1, "one brake engagement");
    assert_eq!(
        s["safe_stop_at_end"]["cycle"], brake[0],
        "the run ended braked"
    );
    // The last cycle whose torque arrived before the brake, from the recording.
    let recording = read_recording_cycles(dir.path());
    let last_torque = recording
        .iter()
        .filter(|(c, latency, _)| *c < brake[0] && *latency > 0)
        .map(|(c, _, _)| *c)
        .max()
        .unwrap();
    assert!(
        brake[0] - last_torque <= HOLD + 1,
        "brake at {} but last torque at {last_torque}",
        brake[0]
    );
    assert!(
        brake[0] >= 2000 - 5,
        "the brake engaged before the fault: {}",
        brake[0]
    );
    // A silent controller must not drag the plant off its clock. Each silent cycle is
    // decided at its deadline, the next tick, so its successor's state leaves a little
    // after that tick (more so on a loaded machine); but before the deadline rule stopped
    // extending after a miss, that lag added up cycle after cycle, tens of milliseconds
    // by the end of the run. The lag at the end is measured, not a latency asserted.
    let mut lags = monitor::read_recording_status(dir.path().join("recording-0.bin"))
        .expect("recording")
        .cycles()
        .iter()
        .filter(|r| r.cycle > brake[0])
        .map(|r| r.stamps.state_sent_ns.saturating_sub(r.stamps.tick_ns))
        .collect::<Vec<u64>>();
    assert!(lags.len() > 1000, "{} silent cycles recorded", lags.len());
    let mut last = lags.split_off(lags.len() - 200);
    last.sort_unstable();
    let median_lag_ns = last[last.len() / 2];
    assert!(
        median_lag_ns < 1_000_000,
        "the plant fell {median_lag_ns} ns behind its ticks with a dead controller \
         (late ticks: {})",
        plant["late_ticks"]
    );
    let f = &s["faults"]["injected"][0];
    assert_eq!(f["detected"]["by"], "plant");
    assert_eq!(f["safe_reaction"]["event"], "brake_engaged");
    assert!(
        f["safe_reaction"]["after_cycles"].as_i64().unwrap()
            >= f["detected"]["after_cycles"].as_i64().unwrap()
    );
    // Braked joints stay still: zero velocity in every cycle after the brake.
    assert!(
        recording
            .iter()
            .filter(|(c, _, _)| *c > brake[0])
            .all(|(_, _, dq0)| *dq0 == 0.0)
    );
}

/// (cycle, latency_ns, dq of joint 0) of every recorded cycle.
fn read_recording_cycles(dir: &Path) -> Vec<(u64, u64, f64)> {
    let recording = monitor::read_recording_status(dir.join("recording-0.bin")).expect("recording");
    recording
        .cycles()
        .iter()
        .map(|r| (r.cycle, r.latency_ns, r.dq[0]))
        .collect()
}

#[test]
fn stopping_the_controller_for_200_ms_counts_misses_rejects_stale_torques_and_brakes() {
    let _rt = realtime_lock();
    let dir = TempDir::new("stopctl");
    let s = run_with_faults(
        dir.path(),
        &run_id("stopctl"),
        "4",
        &["stop:controller@1.5:0.2"],
    );
    let t = &s["timing"];
    assert!(
        t["deadline_misses"].as_u64().unwrap() >= 150,
        "a 200 ms stall must miss most of its 200 cycles: {t}"
    );
    assert!(
        t["stale_torques"].as_u64().unwrap() >= 1,
        "answers to old states after SIGCONT must be rejected: {t}"
    );
    assert_eq!(
        t["safe_stop"], true,
        "200 misses exceed hold_misses: the brake must engage"
    );
    assert_eq!(plant_events(dir.path(), "brake_engaged").len(), 1);
    // The stopped controller did not announce itself again, so the brake stays latched.
    assert!(plant_events(dir.path(), "rearmed").is_empty());
    assert!(
        exits(dir.path())
            .iter()
            .all(|(_, end)| end == "exit status 0"),
        "{:?}",
        exits(dir.path())
    );
}

#[test]
fn a_restarted_controller_rearms_the_plant_and_tracking_reconverges() {
    let _rt = realtime_lock();
    let dir = TempDir::new("restart");
    let s = run_holding_with_faults(
        Some(50),
        dir.path(),
        &run_id("restart"),
        "12",
        &["kill:controller@2", "restart:controller@2.5"],
    );
    let f = &s["faults"];
    assert_eq!(f["brake_engagements"], 1);
    assert_eq!(f["rearms"].as_array().unwrap().len(), 1, "{f}");
    let rearm = f["rearms"][0]["cycle"].as_u64().unwrap();
    let brake = plant_events(dir.path(), "brake_engaged")[0];
    assert!(
        brake < rearm,
        "re-arm {rearm} must follow the brake {brake}"
    );
    assert_eq!(f["injected"][1]["safe_reaction"]["event"], "rearmed");
    assert_eq!(f["reconverged"], true, "{}", f["tracking_after_recovery"]);
}

#[test]
fn killing_the_monitor_costs_the_loop_nothing_and_a_restarted_monitor_records_a_new_segment() {
    let _rt = realtime_lock();
    let dir = TempDir::new("killmon");
    // With a 200-miss tolerance a host pause cannot brake the run, while a loop that
    // waited for the dead monitor would miss every one of the remaining 2500 cycles.
    let s = run_holding_with_faults(
        Some(200),
        dir.path(),
        &run_id("killmon"),
        "4",
        &["kill:monitor@1.5", "restart:monitor@2"],
    );
    let plant = read_json(&dir.path().join("plant_timing.json"));
    assert_eq!(plant["cycles"], 4000);
    let c = &plant["counters"];
    assert_eq!(c["safe_stop"], false, "the brake engaged: {c}");
    assert!(c["max_consecutive_misses"].as_u64().unwrap() < 200, "{c}");
    assert!(
        dir.path().join("recording-0.bin").exists() && dir.path().join("recording-1.bin").exists()
    );
    // The summary covers both segments (the supervisor reports from the recordings):
    // the first monitor's ~1.5 s, the restarted one's ~2 s, and the gap between them.
    let r = &s["recording"];
    let (samples, unrecorded) = (
        r["samples"].as_u64().unwrap(),
        r["unrecorded"].as_u64().unwrap(),
    );
    assert_eq!(samples + unrecorded, 4000, "{r}");
    assert!(
        (2500..=3900).contains(&samples),
        "two segments should hold ~3.5 s of cycles, have {samples}"
    );
    let gap = &r["unrecorded_ranges"][0];
    let first = gap[0].as_u64().unwrap();
    assert!((1000..=2000).contains(&first), "gap from {first}: {r}");
    assert!(s["tracking"]["rms_e1"][0].is_number());
}

#[test]
fn killing_the_plant_is_detected_and_controller_and_monitor_exit_cleanly() {
    let _rt = realtime_lock();
    let dir = TempDir::new("killplant");
    let s = run_with_faults(dir.path(), &run_id("killplant"), "4", &["kill:plant@1.5"]);
    let f = &s["faults"];
    assert!(
        f["plant_lost"]
            .as_str()
            .is_some_and(|r| r.contains("plant")),
        "{f}"
    );
    let detected = &f["injected"][0]["detected"];
    assert!(
        ["controller", "monitor"].contains(&detected["by"].as_str().unwrap()),
        "{f}"
    );
    assert_eq!(f["all_detected"], true);
    for (process, end) in exits(dir.path()) {
        if process != "plant" {
            assert_eq!(end, "exit status 0", "{process} did not exit cleanly");
        }
    }
}

#[test]
fn twenty_sigkills_of_the_whole_run_then_a_clean_run_succeeds() {
    let _rt = realtime_lock();
    let id = run_id("kill20");
    let dir = TempDir::new("kill20");
    for round in 0..20 {
        // Each round its own directory: a run never reuses another's.
        let running = spawn_run(&id, &dir.path().join(format!("round-{round}")), "30");
        wait_for_plant(&id);
        std::thread::sleep(Duration::from_millis(50 + 10 * round));
        kill_group(running.pgid);
        drop(running);
        // The next round starts once this one's processes are gone, as a user would.
        let start = std::time::Instant::now();
        while !processes_mentioning(&id).is_empty() {
            assert!(
                start.elapsed() < Duration::from_secs(10),
                "round {round}: killed processes linger"
            );
            std::thread::sleep(Duration::from_millis(10));
        }
    }
    let clean = TempDir::new("kill20clean");
    let s = run_with_faults(clean.path(), &id, "1", &[]);
    assert_eq!(s["recording"]["samples"], 1000);
    assert_eq!(s["recording"]["lost"], 0);
}

#[test]
fn shared_memory_and_run_files_are_owner_only() {
    use std::os::unix::fs::PermissionsExt;
    let _rt = realtime_lock();
    let id = run_id("perm");
    let base = TempDir::new("perm");
    // A directory the run makes itself (an existing one keeps its owner's mode).
    let out = base.path().join("out");
    let running = spawn_tolerant_run(&id, &out, "3");
    let start = std::time::Instant::now();
    while shared_memory_of(&id)
        .iter()
        .filter(|p| p.starts_with("/dev/shm"))
        .count()
        < 5
    {
        assert!(
            start.elapsed() < Duration::from_secs(30),
            "run never created its segments"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    std::thread::sleep(Duration::from_millis(300));
    let mut checked = 0;
    for path in shared_memory_of(&id) {
        let Ok(meta) = std::fs::metadata(&path) else {
            continue;
        };
        let mode = meta.permissions().mode() & 0o777;
        // iceoryx2 creates its per-prefix management counter world-writable; the run
        // closes it once its node exists: it must be owner-only too.
        assert_eq!(
            mode & 0o077,
            0,
            "{} is {mode:o}: group/other may access it",
            path.display()
        );
        checked += 1;
    }
    assert!(checked >= 5, "too few segments checked: {checked}");
    let output = running.wait_output(LONG);
    assert_success(&output, "the run");
    for entry in std::fs::read_dir(&out).unwrap().flatten() {
        let mode = entry.metadata().unwrap().permissions().mode() & 0o777;
        assert_eq!(mode & 0o077, 0, "{} is {mode:o}", entry.path().display());
    }
    let dir_mode = std::fs::metadata(&out).unwrap().permissions().mode() & 0o777;
    assert_eq!(dir_mode, 0o700);
}

#[test]
fn hil_clean_removes_what_a_killed_run_left_and_spares_live_runs() {
    let _rt = realtime_lock();
    let (killed, live) = (run_id("clean-killed"), run_id("clean-live"));
    let (dir_killed, dir_live) = (TempDir::new("clean1"), TempDir::new("clean2"));
    let running = spawn_run(&killed, dir_killed.path(), "30");
    wait_for_plant(&killed);
    std::thread::sleep(Duration::from_millis(300));
    kill_group(running.pgid);
    drop(running);
    assert!(
        !shared_memory_of(&killed).is_empty(),
        "the killed run left nothing: the test proves nothing"
    );
    let other = spawn_tolerant_run(&live, dir_live.path(), "3");
    wait_for_plant(&live);
    let out = hil(&["clean", "--prefix", "t-clean-"], LONG);
    assert_success(&out, "hil clean");
    assert!(
        text(&out.stdout).contains(&format!("cleaned run {killed}")),
        "{}",
        text(&out.stdout)
    );
    assert!(
        !text(&out.stdout).contains(&live),
        "a live run was touched: {}",
        text(&out.stdout)
    );
    assert!(
        shared_memory_of(&killed).is_empty(),
        "left: {:?}",
        shared_memory_of(&killed)
    );
    let out = other.wait_output(LONG);
    assert_success(&out, "the live run");
    assert_eq!(
        read_json(&dir_live.path().join("summary.json"))["recording"]["lost"],
        0
    );
}

/// Removes the files a test made in the iceoryx2 root when dropped (a failed test too).
struct Fabricated(Vec<std::path::PathBuf>);

impl Drop for Fabricated {
    fn drop(&mut self) {
        for path in self.0.iter().rev() {
            let _ = std::fs::remove_file(path).or_else(|_| std::fs::remove_dir(path));
        }
    }
}

/// What a process killed while iceoryx2 made its node leaves: the node's directory
/// (named by the node id) with its details, and the lock of a monitor token never
/// finished. iceoryx2 lists no such node, so its clean-up of dead nodes never removes
/// them; `hil clean` must, and say so once.
#[test]
fn hil_clean_removes_the_node_files_of_a_process_killed_while_it_made_its_node() {
    use std::os::unix::fs::DirBuilderExt;
    let id = run_id("half-node");
    let nodes = std::path::Path::new("/tmp/iceoryx2/nodes");
    std::fs::DirBuilder::new()
        .recursive(true)
        .mode(0o750)
        .create(nodes)
        .unwrap();
    let node_id = format!("7{:09}{:06}", std::process::id(), 424_242);
    let node_dir = nodes.join(&node_id);
    let details = node_dir.join(format!("hil_{id}_node.details"));
    let lock = nodes.join(format!("hil_{id}_{node_id}.node_monitor_owner_lock"));
    let _made = Fabricated(vec![node_dir.clone(), details.clone(), lock.clone()]);
    std::fs::create_dir(&node_dir).unwrap();
    std::fs::write(&details, b"node details").unwrap();
    std::fs::write(&lock, b"").unwrap();
    assert_eq!(
        shared_memory_of(&id).len(),
        2,
        "{:?}",
        shared_memory_of(&id)
    );

    let out = hil(&["clean", "--prefix", &id], LONG);
    assert_success(&out, "hil clean");
    let said = text(&out.stdout);
    assert_eq!(
        said.lines().collect::<Vec<_>>(),
        [
            format!("cleaned run {id}"),
            "1 stale run(s) cleaned".to_string()
        ],
        "{said}"
    );
    assert!(
        !details.exists() && !lock.exists(),
        "left: {:?}",
        shared_memory_of(&id)
    );
    assert!(!node_dir.exists(), "the node's directory is left");
    assert_nothing_left(&id);

    let again = hil(&["clean", "--prefix", &id], LONG);
    assert_success(&again, "the second hil clean");
    assert_eq!(text(&again.stdout).trim(), "0 stale run(s) cleaned");
}

/// Waits until no process mentions `id` (at most `within`), then asserts it.
fn all_gone(id: &str, within: Duration) {
    let start = std::time::Instant::now();
    while !processes_mentioning(id).is_empty() && start.elapsed() < within {
        std::thread::sleep(Duration::from_millis(50));
    }
    assert!(
        processes_mentioning(id).is_empty(),
        "left running {within:?} after the supervisor died: {:?}",
        processes_mentioning(id)
    );
}

/// SIGKILLs `hil` itself, not its process group, and waits until every process of
/// the run is gone.
fn kill_supervisor_alone(run: &Spawned, id: &str) {
    // SAFETY: kill(2) on the supervisor's pid alone.
    unsafe { libc::kill(run.child.id() as i32, libc::SIGKILL) };
    all_gone(id, Duration::from_secs(15));
}

/// Every child left through its normal exit path: no process's log has a panic (on a
/// closed pipe, say).
fn assert_no_log_panicked(dir: &Path) {
    for log in ["plant.log", "controller.log", "monitor.log"] {
        let text = std::fs::read_to_string(dir.join(log)).unwrap_or_default();
        assert!(!text.contains("panicked"), "{log}: {text}");
    }
}

/// Drops the run, removes what it left with `hil clean`, and checks that nothing is.
fn clean_after(run: Spawned, id: &str) {
    drop(run);
    let cleaned = hil(&["clean", "--prefix", id], LONG);
    assert_success(&cleaned, "hil clean");
    assert_nothing_left(id);
}

#[test]
fn children_of_a_sigkilled_supervisor_end_cleanly_and_write_what_they_have() {
    let _rt = realtime_lock();
    let dir = TempDir::new("killsup");
    let id = run_id("killsup");
    let run = spawn_run(&id, dir.path(), "20");
    wait_for_plant(&id);
    std::thread::sleep(Duration::from_millis(1500));
    kill_supervisor_alone(&run, &id);
    // Every child left through its normal exit path: the plant's report and the
    // monitor's summary are there, and nobody panicked on a closed pipe.
    let plant = read_json(&dir.path().join("plant_timing.json"));
    let cycles = plant["cycles"].as_u64().unwrap();
    assert!(
        (1000..20_000).contains(&cycles),
        "plant ran {cycles} cycles"
    );
    let summary = read_json(&dir.path().join("summary.json"));
    assert_eq!(
        summary["recording"]["samples"], cycles,
        "every cycle recorded"
    );
    assert_no_log_panicked(dir.path());
    clean_after(run, &id);
}

#[test]
fn a_supervisor_sigkilled_during_a_stop_fault_leaves_no_process_stopped() {
    let _rt = realtime_lock();
    let dir = TempDir::new("killstop");
    let id = run_id("killstop");
    let args = run_args(&id, dir.path(), "20", &["--fault", "stop:controller@1:3s"]);
    let run = spawn("hil", &args.iter().map(String::as_str).collect::<Vec<_>>());
    wait_for_plant(&id);
    std::thread::sleep(Duration::from_millis(2500));
    // The controller is stopped now. The stop ends (at 4 s of run time, or when the
    // kernel resumes the orphaned group) whatever happens to the supervisor: the
    // controller resumes and ends with the others.
    kill_supervisor_alone(&run, &id);
    assert!(
        dir.path().join("plant_timing.json").exists(),
        "the plant wrote no report"
    );
    assert!(
        dir.path().join("summary.json").exists(),
        "the monitor wrote no summary"
    );
    assert_no_log_panicked(dir.path());
    clean_after(run, &id);
}
