//! A Python controller in the loop (python/hil_client, examples/python): the same
//! plant, deadlines, faults and monitor as the built-in controller. Skipped, saying why,
//! without the repository's `.venv/`; under `CI=1` they fail instead.

use hil_tests::*;
use serde_json::Value;
use std::path::Path;
use std::time::{Duration, Instant};

const LONG: Duration = Duration::from_secs(180);

fn example(python: &Path, name: &str) -> String {
    format!("{} examples/python/{name}.py", python.display())
}

/// `hil run --quiet --run-id ID --out DIR args...`, its output.
fn hil_run(id: &str, out: &Path, args: &[&str], env: &[(&str, &str)]) -> std::process::Output {
    let out = out.to_string_lossy();
    let mut all = vec!["run", "--quiet", "--run-id", id, "--out", &out];
    all.extend_from_slice(args);
    spawn_with_env("hil", &all, env).wait_output(LONG)
}

fn summary(out: &Path) -> Value {
    read_json(&out.join("summary.json"))
}

/// (u, dhat) of every recorded cycle.
fn recorded(out: &Path) -> Vec<(u64, [f64; 7], [f64; 7])> {
    monitor::read_recording_status(out.join("recording-0.bin"))
        .expect("recording")
        .cycles()
        .iter()
        .map(|r| (r.cycle, r.u, r.dhat))
        .collect()
}

fn close(a: f64, b: f64, relative: f64) -> bool {
    (a - b).abs() <= relative * a.abs().max(b.abs()).max(f64::MIN_POSITIVE)
}

/// Every number of a summary group within `relative` of the other's.
fn assert_group_close(a: &Value, b: &Value, group: &str, relative: f64) {
    for (key, values) in a[group].as_object().expect(group) {
        let other = b[group][key].as_array().expect("same keys");
        for (j, (x, y)) in values.as_array().unwrap().iter().zip(other).enumerate() {
            let (x, y) = (x.as_f64().unwrap(), y.as_f64().unwrap());
            assert!(close(x, y, relative), "{group}.{key}[{j}]: {x} vs {y}");
        }
    }
}

#[test]
fn python_unit_tests_pass() {
    let Some(python) = python() else { return };
    let hil = bin_dir().join("hil");
    let out = spawn_program(
        &python,
        &["-m", "unittest", "discover", "-s", "python/tests", "-v"],
        &[("HIL_BIN", &hil.to_string_lossy())],
    )
    .wait_output(LONG);
    assert_success(&out, "python -m unittest");
    let report = text(&out.stderr);
    println!("{report}");
    assert!(report.contains("OK"), "{report}");
}

/// The Python `smdob` in lockstep gives the built-in `smdob`'s torques: every cycle's
/// torque and estimate within 1e-9 relative, and the summary's numbers too (measured:
/// equal bit for bit), on the client library (both paper scenarios) and on
/// iceoryx2-python (one). Also prints the Python loop's lockstep cycles/s.
#[test]
fn python_smdob_reproduces_the_builtin_smdob_in_lockstep_on_both_paper_scenarios() {
    let Some(python) = python() else { return };
    let _rt = realtime_lock();
    for (name, backend) in [
        ("one_link", "native"),
        ("two_link", "native"),
        ("two_link", "iceoryx2"),
    ] {
        let scenario = scenario(name);
        let scenario = scenario.to_string_lossy();
        let common = ["--scenario", &scenario, "--mode", "lockstep"];
        let (builtin, foreign) = (TempDir::new("py-ref"), TempDir::new("py-smdob"));
        let id = run_id("py-ref");
        let out = hil_run(
            &id,
            builtin.path(),
            &[&common[..], &["--controller", "smdob"]].concat(),
            &[],
        );
        assert_success(&out, "the built-in smdob");
        let id = run_id("py-smdob");
        let command = example(&python, "smdob");
        let started = Instant::now();
        let out = hil_run(
            &id,
            foreign.path(),
            &[&common[..], &["--controller-cmd", &command]].concat(),
            &[("HIL_CLIENT_BACKEND", backend)],
        );
        let wall = started.elapsed().as_secs_f64();
        assert_success(&out, &format!("the Python smdob on {backend}"));
        assert_nothing_left(&id);
        assert_processes_gone(foreign.path());

        let (a, b) = (recorded(builtin.path()), recorded(foreign.path()));
        assert_eq!(a.len(), b.len(), "{name}: cycles recorded");
        let mut identical = 0;
        for ((k, u, dhat), (k2, u2, dhat2)) in a.iter().zip(&b) {
            assert_eq!(k, k2);
            for j in 0..7 {
                assert!(
                    close(u[j], u2[j], 1e-9),
                    "{name} cycle {k} u[{j}]: {} vs {}",
                    u[j],
                    u2[j]
                );
                assert!(close(dhat[j], dhat2[j], 1e-9), "{name} cycle {k} dhat[{j}]");
            }
            identical += usize::from(u == u2);
        }
        let (sa, sb) = (summary(builtin.path()), summary(foreign.path()));
        for group in ["tracking", "estimation", "effort"] {
            assert_group_close(&sa, &sb, group, 1e-9);
        }
        assert_eq!(sb["controller"], "smdob.py");
        assert_eq!(sb["recording"]["lost"], 0);
        let stats = controller_stats(foreign.path());
        let answered = stats["answered"].as_f64().unwrap();
        // Only the library's stats count the wait's wake-ups: which path served.
        assert_eq!(
            stats.get("wake_ups").is_some(),
            backend == "native",
            "{backend}: {stats}"
        );
        assert_eq!(stats["controller"], "smdob.py");
        println!(
            "{name} on {backend}: {identical} of {} torques bit-identical; Python lockstep \
             {:.0} cycles/s ({:.1} s in its loop, {wall:.1} s for the whole run)",
            a.len(),
            answered / stats["wall_s"].as_f64().unwrap(),
            stats["wall_s"].as_f64().unwrap()
        );
    }
}

/// Real time at 1 kHz with the Python controller: every cycle recorded with its
/// telemetry, the plant's counters and the summary agree, and the controller process ran
/// pinned and SCHED_FIFO as the built-in one does. An injected delay shows in every
/// latency (the median is above it).
#[test]
fn a_python_controller_runs_in_real_time_with_pinning_and_injected_delay() {
    let Some(python) = python() else { return };
    let _rt = realtime_lock();
    let dir = TempDir::new("py-rt");
    let id = run_id("py-rt");
    let out_dir = dir.path().join("out");
    let command = example(&python, "smdob");
    let out = hil_run(
        &id,
        &out_dir,
        &[
            "--hold-misses",
            "200",
            "--duration",
            "3",
            "--controller-cmd",
            &command,
            "--inject-delay",
            "fixed:300us",
        ],
        &[],
    );
    assert_success(&out, "a real-time Python run");
    assert_nothing_left(&id);
    assert_processes_gone(&out_dir);
    let s = summary(&out_dir);
    assert_eq!(s["cycles"], 3000);
    assert_eq!(s["recording"]["samples"], 3000);
    // Nothing injected, the plant never lost (the group lists cycles without telemetry
    // when some missed).
    assert_eq!(s["faults"]["injected"], Value::Null);
    assert_eq!(s["faults"]["plant_lost"], Value::Null);
    let plant = read_json(&out_dir.join("plant_timing.json"));
    let misses = plant["counters"]["deadline_misses"].as_u64().unwrap();
    assert_eq!(s["timing"]["deadline_misses"].as_u64().unwrap(), misses);
    assert!(misses < 3000, "every cycle missed");
    let p50 = s["timing"]["latency_us"]["p50"].as_f64().unwrap();
    assert!(
        p50 >= 300.0,
        "a 300 us injected delay, median latency {p50} us"
    );
    // Every recorded cycle the plant accepted carries the controller's telemetry.
    let recording = monitor::read_recording_status(out_dir.join("recording-0.bin")).unwrap();
    let without = recording
        .cycles()
        .iter()
        .filter(|r| r.flags & monitor::record::NO_TELEMETRY != 0)
        .count();
    assert!(
        without <= misses as usize,
        "{without} cycles without telemetry"
    );
    let log = std::fs::read_to_string(out_dir.join("controller.log")).unwrap();
    assert!(log.contains("timer slack 1 ns"), "{log}");
    if runtime::realtime::online_cpus() >= 2 {
        assert!(log.contains("cpu 1"), "{log}");
    }
    assert!(log.contains("SCHED_FIFO"), "{log}");
}

/// Killed, the Python controller leaves the plant holding, then braking within
/// `hold_misses` + 1 cycles of its last torque; restarted, it announces itself, the
/// plant re-arms for it and the tracking re-converges.
#[test]
fn a_killed_python_controller_brakes_the_plant_and_a_restarted_one_rearms_it() {
    let Some(python) = python() else { return };
    let _rt = realtime_lock();
    let dir = TempDir::new("py-restart");
    // Tolerant of the host's pauses (up to 150 ms), still braking 350 ms before the restart.
    let hold_misses: u32 = 150;
    let hold = hold_misses.to_string();
    let out_dir = dir.path().join("out");
    let id = run_id("py-restart");
    let command = example(&python, "smdob");
    let out = hil_run(
        &id,
        &out_dir,
        &[
            "--hold-misses",
            &hold,
            "--duration",
            "12",
            "--controller-cmd",
            &command,
            "--fault",
            "kill:controller@2",
            "--fault",
            "restart:controller@2.5",
        ],
        &[],
    );
    assert_success(&out, "the restart run");
    assert_nothing_left(&id);
    assert_processes_gone(&out_dir);
    let s = summary(&out_dir);
    let f = &s["faults"];
    let brakes = plant_events(&out_dir, "brake_engaged");
    assert_eq!(brakes.len(), 1, "{f}");
    let brake = brakes[0];
    // After the kill, by the clock: fault times are run time, and a host pause of the
    // plant makes the cycle a fault lands on unpredictable.
    let recording = monitor::read_recording_status(out_dir.join("recording-0.bin")).unwrap();
    let killed_ns = recording
        .events()
        .iter()
        .find(|e| e.kind == ipc_types::messages::EventKind::FaultInjected)
        .expect("the kill's event")
        .stamp_ns;
    let braked_ns = read_json(&out_dir.join("plant_timing.json"))["events"]
        .as_array()
        .unwrap()
        .iter()
        .find(|e| e["kind"] == "brake_engaged")
        .unwrap()["stamp_ns"]
        .as_u64()
        .unwrap();
    assert!(
        braked_ns > killed_ns,
        "the brake engaged before the kill: cycle {brake}, {} ms before",
        (killed_ns - braked_ns) / 1_000_000
    );
    let last_torque = recording
        .cycles()
        .iter()
        .filter(|r| r.cycle < brake && r.latency_ns > 0)
        .map(|r| r.cycle)
        .max()
        .unwrap();
    assert!(
        brake - last_torque <= u64::from(hold_misses) + 1,
        "brake at {brake}, last torque at {last_torque}"
    );
    assert_eq!(f["injected"][0]["safe_reaction"]["event"], "brake_engaged");
    let rearms = plant_events(&out_dir, "rearmed");
    assert_eq!(rearms.len(), 1, "{f}");
    assert!(rearms[0] > brake);
    assert_eq!(f["injected"][1]["safe_reaction"]["event"], "rearmed");
    assert_eq!(f["reconverged"], true, "{}", f["tracking_after_recovery"]);
    assert_eq!(s["safe_stop_at_end"], Value::Null);
    // Two incarnations, the killed one by SIGKILL, the restarted one to the end.
    let p = read_json(&out_dir.join("processes.json"));
    let controllers: Vec<&Value> = p["exits"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|e| e["process"] == "controller")
        .collect();
    assert_eq!(controllers.len(), 2, "{p}");
    assert_eq!(controllers[0]["end"], "killed by signal 9");
    assert_eq!(controllers[1]["end"], "exit status 0");
}

/// A stopped Python controller is the same fault as a stopped built-in one: misses,
/// stale answers rejected after SIGCONT, a latched brake it cannot re-arm unannounced.
#[test]
fn a_stopped_python_controller_brakes_the_plant_and_cannot_rearm_it() {
    let Some(python) = python() else { return };
    let _rt = realtime_lock();
    let dir = TempDir::new("py-stop");
    let id = run_id("py-stop");
    let command = example(&python, "pd");
    let out = hil_run(
        &id,
        dir.path(),
        &[
            "--duration",
            "3",
            "--controller-cmd",
            &command,
            "--fault",
            "stop:controller@1:0.2",
        ],
        &[],
    );
    assert_eq!(
        out.status.code(),
        Some(3),
        "a braked run exits 3: {}",
        text(&out.stderr)
    );
    assert_nothing_left(&id);
    assert_processes_gone(dir.path());
    let t = &summary(dir.path())["timing"];
    assert!(t["deadline_misses"].as_u64().unwrap() >= 150, "{t}");
    assert!(t["stale_torques"].as_u64().unwrap() >= 1, "{t}");
    assert_eq!(t["safe_stop"], true);
    assert!(plant_events(dir.path(), "rearmed").is_empty());
}

/// `--controller external`: the run waits, saying how to start a controller, and one
/// started by hand with that environment joins it (for debugging in an IDE).
#[test]
fn a_controller_started_by_hand_joins_a_run_that_waits_for_it() {
    let Some(python) = python() else { return };
    let _rt = realtime_lock();
    let dir = TempDir::new("py-byhand");
    let id = run_id("py-byhand");
    let args = run_args(
        &id,
        dir.path(),
        "2",
        &[
            "--mode",
            "lockstep",
            "--controller",
            "external",
            "--startup-timeout",
            "60",
        ],
    );
    let run = spawn("hil", &args.iter().map(String::as_str).collect::<Vec<_>>());
    // The monitor's log exists once the run has claimed its id and started the monitor:
    // a controller that came earlier would make the id look in use.
    let start = Instant::now();
    while !dir.path().join("monitor.log").exists() {
        assert!(
            start.elapsed() < Duration::from_secs(30),
            "the run never started its monitor"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    // The run's parameters, as its message tells them.
    let scenario = dir.path().join("scenario.toml");
    let hil = bin_dir().join("hil");
    let controller = spawn_program(
        &python,
        &["examples/python/smdob.py"],
        &[
            ("HIL_RUN_ID", &id),
            ("HIL_SCENARIO", &scenario.to_string_lossy()),
            ("HIL_MODE", "lockstep"),
            ("HIL_BIN", &hil.to_string_lossy()),
        ],
    );
    let pid = controller.child.id();
    let output = run.wait_output(LONG);
    assert_success(&output, "the run with a controller started by hand");
    let controller = controller.wait_output(LONG);
    assert_success(&controller, "the controller started by hand");
    let stderr = text(&output.stderr);
    assert!(
        stderr.contains("waiting up to 60 s for a controller started by hand"),
        "{stderr}"
    );
    assert!(stderr.contains(&format!("HIL_RUN_ID={id}")), "{stderr}");
    let s = summary(dir.path());
    assert_eq!(s["cycles"], 2000);
    assert_eq!(s["recording"]["samples"], 2000);
    assert_eq!(s["controller"], "external");
    assert_eq!(s["processes"]["controller"], pid);
    assert_nothing_left(&id);
}

/// The README's skeleton (examples/python/skeleton.py, quoted there verbatim) runs in
/// the loop with the command the README gives, and tracks.
#[test]
fn the_readme_skeleton_controller_runs_in_the_loop() {
    let Some(python) = python() else { return };
    let _rt = realtime_lock();
    let file =
        std::fs::read_to_string(workspace_dir().join("examples/python/skeleton.py")).unwrap();
    let class = &file[file.find("class Skeleton").expect("class Skeleton")..];
    let readme = std::fs::read_to_string(workspace_dir().join("README.md")).unwrap();
    assert!(
        readme.contains(class.trim_end()),
        "the README's skeleton is not examples/python/skeleton.py"
    );
    assert!(
        class.lines().count() <= 20,
        "{} lines",
        class.lines().count()
    );
    let dir = TempDir::new("py-skeleton");
    let id = run_id("py-skeleton");
    let command = example(&python, "skeleton");
    let out = hil_run(
        &id,
        dir.path(),
        &[
            "--mode",
            "lockstep",
            "--duration",
            "5",
            "--controller-cmd",
            &command,
        ],
        &[],
    );
    assert_success(&out, "the skeleton");
    assert_nothing_left(&id);
    assert_processes_gone(dir.path());
    let s = summary(dir.path());
    assert_eq!(s["controller"], "skeleton.py");
    assert_eq!(s["recording"]["samples"], 5000);
    println!("{}", s["tracking"]);
    let rms = s["tracking"]["rms_e1_second_half"]
        .as_array()
        .expect("rms e1");
    for e in rms {
        let e = e.as_f64().unwrap();
        assert!(
            e.is_finite() && e < 0.3,
            "rms e1 {e} rad: it does not track"
        );
    }
}

/// Behind a shell that stays (no `exec`), the client's parent is the shell, not the
/// supervisor: it follows the supervisor among its ancestors instead of ending at once.
#[test]
fn a_python_controller_behind_a_shell_without_exec_serves_the_whole_run() {
    let Some(python) = python() else { return };
    let dir = TempDir::new("py-shell");
    let id = run_id("py-shell");
    let out_dir = dir.path().join("out");
    let command = format!(
        "sh -c '{}; echo wrapper done >&2'",
        example(&python, "smdob")
    );
    let out = hil_run(&id, &out_dir, &lockstep_with_controller_cmd(&command), &[]);
    assert_success(&out, "a Python controller behind a shell");
    assert_nothing_left(&id);
    assert_processes_gone(&out_dir);
    assert_eq!(summary(&out_dir)["cycles"], 1000);
    // The shell ran on after its controller, which had served to the end.
    let log = std::fs::read_to_string(out_dir.join("controller.log")).unwrap();
    assert!(log.contains("wrapper done"), "{log}");
}

/// `pip install ./python` builds the package from its pyproject; installed outside the
/// repository it imports from there and reads the contract of the build in `HIL_BIN`.
#[test]
fn the_python_package_installs_with_pip_and_imports_outside_the_repository() {
    let Some(python) = python() else { return };
    let dir = TempDir::new("py-pip");
    let site = dir.path().join("site");
    let installed = std::process::Command::new(&python)
        .args([
            "-m",
            "pip",
            "install",
            "--quiet",
            "--disable-pip-version-check",
        ])
        .args(["--no-deps", "--target"])
        .arg(&site)
        .arg(workspace_dir().join("python"))
        .output()
        .expect("run pip");
    assert!(
        installed.status.success(),
        "pip install ./python failed:\n{}",
        text(&installed.stderr)
    );
    let imported = std::process::Command::new(&python)
        .current_dir(dir.path())
        .env("PYTHONPATH", &site)
        .env("HIL_BIN", bin_dir().join("hil"))
        .env_remove("HIL_CONTRACT")
        .args([
            "-c",
            "import hil_client; print(hil_client.__file__); \
             print(hil_client.contract.load()['contract_version'])",
        ])
        .output()
        .expect("run python");
    assert!(
        imported.status.success(),
        "import hil_client: {}",
        text(&imported.stderr)
    );
    let stdout = text(&imported.stdout);
    let lines: Vec<&str> = stdout.lines().collect();
    assert!(
        lines[0].starts_with(&*site.to_string_lossy()),
        "imported from {}, not the installed copy",
        lines[0]
    );
    assert_eq!(lines[1], ipc_types::CONTRACT_VERSION.to_string());
}

/// A controller that joins the run's namespace but never says hello is named in the
/// start-up error, with its pid, instead of "did not come up" alone.
#[test]
fn a_controller_that_joins_without_a_hello_is_named_in_the_start_up_error() {
    let Some(python) = python() else { return };
    let dir = TempDir::new("py-no-hello");
    let script = dir.path().join("no_hello.py");
    std::fs::write(
        &script,
        "import sys, time\nsys.path.insert(0, 'python')\nimport hil_client\n\
         run = hil_client.connect()\ntime.sleep(30)\n",
    )
    .unwrap();
    let id = run_id("py-no-hello");
    let command = format!("{} {}", python.display(), script.display());
    let out = hil_run(
        &id,
        &dir.path().join("run"),
        &[
            "--mode",
            "lockstep",
            "--startup-timeout",
            "4",
            "--controller-cmd",
            &command,
        ],
        &[],
    );
    assert!(!out.status.success(), "a run without a hello succeeded");
    let stderr = text(&out.stderr);
    assert!(
        stderr.contains("node `controller` (pid ")
            && stderr.contains("joined the run, but no hello from it arrived"),
        "{stderr}"
    );
    assert_nothing_left(&id);
}
