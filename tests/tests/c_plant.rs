//! A robot's driver in C++ on the client library's plant side (examples/cpp/fake_robot)
//! as the run's plant, `hil run --plant-cmd`: the run goes through every cycle with the
//! built-in controller, a failing driver ends it in one line, a killed one is detected
//! and nothing is left behind; a mistaken command line is one line too. Skipped, saying
//! why, without `c++` (under `CI=1` that fails).

use hil_tests::c_build::{build, found};
use hil_tests::*;
use std::path::{Path, PathBuf};
use std::time::Duration;

const LONG: Duration = Duration::from_secs(240);

/// The fake robot, built into `dir`.
fn fake_robot(dir: &Path) -> PathBuf {
    build("c++", "examples/cpp/fake_robot.cpp", dir)
}

/// `hil run --quiet --run-id ID --out DIR args...`: its output and the run id.
fn hil_run(test: &str, out: &Path, args: &[&str]) -> (std::process::Output, String) {
    let id = run_id(test);
    let dir = out.to_string_lossy();
    let mut all = vec!["run", "--quiet", "--run-id", &id, "--out", &dir];
    all.extend_from_slice(args);
    (hil(&all, LONG), id)
}

/// What the run's plant process was, by `processes.json`: the pid it was started as.
fn plant_pids(out: &Path) -> Vec<u64> {
    read_json(&out.join("processes.json"))["started"]
        .as_array()
        .expect("started list")
        .iter()
        .filter(|p| p["process"] == "plant")
        .map(|p| p["pid"].as_u64().unwrap())
        .collect()
}

/// The fake robot in lockstep with the built-in `smdob`: every cycle runs, is recorded
/// and counted by the summary and the plant's report, which the library wrote.
#[test]
fn the_fake_robot_is_the_plant_of_a_lockstep_run_to_its_end() {
    if !found("c++") {
        return cannot_run("no `c++` to build examples/cpp with");
    }
    let _rt = realtime_lock();
    let bin = TempDir::new("plant-bin");
    let exe = fake_robot(bin.path());
    let dir = TempDir::new("plant-ls");
    let command = exe.to_string_lossy();
    let (output, id) = hil_run(
        "plant-ls",
        dir.path(),
        &[
            "--mode",
            "lockstep",
            "--duration",
            "1.5",
            "--controller",
            "smdob",
            "--plant-cmd",
            &command,
        ],
    );
    assert_success(&output, "hil run --plant-cmd fake_robot");
    assert_nothing_left(&id);
    assert_processes_gone(dir.path());
    let s = read_json(&dir.path().join("summary.json"));
    assert_eq!(s["cycles"], 1500, "{s}");
    assert_eq!(s["recording"]["samples"], 1500);
    assert_eq!(s["recording"]["lost"], 0);
    let timing = read_json(&dir.path().join("plant_timing.json"));
    assert_eq!(timing["cycles"], 1500, "{timing}");
    assert_eq!(timing["counters"]["on_time"], 1500, "{timing}");
    assert_eq!(timing["counters"]["deadline_misses"], 0, "{timing}");
    assert_eq!(plant_pids(dir.path()).len(), 1);
    let log = std::fs::read_to_string(dir.path().join("plant.log")).unwrap_or_default();
    assert!(!log.contains("error"), "plant.log: {log}");
}

/// Both sides on the client library: the fake robot as the plant, the C `smdob` as the
/// controller, in lockstep to the end of the run.
#[test]
fn the_fake_robot_and_a_c_controller_run_a_lockstep_run_together() {
    if !(found("c++") && found("cc")) {
        return cannot_run("no `c++` and `cc` to build examples/cpp and examples/c with");
    }
    let _rt = realtime_lock();
    let bin = TempDir::new("plant-both-bin");
    let robot = fake_robot(bin.path());
    let controller = build("cc", "examples/c/smdob.c", bin.path());
    let dir = TempDir::new("plant-both");
    let (robot, controller) = (robot.to_string_lossy(), controller.to_string_lossy());
    let (output, id) = hil_run(
        "plant-both",
        dir.path(),
        &[
            "--mode",
            "lockstep",
            "--duration",
            "1",
            "--plant-cmd",
            &robot,
            "--controller-cmd",
            &controller,
        ],
    );
    assert_success(
        &output,
        "hil run --plant-cmd fake_robot --controller-cmd smdob",
    );
    assert_nothing_left(&id);
    assert_processes_gone(dir.path());
    let s = read_json(&dir.path().join("summary.json"));
    assert_eq!(
        (s["cycles"].clone(), s["recording"]["samples"].clone()),
        (1000.into(), 1000.into())
    );
    let stats = controller_stats(dir.path());
    assert_eq!(stats["answered"], 1000);
    assert_eq!(stats["end"], "run ended");
}

/// A driver whose write-torque call fails ends the run at that cycle: the run fails,
/// its last line names the plant and the failing call, and nothing is left behind.
#[test]
fn a_failing_driver_ends_the_run_in_one_line() {
    if !found("c++") {
        return cannot_run("no `c++` to build examples/cpp with");
    }
    let _rt = realtime_lock();
    let bin = TempDir::new("plant-fail-bin");
    let exe = fake_robot(bin.path());
    let dir = TempDir::new("plant-fail");
    let command = format!("{} --fail-at 300", exe.display());
    let (output, id) = hil_run(
        "plant-fail",
        dir.path(),
        &[
            "--mode",
            "lockstep",
            "--duration",
            "1",
            "--plant-cmd",
            &command,
        ],
    );
    assert!(!output.status.success(), "the run succeeded");
    let stderr = text(&output.stderr);
    let last = stderr.lines().last().unwrap_or("");
    assert!(
        last.contains("plant") && last.contains("write_torque failed at cycle 300"),
        "last line: {last}\n{stderr}"
    );
    assert_nothing_left(&id);
    // A failed run leaves no processes.json: the driver is found by its path.
    let left = processes_mentioning(&exe.to_string_lossy());
    assert!(left.is_empty(), "still running: {left:?}");
    let timing = read_json(&dir.path().join("plant_timing.json"));
    assert_eq!(timing["cycles"], 301, "{timing}");
    assert_eq!(timing["stopped"], "the robot's driver failed");
}

/// A 3 s real-time run of the fake robot (built into `out`) as the plant, with `fault`.
fn fake_robot_realtime_run(test: &str, out: &Path, fault: &str) -> (std::process::Output, String) {
    let bin = TempDir::new(&format!("{test}-bin"));
    let exe = fake_robot(bin.path());
    let command = exe.to_string_lossy();
    let run = [
        "--mode",
        "realtime",
        "--duration",
        "3",
        "--fault",
        fault,
        "--plant-cmd",
        &command,
    ];
    hil_run(test, out, &[&TOLERATE_HOST_PAUSES[..], &run].concat())
}

/// `kill:plant` of a real-time run with the fake robot: the controller and the monitor
/// detect the loss and exit cleanly, and nothing of the run is left behind.
#[test]
fn killing_the_fake_robot_is_detected_and_nothing_is_left_behind() {
    if !found("c++") {
        return cannot_run("no `c++` to build examples/cpp with");
    }
    let _rt = realtime_lock();
    let dir = TempDir::new("plant-kill");
    let (output, id) = fake_robot_realtime_run("plant-kill", dir.path(), "kill:plant@1");
    let stderr = text(&output.stderr);
    assert_nothing_left(&id);
    assert_processes_gone(dir.path());
    let s = read_json(&dir.path().join("summary.json"));
    let f = &s["faults"];
    assert!(
        f["plant_lost"]
            .as_str()
            .is_some_and(|r| r.contains("plant")),
        "{f}\n{stderr}"
    );
    assert_eq!(f["all_detected"], true, "{f}");
    let p = read_json(&dir.path().join("processes.json"));
    for exit in p["exits"].as_array().expect("exits") {
        if exit["process"] != "plant" {
            assert_eq!(exit["end"], "exit status 0", "{exit}\n{stderr}");
        }
    }
}

/// `stop:plant` of a real-time run with the fake robot: the stall is detected, the
/// library's loop resumes with SIGCONT, and the run goes through all its cycles.
#[test]
fn a_stopped_fake_robot_resumes_and_the_run_completes() {
    if !found("c++") {
        return cannot_run("no `c++` to build examples/cpp with");
    }
    let _rt = realtime_lock();
    let dir = TempDir::new("plant-stop");
    let (output, id) = fake_robot_realtime_run("plant-stop", dir.path(), "stop:plant@1:0.2");
    assert_success(&output, "hil run --plant-cmd fake_robot --fault stop:plant");
    assert_nothing_left(&id);
    assert_processes_gone(dir.path());
    let s = read_json(&dir.path().join("summary.json"));
    assert_eq!(s["cycles"], 3000, "{s}");
    assert_eq!(s["recording"]["samples"], 3000);
    let f = &s["faults"];
    assert_eq!(f["injected"][0]["process"], "plant", "{f}");
    assert_eq!(f["all_detected"], true, "{f}");
    let timing = read_json(&dir.path().join("plant_timing.json"));
    assert_eq!(timing["cycles"], 3000, "{timing}");
}

/// A mistaken `--plant-cmd` is one line of error and a failed exit, before anything
/// starts.
#[test]
fn a_mistaken_plant_command_is_one_line_of_error() {
    let dir = TempDir::new("plant-bad");
    let out = dir.path().join("out");
    let out = out.to_string_lossy();
    for (args, expected) in [
        (&["--plant-cmd", "  "][..], "--plant-cmd is empty"),
        (&["--plant-cmd", "'open"], "unterminated"),
        (
            &["--plant-cmd", "no-such-robot-driver"],
            "--plant-cmd: `no-such-robot-driver` is not found on PATH",
        ),
        (
            &["--plant-cmd", "true", "--mode", "offline"],
            "--mode offline",
        ),
        (
            &["--plant-cmd", "true", "--transport", "local"],
            "--transport local",
        ),
    ] {
        let id = run_id("plant-bad");
        let mut all = vec!["run", "--quiet", "--run-id", &id, "--out", &out];
        all.extend_from_slice(args);
        let output = hil(&all, Duration::from_secs(60));
        let stderr = text(&output.stderr);
        assert!(!output.status.success(), "{args:?} succeeded");
        assert_eq!(stderr.trim().lines().count(), 1, "{args:?}: {stderr}");
        assert!(stderr.contains(expected), "{args:?}: {stderr}");
        assert!(!stderr.contains("panicked"), "{args:?}: {stderr}");
        assert!(
            !dir.path().join("out").exists(),
            "{args:?}: something was written"
        );
    }
}
