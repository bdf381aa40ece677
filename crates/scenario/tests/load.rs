use scenario::{Scenario, ScenarioError};

fn paper(name: &str) -> String {
    std::fs::read_to_string(format!(
        "{}/../../scenarios/{name}.toml",
        env!("CARGO_MANIFEST_DIR")
    ))
    .unwrap()
}

fn error_of(text: &str) -> String {
    let err = Scenario::from_toml_str(text).expect_err("scenario should be rejected");
    let line = err.to_string();
    assert!(!line.contains('\n'), "error must be one line: {line:?}");
    line
}

#[test]
fn paper_scenarios_load() {
    let one = Scenario::from_toml_str(&paper("one_link")).unwrap();
    assert_eq!((one.dof(), one.cycles()), (1, 20_000));
    let two = Scenario::from_toml_str(&paper("two_link")).unwrap();
    assert_eq!((two.dof(), two.cycles()), (2, 40_000));
    // The observers' gain tables are kept for the controller's registry, by name.
    let sections: Vec<&str> = two.controller.sections().map(|(name, _)| name).collect();
    assert_eq!(sections, ["leso", "ndob", "smdob", "sto"]);
    let smdob = two.controller.section("smdob").unwrap();
    assert_eq!(smdob["l3"].as_float(), Some(17.0));
}

#[test]
fn unknown_key_is_named() {
    let text = paper("one_link").replace("k = 3.0", "k = 3.0\nkk = 1.0");
    let line = error_of(&text);
    assert!(
        line.contains("unknown field `kk`") && line.starts_with("line "),
        "{line}"
    );
}

#[test]
fn malformed_files_are_rejected_naming_the_key_or_type() {
    for (scenario, from, to, expected) in [
        (
            "two_link",
            "m1 = 8.0",
            "m1 = 8.0\nm3 = 1.0",
            "unknown field `m3`",
        ),
        (
            "one_link",
            "[controller]\n",
            "[controller]\nkp = 3.0\n",
            "`controller.kp` must be a table",
        ),
        (
            "one_link",
            "rate_hz = 1000.0",
            "rate_hz = \"fast\"",
            "invalid type",
        ),
    ] {
        let text = paper(scenario);
        assert!(text.contains(from), "{scenario} changed: no `{from}`");
        let line = error_of(&text.replace(from, to));
        assert!(line.contains(expected), "{from} -> {to}: {line}");
    }
}

#[test]
fn non_positive_values_name_the_field() {
    for (from, to, field) in [
        ("rate_hz = 1000.0", "rate_hz = 0.0", "run.rate_hz"),
        ("k = 3.0", "k = -3.0", "controller.law.k"),
        ("substeps = 1", "substeps = 0", "plant.substeps"),
        (
            "torque_limit = [50.0]",
            "torque_limit = [50.0, 1.0]",
            "plant.torque_limit",
        ),
        (
            "deadline_fraction = 1.0",
            "deadline_fraction = 1.5",
            "plant.safety.deadline_fraction",
        ),
    ] {
        let line = error_of(&paper("one_link").replace(from, to));
        assert!(
            line.contains(&format!("`{field}`")),
            "{from} -> {to}: {line}"
        );
    }
}

#[test]
fn file_errors_name_the_file() {
    let err = Scenario::load("/nonexistent/x.toml").unwrap_err();
    assert!(matches!(err, ScenarioError::Read { .. }));
    assert!(err.to_string().contains("/nonexistent/x.toml"));
    let dir = std::env::temp_dir().join(format!("scenario-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("bad.toml");
    std::fs::write(&path, "name = ").unwrap();
    let line = Scenario::load(&path).unwrap_err().to_string();
    assert!(line.starts_with(&path.display().to_string()), "{line}");
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn signal_derivatives_are_consistent() {
    let s = scenario::Signal {
        offset: 0.4,
        amplitude: 0.2,
        omega: 0.5,
        shape: scenario::Shape::Cos,
    };
    let (t, h) = (1.3, 1e-6);
    let d = s.derivatives(t);
    for i in 0..3 {
        let numeric = (s.derivatives(t + h)[i] - s.derivatives(t - h)[i]) / (2.0 * h);
        assert!(
            (numeric - d[i + 1]).abs() < 1e-6,
            "derivative {i}: {numeric} vs {}",
            d[i + 1]
        );
    }
}

/// A rate, a run length or a step count that would take hours or exhaust memory is
/// refused at load, naming the limit.
#[test]
fn absurd_sizes_are_refused_naming_the_limit() {
    for (from, to, expected) in [
        (
            "rate_hz = 1000.0",
            "rate_hz = 1e9",
            "above the limit of 100000 Hz",
        ),
        (
            "duration_s = 20.0",
            "duration_s = 1e7",
            "above the limit of 100000000 cycles",
        ),
        ("substeps = 1", "substeps = 10000000", "must be 1 to 1000"),
    ] {
        let text = paper("one_link");
        assert!(text.contains(from), "the scenario changed: no `{from}`");
        let line = error_of(&text.replace(from, to));
        assert!(line.contains(expected), "{to}: {line}");
    }
}
