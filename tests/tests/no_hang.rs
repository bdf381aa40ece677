//! Nothing makes `hil run` hang or blow up: a child outliving the run, a restarted
//! incarnation that never says hello, a controller writing tens of megabytes, a plant
//! SIGKILLed mid-run. The controllers here are the built-in one behind a shell that
//! stays (no `exec`), which is also how a user's wrapper script starts one.

use hil_tests::*;
use std::path::Path;
use std::time::{Duration, Instant};

const LONG: Duration = Duration::from_secs(180);

/// A `--controller-cmd` running `before` in a shell, then the built-in controller of the
/// run (from the environment the supervisor gives it), then `after`.
fn behind_a_shell(before: &str, after: &str) -> String {
    let controller = bin_dir().join("controller");
    format!(
        "sh -c '{before} {} --run-id \"$HIL_RUN_ID\" --scenario \"$HIL_SCENARIO\" \
         --mode \"$HIL_MODE\" --startup-timeout \"$HIL_STARTUP_TIMEOUT\"; {after}'",
        controller.display()
    )
}

fn run(id: &str, out: &Path, args: &[&str]) -> (std::process::Output, Duration) {
    let out = out.to_string_lossy();
    let mut all = vec!["run", "--quiet", "--run-id", id, "--out", &out];
    all.extend_from_slice(args);
    let start = Instant::now();
    let output = spawn("hil", &all).wait_output(LONG);
    (output, start.elapsed())
}

fn last_line(out: &std::process::Output) -> String {
    text(&out.stderr).lines().last().unwrap_or("").to_string()
}

/// Asserts that the process a failed run's last line names (`... (pid N) ...`) is gone: a
/// failed run writes no `processes.json`.
fn assert_named_gone(line: &str) {
    let pid: u32 = line
        .split("(pid ")
        .nth(1)
        .and_then(|rest| rest.split(')').next())
        .and_then(|pid| pid.parse().ok())
        .unwrap_or_else(|| panic!("no pid in `{line}`"));
    assert!(
        !Path::new(&format!("/proc/{pid}")).exists(),
        "pid {pid} is still running"
    );
}

#[test]
fn a_controller_outliving_the_run_is_stopped_named_and_fails_the_run() {
    let dir = TempDir::new("outlive");
    let id = run_id("outlive");
    let command = behind_a_shell("", "exec sleep 600");
    let (out, took) = run(&id, dir.path(), &lockstep_with_controller_cmd(&command));
    let stderr = text(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{stderr}");
    let last = last_line(&out);
    assert!(
        last.contains("controller (pid ")
            && last.contains("still running 15 s after the plant ended the run: stopped (SIGTERM)"),
        "{stderr}"
    );
    // The controller's own part ran to the end: the whole run was recorded.
    assert_eq!(read_json(&dir.path().join("summary.json"))["cycles"], 1000);
    assert!(took < Duration::from_secs(120), "took {took:?}");
    assert_nothing_left(&id);
    assert_named_gone(&last);
}

#[test]
fn a_restarted_controller_that_never_says_hello_is_stopped_and_named() {
    let _rt = realtime_lock();
    let dir = TempDir::new("nohello");
    let id = run_id("nohello");
    // The first incarnation is the controller; the restarted one only sleeps.
    let marker = dir.path().join("started-once");
    let before = format!(
        "if [ -e {m} ]; then exec sleep 600; fi; touch {m};",
        m = marker.display()
    );
    let command = behind_a_shell(&before, "true");
    let (out, _) = run(
        &id,
        &dir.path().join("out"),
        &[
            "--duration",
            "30",
            "--startup-timeout",
            "3",
            "--controller-cmd",
            &command,
            "--fault",
            "kill:controller@1",
            "--fault",
            "restart:controller@1.5",
        ],
    );
    let stderr = text(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{stderr}");
    let last = last_line(&out);
    assert!(
        last.contains("controller (pid ")
            && last
                .contains("restarted at 1.5 s, did not say hello within 3 s: stopped it (SIGTERM)"),
        "{stderr}"
    );
    assert_nothing_left(&id);
    assert_named_gone(&last);
}

#[test]
fn a_controller_writing_twenty_megabytes_costs_linear_time_and_is_forwarded_capped() {
    let dir = TempDir::new("chatty");
    let id = run_id("chatty");
    let out_dir = dir.path().join("out");
    // 20 MB of 100-byte lines on its stderr before it starts.
    let command = behind_a_shell(
        "head -c 20000000 /dev/zero | tr \"\\\\0\" x | fold -w 99 >&2;",
        "true",
    );
    let out_arg = out_dir.to_string_lossy().into_owned();
    // Not quiet: the children's output is forwarded to ours.
    let args = ["run", "--run-id", &id, "--out", &out_arg]
        .into_iter()
        .chain(lockstep_with_controller_cmd(&command))
        .collect::<Vec<_>>();
    let out = spawn("hil", &args).wait_output(LONG);
    let stderr = text(&out.stderr);
    assert_success(&out, "a run with a chatty controller");
    let log = std::fs::metadata(out_dir.join("controller.log"))
        .unwrap()
        .len();
    assert!(log >= 20_000_000, "the log has everything: {log} bytes");
    assert!(stderr.len() < 2 << 20, "{} bytes forwarded", stderr.len());
    let notice = stderr
        .lines()
        .find(|l| l.starts_with("hil: not forwarded: "))
        .unwrap_or_else(|| {
            panic!(
                "no notice of what was not forwarded: {}",
                &stderr[stderr.len().saturating_sub(2000)..]
            )
        });
    assert!(
        notice.contains("beyond the first 1048576 bytes"),
        "{notice}"
    );
    assert!(notice.contains("controller.log has all of it"), "{notice}");
    assert_nothing_left(&id);
}

#[test]
fn a_sigkilled_plant_ends_the_run_within_seconds_and_hil_says_it_died() {
    let _rt = realtime_lock();
    let dir = TempDir::new("deadplant");
    let id = run_id("deadplant");
    let (out, _) = run(
        &id,
        dir.path(),
        &["--duration", "4", "--fault", "kill:plant@2"],
    );
    let ended_ns = runtime::clock::now_ns();
    let stderr = text(&out.stderr);
    let p = read_json(&dir.path().join("processes.json"));
    let killed_ns = p["faults"][0]["stamp_ns"].as_u64().expect("the kill");
    let after_kill = Duration::from_nanos(ended_ns - killed_ns);
    // The controller would give up on its own only after its 10 s without a state.
    assert!(
        after_kill < Duration::from_secs(5),
        "the run went on {after_kill:?} after the plant was killed: {stderr}"
    );
    assert!(
        stderr
            .lines()
            .any(|l| l.contains("hil: plant (pid ") && l.contains("died (killed by signal 9)")),
        "{stderr}"
    );
    let s = read_json(&dir.path().join("summary.json"));
    assert!(
        s["faults"]["plant_lost"]
            .as_str()
            .is_some_and(|r| r.contains("plant")),
        "{}",
        s["faults"]
    );
    assert_nothing_left(&id);
}
