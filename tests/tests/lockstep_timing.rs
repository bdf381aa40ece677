//! A lockstep run has no deadline, but its plant still judges every torque: the
//! summary's `timing` group carries the plant's counters and the loop's rate in
//! lockstep as in real time.

use hil_tests::*;

#[test]
fn a_lockstep_run_that_saturates_reports_its_saturated_cycles_and_rate() {
    let _rt = realtime_lock();
    let (scenario_dir, out) = (TempDir::new("low-limit"), TempDir::new("lockstep-sat"));
    // The two-link arm with actuators far too weak to hold it against gravity.
    let text = std::fs::read_to_string(scenario("two_link")).unwrap();
    let weak = text.replace("torque_limit = [200.0, 200.0]", "torque_limit = [5.0, 5.0]");
    assert_ne!(weak, text, "the scenario's torque limit line moved");
    let path = scenario_dir.path().join("weak_two_link.toml");
    std::fs::write(&path, weak).unwrap();
    let id = run_id("lockstep-sat");
    let s = run_summary(
        &[
            "--mode",
            "lockstep",
            "--duration",
            "0.5",
            "--scenario",
            &path.to_string_lossy(),
        ],
        out.path(),
        &id,
    );
    assert_eq!(s["mode"], "lockstep");
    assert_eq!(s["cycles"], 500);
    let t = &s["timing"];
    let saturated = t["saturated_cycles"].as_u64().expect("saturated_cycles");
    assert!(saturated > 0 && saturated <= 500, "{t}");
    assert_eq!(t["deadline_misses"], 0, "lockstep has no deadline");
    assert_eq!(
        (&t["future_torques"], &t["impossible_stamp_torques"]),
        (&0.into(), &0.into())
    );
    let rate = t["cycles_per_s"].as_f64().expect("cycles_per_s");
    assert!(rate.is_finite() && rate > 0.0, "{t}");
    // The same counts as the plant's own account.
    let plant = read_json(&out.path().join("plant_timing.json"));
    assert_eq!(plant["counters"]["saturated_cycles"], saturated);
    assert_eq!(plant["cycles_per_s"].as_f64(), Some(rate));
    assert_nothing_left(&id);
}
