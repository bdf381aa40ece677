//! Experiments with URDF models through the in-process runner: the paper's experiments
//! give the same numbers from the URDF files as from the hand-coded models, and on the
//! 7-joint arm with nominal masses 20 % off the SMDOB tracks far better than the same law
//! without it.

use monitor::RecordsKept;
use monitor::metrics::Metrics;
use runner::inprocess;
use scenario::Scenario;

fn scenario(name: &str) -> Scenario {
    Scenario::load(format!(
        "{}/../../scenarios/{name}.toml",
        env!("CARGO_MANIFEST_DIR")
    ))
    .unwrap_or_else(|e| panic!("{e}"))
}

/// Every per-joint number of the three metric groups, labelled.
fn numbers(m: &Metrics) -> Vec<(String, f64)> {
    let mut out = Vec::new();
    let mut push = |group: &str, v: &[f64]| {
        for (j, x) in v.iter().enumerate() {
            out.push((format!("{group}[{j}]"), *x));
        }
    };
    push("rms_e1", &m.tracking.rms_e1);
    push("rms_e1_second_half", &m.tracking.rms_e1_second_half);
    push("max_abs_e1_second_half", &m.tracking.max_abs_e1_second_half);
    push(
        "rms_dtilde_second_half",
        &m.estimation.rms_dtilde_second_half,
    );
    push("rms_u", &m.effort.rms_u);
    push("tv_u", &m.effort.tv_u);
    out
}

/// The paper scenarios with the plant (and, for the two-link, the nominal model) loaded
/// from robots/paper_*.urdf: every number of every controller within 1e-9 relative of the
/// hand-coded run. (Measured: at most ~1e-11; the models differ only in rounding.)
#[test]
fn paper_experiments_from_urdf_reproduce_the_hand_coded_numbers() {
    let mut worst = 0.0f64;
    for (hand, urdf) in [("one_link", "one_link_urdf"), ("two_link", "two_link_urdf")] {
        let (a, b) = (scenario(hand), scenario(urdf));
        for name in controller::registry::names() {
            let ma = inprocess::run(&a, name, RecordsKept::ForFigures)
                .unwrap()
                .metrics;
            let mb = inprocess::run(&b, name, RecordsKept::ForFigures)
                .unwrap()
                .metrics;
            let (na, nb) = (numbers(&ma), numbers(&mb));
            assert_eq!(na.len(), nb.len());
            for ((label, x), (_, y)) in na.iter().zip(&nb) {
                assert!(x.is_finite() && y.is_finite(), "{hand}/{name} {label}");
                let rel = (x - y).abs() / x.abs().max(1e-300);
                worst = worst.max(rel);
                assert!(
                    rel <= 1e-9,
                    "{hand}/{name} {label}: {x:e} vs {y:e} ({rel:e})"
                );
            }
        }
    }
    eprintln!("largest relative difference: {worst:.2e}");
}

/// scenarios/panda.toml: 7 joints, nominal masses and inertias 20 % off, a torque
/// disturbance on every joint. `smdob` and `smdob-implicit` must track at least 50x better
/// than `pd` (second-half RMS e1, every joint); the ratios reached are in the README's
/// seven-joint table.
#[test]
fn smdob_tracks_the_7_joint_arm_at_least_50x_better_than_pd() {
    let s = scenario("panda");
    assert_eq!(s.dof(), 7);
    assert!(
        controller::warnings(&s, "smdob").is_empty() && s.warnings().is_empty(),
        "the scenario's gains meet the paper's conditions: {:?} {:?}",
        controller::warnings(&s, "smdob"),
        s.warnings()
    );
    let pd = inprocess::run(&s, "pd", RecordsKept::ForFigures)
        .unwrap()
        .metrics;
    for name in ["smdob", "smdob-implicit"] {
        let m = inprocess::run(&s, name, RecordsKept::ForFigures)
            .unwrap()
            .metrics;
        let ratios: Vec<f64> = (0..7)
            .map(|j| pd.tracking.rms_e1_second_half[j] / m.tracking.rms_e1_second_half[j])
            .collect();
        eprintln!("{name}: pd / {name} rms e1 per joint {ratios:.0?}");
        for (j, r) in ratios.iter().enumerate() {
            assert!(
                *r >= 50.0,
                "{name} joint {}: only {r:.1}x better than pd",
                j + 1
            );
        }
    }
}
