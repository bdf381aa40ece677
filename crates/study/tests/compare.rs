//! `hil compare` on the paper scenarios: the acceptance criteria of the implicit
//! SMDOB, the exact shape of `compare.json`, and the command end to end.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use study::{self as compare, ControllerMetrics, METRIC_KEYS, Options, Plan};

fn scenario_path(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../scenarios")
        .join(format!("{name}.toml"))
}

fn scenarios_arg() -> String {
    format!(
        "{},{}",
        scenario_path("one_link").display(),
        scenario_path("two_link").display()
    )
}

/// A fresh directory under the system temp dir, removed when dropped.
struct TempDir(PathBuf);

impl TempDir {
    fn new(test: &str) -> TempDir {
        let dir = std::env::temp_dir().join(format!("hil-compare-{test}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        TempDir(dir)
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// Explicit and implicit SMDOB at 1 kHz on a paper scenario (its full duration).
fn smdob_pair(name: &str) -> (ControllerMetrics, ControllerMetrics) {
    let s = compare::load_scenario(&scenario_path(name), false).unwrap();
    let plan = Plan::new(
        &[compare::TABLE_RATE_HZ],
        &["smdob".to_string(), "smdob-implicit".to_string()],
    );
    let (result, _) = compare::run_scenario(&s, &plan, &[]).unwrap();
    let get = |c| result.metrics(compare::TABLE_RATE_HZ, c).unwrap().clone();
    (get("smdob"), get("smdob-implicit"))
}

/// The discretisation study's claims, per scenario: the implicit sign cuts each metric
/// by at least `factor` against the explicit one, on every joint.
#[test]
fn implicit_smdob_beats_the_explicit_one_where_the_study_says() {
    type Metric = fn(&ControllerMetrics) -> &Vec<f64>;
    let (tv_u, dtilde, e1): (Metric, Metric, Metric) = (
        |m| &m.tv_u,
        |m| &m.rms_dtilde_second_half,
        |m| &m.rms_e1_second_half,
    );
    let claims = [
        ("two_link", "tv u", tv_u, 5.0),
        ("one_link", "rms dtilde", dtilde, 10.0),
        ("two_link", "rms dtilde", dtilde, 10.0),
        ("one_link", "rms e1 (no worse)", e1, 1.0),
        ("two_link", "rms e1 (no worse)", e1, 1.0),
    ];
    for (name, what, metric, factor) in claims {
        let (explicit, implicit) = smdob_pair(name);
        let (e, i) = (metric(&explicit), metric(&implicit));
        assert_eq!(i.len(), if name == "one_link" { 1 } else { 2 });
        for j in 0..i.len() {
            assert!(
                i[j] * factor <= e[j],
                "{name} joint {}: {what}: smdob {} vs smdob-implicit {}",
                j + 1,
                e[j],
                i[j]
            );
        }
    }
}

fn keys(v: &serde_json::Value) -> BTreeSet<String> {
    v.as_object()
        .unwrap_or_else(|| panic!("not an object: {v}"))
        .keys()
        .cloned()
        .collect()
}

fn set(items: &[&str]) -> BTreeSet<String> {
    items.iter().map(|s| s.to_string()).collect()
}

#[test]
fn compare_json_has_every_rate_scenario_controller_and_metric() {
    let dir = TempDir::new("shape");
    let opts = Options::parse(
        dir.0.clone(),
        &scenarios_arg(),
        compare::DEFAULT_RATES,
        &compare::default_controllers(),
        false,
    )
    .unwrap();
    let written = compare::execute(&opts).unwrap();
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&written.json).unwrap()).unwrap();

    assert_eq!(keys(&json), set(&["rates"]));
    let rates = &json["rates"];
    assert_eq!(keys(rates), set(&["250", "500", "1000", "2000"]));
    let all = set(&["pd", "smdob", "smdob-implicit", "leso", "sto", "ndob"]);
    let sweep = set(&["smdob", "smdob-implicit"]);
    for rate in ["250", "500", "1000", "2000"] {
        assert_eq!(keys(&rates[rate]), set(&["one_link", "two_link"]), "{rate}");
        for (scenario, dof) in [("one_link", 1), ("two_link", 2)] {
            let controllers = &rates[rate][scenario];
            let expected = if rate == "1000" { &all } else { &sweep };
            assert_eq!(&keys(controllers), expected, "{rate}/{scenario}");
            for c in expected {
                let metrics = &controllers[c.as_str()];
                assert_eq!(keys(metrics), set(&METRIC_KEYS), "{rate}/{scenario}/{c}");
                for m in METRIC_KEYS {
                    let values = metrics[m]
                        .as_array()
                        .unwrap_or_else(|| panic!("{rate}/{scenario}/{c}/{m} is not an array"));
                    assert_eq!(values.len(), dof, "{rate}/{scenario}/{c}/{m}");
                    for v in values {
                        let x = v
                            .as_f64()
                            .unwrap_or_else(|| panic!("{rate}/{scenario}/{c}/{m}: {v}"));
                        assert!(x.is_finite(), "{rate}/{scenario}/{c}/{m}: {x}");
                    }
                }
            }
        }
    }
}

#[test]
fn quick_compare_writes_json_markdown_and_figures() {
    let dir = TempDir::new("quick");
    let opts = Options::parse(
        dir.0.join("nested/out"),
        &scenarios_arg(),
        "250,1000",
        &compare::default_controllers(),
        true,
    )
    .unwrap();
    let written = compare::execute(&opts).unwrap();
    let out = &written.out;
    let names: BTreeSet<String> = std::fs::read_dir(out)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert_eq!(
        names,
        set(&[
            "compare.json",
            "compare.md",
            "overlay_one_link.png",
            "overlay_two_link.png"
        ])
    );
    for png in ["overlay_one_link.png", "overlay_two_link.png"] {
        let bytes = std::fs::read(out.join(png)).unwrap();
        assert!(
            bytes.starts_with(b"\x89PNG\r\n\x1a\n"),
            "{png} is not a PNG"
        );
        assert!(bytes.len() > 10_000, "{png} is nearly empty");
    }

    // Quick mode really runs 10 s, and the numbers are the offline runner's.
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("compare.json")).unwrap()).unwrap();
    let mut s = compare::load_scenario(&scenario_path("two_link"), false).unwrap();
    s.run.duration_s = compare::QUICK_DURATION_S;
    let reference = ControllerMetrics::of_run(
        &runner::inprocess::run(&s, "sto", monitor::RecordsKept::All).unwrap(),
        &s,
    );
    let in_memory = written
        .comparison
        .scenarios
        .iter()
        .find(|sc| sc.name == "two_link")
        .and_then(|sc| sc.metrics(compare::TABLE_RATE_HZ, "sto"))
        .unwrap();
    assert_eq!(in_memory, &reference, "bit for bit");
    // serde_json's default float parser may be off by an ulp, so the file is checked to 1e-15.
    let from_file: ControllerMetrics =
        serde_json::from_value(json["rates"]["1000"]["two_link"]["sto"].clone()).unwrap();
    for m in METRIC_KEYS {
        let (a, b) = (from_file.get(m).unwrap(), reference.get(m).unwrap());
        assert_eq!(a.len(), b.len(), "{m}");
        for (x, y) in a.iter().zip(b) {
            assert!(
                (x - y).abs() <= 1e-15 * y.abs(),
                "{m}: {x} in the file, {y} offline"
            );
        }
    }
    // The sweep really changes the rate.
    assert_ne!(
        json["rates"]["250"]["one_link"]["smdob"]["rms_e1_second_half"],
        json["rates"]["1000"]["one_link"]["smdob"]["rms_e1_second_half"]
    );

    let md = std::fs::read_to_string(out.join("compare.md")).unwrap();
    for needle in [
        "### one_link at 1000 Hz (10 s",
        "### two_link at 1000 Hz (10 s",
        "| `smdob-implicit` |",
        "| two_link | `smdob` | 250 |",
        "| one_link | 1000 |",
        "the SMDOB in [26]",
        "bit-identical",
        "overlay_two_link.png",
    ] {
        assert!(md.contains(needle), "compare.md lacks `{needle}`:\n{md}");
    }
}

#[test]
fn unwritable_out_and_missing_scenario_are_one_line_errors() {
    let dir = TempDir::new("errors");
    std::fs::create_dir_all(&dir.0).unwrap();
    let file = dir.0.join("a-file");
    std::fs::write(&file, b"").unwrap();
    // A directory below a regular file cannot be created, not even by root.
    let opts = Options::parse(file.join("out"), &scenarios_arg(), "1000", "smdob", true).unwrap();
    let e = format!("{:#}", compare::execute(&opts).unwrap_err());
    assert!(e.contains("cannot create output directory"), "{e}");
    assert!(!e.contains('\n'), "{e}");

    let opts = Options::parse(
        dir.0.join("out"),
        "no/such/scenario.toml",
        "1000",
        "smdob",
        true,
    )
    .unwrap();
    let e = format!("{:#}", compare::execute(&opts).unwrap_err());
    assert!(e.contains("no/such/scenario.toml"), "{e}");
    assert!(
        !dir.0.join("out").exists(),
        "nothing is written before the inputs check out"
    );

    for (rates, controllers, needle) in [
        ("250,fast", "smdob", "bad rate `fast`"),
        ("0", "smdob", "bad rate `0`"),
        ("1000", "smdob,lqr", "unknown controller `lqr`"),
    ] {
        let e = Options::parse(dir.0.clone(), &scenarios_arg(), rates, controllers, true)
            .unwrap_err()
            .to_string();
        assert!(e.contains(needle), "{e}");
        assert!(!e.contains('\n'), "{e}");
    }
}
