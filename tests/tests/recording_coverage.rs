//! How much of a run its recording covers, said wherever the run's results are read: a
//! replay of a recording cut short fails `--expect-identical` unless the user accepts
//! it, and a run whose recording stopped (its disk full) counts the cycles it did not
//! record in its last line, `summary.json` and `hil report`. The full disk is a write
//! limit injected into the monitor's recording (`HIL_RECORDING_WRITE_LIMIT`), so these
//! run without root; tests/tests/full_disk.rs fills a real one.

use hil_tests::*;
use std::path::Path;
use std::time::Duration;

const LONG: Duration = Duration::from_secs(120);

fn s(p: &Path) -> String {
    p.to_string_lossy().into_owned()
}

/// Regression: `hil replay --expect-identical` of a recording cut in half passed with
/// status 0, saying nothing of the half that was not there.
#[test]
fn a_replay_of_a_truncated_recording_says_what_it_covers_and_fails_unless_allowed() {
    let dir = TempDir::new("replay-cut");
    let id = run_id("replay-cut");
    let args = run_args(&id, dir.path(), "2", &["--mode", "lockstep"]);
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    assert_success(&hil(&args, LONG), "hil run --mode lockstep");
    assert_nothing_left(&id);
    let segment = dir.path().join("recording-0.bin");
    let file = std::fs::OpenOptions::new()
        .write(true)
        .open(&segment)
        .unwrap();
    let len = file.metadata().unwrap().len();
    file.set_len(len / 2).unwrap();
    drop(file);
    // Beside its run (the plant's report counts the cycles), and alone (the scenario's
    // rate x duration does).
    let alone = TempDir::new("replay-cut-alone");
    let copy = alone.path().join("cut.bin");
    std::fs::copy(&segment, &copy).unwrap();
    for rec in [s(&segment), s(&copy)] {
        let strict = hil(&["replay", &rec, "--expect-identical", "--json"], LONG);
        assert_eq!(
            strict.status.code(),
            Some(1),
            "{rec}: {}",
            text(&strict.stderr)
        );
        let report: serde_json::Value = serde_json::from_slice(&strict.stdout).unwrap();
        assert_eq!(report["run_cycles"], 2000, "{report}");
        let recorded = report["recorded_cycles"].as_u64().unwrap();
        assert!((500..1500).contains(&recorded), "{report}");
        // What was there replayed identically: the failure is the coverage alone.
        assert!(report["first_difference"].is_null(), "{report}");
        let err = text(&strict.stderr);
        let covers = format!("covers {recorded} of the run's 2000 cycles");
        let last = err.lines().last().unwrap_or_default();
        assert!(last.contains(&covers), "the last line says so: {err}");

        let plain = hil(&["replay", &rec, "--expect-identical"], LONG);
        let line = text(&plain.stdout);
        let recorded_of = format!("{recorded} of the run's 2000 cycles recorded");
        assert!(line.contains(&recorded_of), "{line}");

        let allowed = hil(
            &["replay", &rec, "--expect-identical", "--allow-truncated"],
            LONG,
        );
        assert_success(&allowed, "hil replay --allow-truncated");
    }
    // A whole recording passes as before.
    let whole = TempDir::new("replay-whole");
    let id = run_id("replay-whole");
    let args = run_args(&id, whole.path(), "1", &["--mode", "lockstep"]);
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    assert_success(&hil(&args, LONG), "hil run --mode lockstep");
    assert_nothing_left(&id);
    let rec = s(&whole.path().join("recording-0.bin"));
    assert_success(
        &hil(&["replay", &rec, "--expect-identical"], LONG),
        "hil replay of a whole recording",
    );
}

/// Regression: after the recording's disk filled, the run's summary and `hil report`
/// said `0 lost`: the cycles the run had were taken from what the recording held.
#[test]
fn a_recording_that_stops_early_reports_its_shortfall_in_the_summary_and_the_report() {
    let dir = TempDir::new("write-limit");
    let id = run_id("write-limit");
    let args = run_args(&id, dir.path(), "3", &["--mode", "lockstep"]);
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    // About a fifth of the run's recording.
    let limit = [("HIL_RECORDING_WRITE_LIMIT", "200000")];
    let output = spawn_with_env("hil", &args, &limit).wait_output(LONG);
    assert_nothing_left(&id);
    let stderr = text(&output.stderr);
    assert!(
        !output.status.success(),
        "a stopped recording went unnoticed: {stderr}"
    );
    assert!(!stderr.contains("panicked"), "{stderr}");
    assert!(
        stderr.contains("No space left on device"),
        "the cause is named: {stderr}"
    );

    let recorded = monitor::read_recording_status(dir.path().join("recording-0.bin"))
        .unwrap()
        .cycles()
        .len() as u64;
    assert!(
        (100..2000).contains(&recorded),
        "{recorded} cycles recorded"
    );
    let missing = 3000 - recorded;
    let shortfall = format!("{recorded} of 3000 cycles ({missing} not recorded)");
    assert!(stderr.contains(&shortfall), "{shortfall}: {stderr}");

    let check = |summary: &serde_json::Value| {
        let r = &summary["recording"];
        assert_eq!(summary["cycles"], 3000, "{summary}");
        assert_eq!(r["expected"], 3000, "{r}");
        assert_eq!(r["samples"], recorded, "{r}");
        assert_eq!(r["unrecorded"], missing, "{r}");
        assert!(r["lost"].as_u64().unwrap() >= missing, "{r}");
        let why = r["writer_error"].as_str().unwrap_or_default();
        assert!(why.contains("No space left on device"), "{r}");
    };
    let summary_path = dir.path().join("summary.json");
    check(&read_json(&summary_path));
    std::fs::remove_file(&summary_path).unwrap();
    let report = hil(&["report", &s(dir.path())], LONG);
    assert_success(&report, "hil report");
    let line = text(&report.stdout);
    let counts = format!("{recorded} of 3000 cycles recorded, {missing} unrecorded");
    assert!(line.contains(&counts), "{counts}: {line}");
    let r = read_json(&summary_path);
    assert_eq!(r["recording"]["expected"], 3000, "{r}");
    assert_eq!(r["recording"]["unrecorded"], missing, "{r}");
}

/// A write limit that is not a number is refused in one line naming it.
#[test]
fn a_write_limit_that_is_not_a_number_is_named() {
    let dir = TempDir::new("write-limit-bad");
    let id = run_id("write-limit-bad");
    let args = run_args(&id, dir.path(), "1", &["--mode", "lockstep"]);
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    let limit = [("HIL_RECORDING_WRITE_LIMIT", "lots")];
    let output = spawn_with_env("hil", &args, &limit).wait_output(LONG);
    assert_nothing_left(&id);
    let stderr = text(&output.stderr);
    assert!(!output.status.success(), "{stderr}");
    assert!(
        stderr.contains("HIL_RECORDING_WRITE_LIMIT=lots"),
        "{stderr}"
    );
}
