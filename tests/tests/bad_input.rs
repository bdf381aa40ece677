//! A user's mistake gets one clear line naming the cause and a non-zero exit; nothing
//! is left running.

use hil_tests::*;
use std::time::Duration;

const SHORT: Duration = Duration::from_secs(60);

/// Runs `binary args`, expects failure, returns its single stderr line.
fn fails_with_one_line(binary: &str, args: &[&str]) -> String {
    let out = spawn(binary, args).wait_output(SHORT);
    let stderr = text(&out.stderr);
    assert!(
        !out.status.success(),
        "{binary} {args:?} should fail; stderr: {stderr}"
    );
    let lines: Vec<&str> = stderr.lines().filter(|l| !l.trim().is_empty()).collect();
    assert_eq!(
        lines.len(),
        1,
        "{binary} {args:?}: expected one error line, got:\n{stderr}"
    );
    assert!(
        !stderr.contains("panicked") && !stderr.contains("RUST_BACKTRACE"),
        "panic: {stderr}"
    );
    lines[0].to_string()
}

#[test]
fn bad_command_lines_are_refused_before_anything_starts() {
    let dir = TempDir::new("bad");
    let out = dir.path().to_string_lossy().into_owned();
    let id = run_id("bad");
    let cases: &[(&[&str], &str)] = &[
        (&["--controller", "lqr"], "unknown controller `lqr`"),
        (
            &["--scenario", "scenarios/nope.toml"],
            "cannot read scenario scenarios/nope.toml",
        ),
        (&["--rate", "0"], "`run.rate_hz`"),
        (&["--duration=-1"], "`run.duration_s`"),
        (
            &["--out", "/proc/no-such-dir/out"],
            "cannot create output directory /proc/no-such-dir/out",
        ),
        (&["--run-id", "a/b"], "run id `a/b`"),
        (&["--fault", "kill:robot@1"], "unknown process `robot`"),
        (&["--fault", "explode:plant@1"], "unknown fault `explode`"),
        (&["--fault", "stop:controller@1"], "stop needs a duration"),
        (
            &["--duration", "5", "--fault", "kill:controller@7"],
            "beyond the run's duration",
        ),
        (
            &["--wait", "sometimes"],
            "unknown wait strategy `sometimes`",
        ),
        // A link timing that is no duration (it used to panic in the supervisor).
        (
            &[
                "--role",
                "plant",
                "--listen",
                "tcp/127.0.0.1:7447",
                "--peer-timeout=-1",
            ],
            "--peer-timeout -1",
        ),
        (
            &[
                "--role",
                "plant",
                "--listen",
                "tcp/127.0.0.1:7447",
                "--peer-silence",
                "NaN",
            ],
            "--peer-silence NaN",
        ),
    ];
    for (extra, expected) in cases {
        let mut args = vec!["run"];
        args.extend_from_slice(extra);
        for (flag, value) in [("--run-id", id.as_str()), ("--out", out.as_str())] {
            if !extra.contains(&flag) {
                args.extend([flag, value]);
            }
        }
        let line = fails_with_one_line("hil", &args);
        assert!(
            line.contains(expected),
            "{extra:?}: expected `{expected}` in: {line}"
        );
    }
    assert!(
        processes_mentioning(&id).is_empty(),
        "something was started"
    );
}

#[test]
fn invalid_scenario_files_name_the_field_or_line() {
    let dir = TempDir::new("scen");
    let base = std::fs::read_to_string(scenario("one_link")).unwrap();
    for (name, (from, to), expected) in [
        (
            "unknown_key.toml",
            ("k = 3.0", "k = 3.0\nkp = 2.0"),
            "unknown field `kp`",
        ),
        ("missing.toml", ("l3 = 8.0", ""), "missing field `l3`"),
        (
            "negative_gain.toml",
            ("l1 = 5.0", "l1 = -5.0"),
            "`controller.smdob.l1`",
        ),
        (
            "syntax.toml",
            ("[controller.law]", "[controller.law"),
            "line ",
        ),
    ] {
        let path = dir.path().join(name);
        assert!(base.contains(from), "{name}: the scenario changed");
        std::fs::write(&path, base.replace(from, to)).unwrap();
        let path = path.to_string_lossy().into_owned();
        let line = fails_with_one_line(
            "hil",
            &[
                "run",
                "--mode",
                "offline",
                "--scenario",
                &path,
                "--out",
                &dir.path().to_string_lossy(),
            ],
        );
        assert!(
            line.contains(expected) && line.contains(name),
            "{name}: {line}"
        );
        // The process binaries validate the same way; a controller's gains are the
        // controller's (its registry entry checks them), the rest every process's.
        let binary = if name.contains("gain") || name.starts_with("missing") {
            "controller"
        } else {
            "plant"
        };
        let line = fails_with_one_line(binary, &["--scenario", &path, "--run-id", &run_id("scen")]);
        assert!(
            line.starts_with(&format!("{binary}: error:")) && line.contains(expected),
            "{name}: {line}"
        );
    }
}

#[test]
fn a_missing_peer_is_a_clear_error_not_a_hang() {
    let _rt = realtime_lock();
    let s = scenario("one_link").to_string_lossy().into_owned();
    let id = run_id("lonely");
    let common = [
        "--scenario",
        s.as_str(),
        "--run-id",
        id.as_str(),
        "--startup-timeout",
        "1",
    ];
    let line = fails_with_one_line("plant", &common);
    assert!(line.contains("waiting for the controller"), "{line}");
    let line = fails_with_one_line("controller", &common);
    assert!(line.contains("no state from a plant"), "{line}");
    let dir = TempDir::new("lonely");
    let out = dir.path().to_string_lossy().into_owned();
    let line = fails_with_one_line("monitor", &[&common[..], &["--out", &out]].concat());
    assert!(line.contains("no data from a plant"), "{line}");
    assert!(processes_mentioning(&id).is_empty());
    assert!(shared_memory_of(&id).is_empty() || runtime::namespace::remove_run_files(&id).is_ok());
}

#[test]
fn a_second_run_with_the_id_of_a_live_run_is_refused() {
    let _rt = realtime_lock();
    let id = run_id("live");
    let (first, second) = (TempDir::new("live1"), TempDir::new("live2"));
    let running = spawn_tolerant_run(&id, first.path(), "4");
    wait_for_plant(&id);
    let out2 = second.path().to_string_lossy().into_owned();
    let line = fails_with_one_line(
        "hil",
        &["run", "--duration", "1", "--run-id", &id, "--out", &out2],
    );
    assert!(
        line.contains(&format!("run id `{id}` is in use by live processes")),
        "{line}"
    );
    // The live run was not disturbed.
    let out = running.wait_output(SHORT);
    assert_success(&out, "the first run");
    assert_eq!(
        read_json(&first.path().join("summary.json"))["recording"]["samples"],
        4000
    );
}
