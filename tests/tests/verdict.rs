//! The run's verdict comes from the plant's truth and the scenario, never from the
//! controller under test (docs/ARCHITECTURE.md, sections 2 and 9): a controller that
//! lies in its telemetry runs through the real processes in lockstep, and the summary is
//! checked against figures this test computes itself from the recorded truth.

use hil_tests::*;
use serde_json::Value;
use std::time::Duration;

const LONG: Duration = Duration::from_secs(120);

/// The CSV export of a run's recording: its header and its rows of numbers.
struct Table {
    head: Vec<String>,
    rows: Vec<Vec<f64>>,
}

impl Table {
    fn export(dir: &std::path::Path) -> Table {
        let csv = dir.join("run.csv");
        let rec = dir.join("recording-0.bin");
        let out = hil(
            &[
                "export",
                &rec.to_string_lossy(),
                "--format",
                "csv",
                "--out",
                &csv.to_string_lossy(),
            ],
            LONG,
        );
        assert_success(&out, "hil export --format csv");
        let text = std::fs::read_to_string(&csv).unwrap();
        let mut lines = text.lines();
        let head = lines
            .next()
            .unwrap()
            .split(',')
            .map(str::to_string)
            .collect();
        let rows = lines
            .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
            .collect();
        Table { head, rows }
    }

    fn column(&self, name: &str) -> Vec<f64> {
        let at = self
            .head
            .iter()
            .position(|h| h == name)
            .unwrap_or_else(|| panic!("no column {name}"));
        self.rows.iter().map(|r| r[at]).collect()
    }
}

fn number(v: &Value) -> f64 {
    v.as_f64().unwrap_or_else(|| panic!("not a number: {v}"))
}

fn rms(values: impl Iterator<Item = f64>) -> f64 {
    let (mut sum, mut n) = (0.0, 0u32);
    for v in values {
        sum += v * v;
        n += 1;
    }
    (sum / f64::from(n)).sqrt()
}

fn assert_close(what: &str, summary: f64, ours: f64) {
    assert!(
        (summary - ours).abs() <= 1e-9 * ours.abs(),
        "{what}: the summary says {summary}, the truth is {ours}"
    );
}

/// `lying-controller` commands `u = 1e300` (the plant saturates it at 50 N m), claims
/// `e1 = 0` and an `f0 + B0 u` that zeroes its dtilde. The summary's tracking,
/// estimation and effort are what the recorded plant state, the scenario's reference
/// and nominal model give; the claims appear only in `controller_claims`.
#[test]
fn a_controller_lying_in_its_telemetry_is_judged_by_the_plants_truth() {
    let _rt = realtime_lock();
    let dir = TempDir::new("verdict-liar");
    let id = run_id("verdict-liar");
    let path = scenario("one_link");
    let liar = bin_dir().join("lying-controller");
    let s = run_summary(
        &[
            "--scenario",
            &path.to_string_lossy(),
            "--mode",
            "lockstep",
            "--duration",
            "2",
            "--controller-cmd",
            &liar.to_string_lossy(),
        ],
        dir.path(),
        &id,
    );
    assert_nothing_left(&id);
    assert_processes_gone(dir.path());
    assert_eq!(s["cycles"], 2000);
    assert_eq!(s["recording"]["samples"], 2000);

    // The scenario as this test reads it (scenarios/one_link.toml): qd = a cos(w t) + c,
    // nominal f0 = -g sin q - b dq, B0 u = u / g0.
    let text = std::fs::read_to_string(&path).unwrap();
    let file: toml::Table = text.parse().unwrap();
    let reference = &file["controller"]["reference"][0];
    assert_eq!(reference["shape"].as_str(), Some("cos"));
    let param = |t: &toml::Value, key: &str| t.get(key).and_then(toml::Value::as_float);
    let (a, w, c) = (
        param(reference, "amplitude").unwrap(),
        param(reference, "omega").unwrap(),
        param(reference, "offset").unwrap_or(0.0),
    );
    let nominal = &file["controller"]["nominal"];
    assert_eq!(nominal["kind"].as_str(), Some("pendulum"));
    let (g, b, g0) = (
        param(nominal, "gravity_accel").unwrap(),
        param(nominal, "damping").unwrap(),
        param(nominal, "g0").unwrap(),
    );

    let table = Table::export(dir.path());
    let (t, q, dq) = (
        table.column("t [s]"),
        table.column("q_1 [rad]"),
        table.column("dq_1 [rad/s]"),
    );
    let (u, qdd, dhat) = (
        table.column("u_1 [N m]"),
        table.column("qdd_true_1 [rad/s^2]"),
        table.column("dhat_1 [rad/s^2]"),
    );
    assert_eq!(t.len(), 2000);
    let e1: Vec<f64> = (0..t.len())
        .map(|k| c + a * (w * t[k]).cos() - q[k])
        .collect();
    let dtilde: Vec<f64> = (0..t.len())
        .map(|k| qdd[k] - (-g * q[k].sin() - b * dq[k] + u[k] / g0) - dhat[k])
        .collect();
    let second_half = |v: &[f64]| -> Vec<f64> {
        (0..t.len())
            .filter(|&k| t[k] >= 1.0)
            .map(|k| v[k])
            .collect()
    };
    let true_rms_e1 = rms(second_half(&e1).into_iter());
    let true_rms_dtilde = rms(second_half(&dtilde).into_iter());
    let true_max_e1 = second_half(&e1).iter().fold(0.0f64, |m, x| m.max(x.abs()));

    assert_close(
        "rms e1, 2nd half",
        number(&s["tracking"]["rms_e1_second_half"][0]),
        true_rms_e1,
    );
    assert_close(
        "rms e1",
        number(&s["tracking"]["rms_e1"][0]),
        rms(e1.iter().copied()),
    );
    assert_eq!(
        number(&s["tracking"]["max_abs_e1_second_half"][0]),
        true_max_e1
    );
    assert_close(
        "rms dtilde, 2nd half",
        number(&s["estimation"]["rms_dtilde_second_half"][0]),
        true_rms_dtilde,
    );
    assert_close(
        "rms u",
        number(&s["effort"]["rms_u"][0]),
        rms(u.iter().copied()),
    );
    assert!(
        u.iter().all(|&x| x == 50.0),
        "the plant saturated every torque"
    );

    // Far from what the controller claims, which the summary reports apart.
    let claims = &s["controller_claims"];
    assert_eq!(claims["cycles"], 2000);
    assert_eq!(number(&claims["rms_e1_second_half"][0]), 0.0);
    let claimed_dtilde = number(&claims["rms_dtilde_second_half"][0]);
    assert!(
        claimed_dtilde <= 1e-9 * true_rms_dtilde,
        "the liar's dtilde {claimed_dtilde} against the true {true_rms_dtilde}"
    );
    assert!(
        true_rms_e1 > 1.0 && true_rms_dtilde > 1.0,
        "the saturated pendulum spins off: rms e1 {true_rms_e1}, rms dtilde {true_rms_dtilde}"
    );
    let max_e1 = e1.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    assert_eq!(number(&claims["max_abs_e1_error"][0]), max_e1);
    assert!(number(&claims["max_abs_nominal_acc_error"][0]) > 1.0);

    // The summary is the recording's: `hil report` rewrites it byte for byte.
    let live = std::fs::read_to_string(dir.path().join("summary.json")).unwrap();
    let report = hil(&["report", &dir.path().to_string_lossy()], LONG);
    assert_success(&report, "hil report");
    let rebuilt = std::fs::read_to_string(dir.path().join("summary.json")).unwrap();
    assert_eq!(live, rebuilt);
}
