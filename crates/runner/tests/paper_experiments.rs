//! The paper's experiments (Sec. 4, Figures 1-4) through the in-process runner: the
//! SMDOB must beat the same law without it by two orders of magnitude, and its
//! estimate must converge.

use monitor::RecordsKept;
use runner::inprocess;
use scenario::Scenario;

fn paper(name: &str) -> Scenario {
    Scenario::load(format!(
        "{}/../../scenarios/{name}.toml",
        env!("CARGO_MANIFEST_DIR")
    ))
    .expect("paper scenario")
}

/// RMS of dtilde for joint `j` over records with `from <= t < to`.
fn rms_dtilde(run: &inprocess::InProcessRun, j: usize, from: f64, to: f64) -> f64 {
    let values: Vec<f64> = run
        .records
        .iter()
        .filter(|r| r.t >= from && r.t < to)
        .map(|r| r.dtilde()[j])
        .collect();
    (values.iter().map(|v| v * v).sum::<f64>() / values.len() as f64).sqrt()
}

#[test]
fn smdob_tracks_at_least_100x_better_than_pd_on_every_joint_of_both_scenarios() {
    for name in ["one_link", "two_link"] {
        let scenario = paper(name);
        let smdob = inprocess::run(&scenario, "smdob", RecordsKept::ForFigures).unwrap();
        let pd = inprocess::run(&scenario, "pd", RecordsKept::ForFigures).unwrap();
        for j in 0..scenario.dof() {
            let (s, p) = (
                smdob.metrics.tracking.rms_e1_second_half[j],
                pd.metrics.tracking.rms_e1_second_half[j],
            );
            assert!(s.is_finite() && p.is_finite());
            assert!(
                p / s >= 100.0,
                "{name} joint {j}: smdob {s:.3e} vs pd {p:.3e}: only {:.0}x",
                p / s
            );
        }
    }
}

/// dtilde's second-half RMS must be far below its RMS over the first second (the
/// README's "The discretisation matters"). At 1 kHz the paper's SMDOB discretised
/// explicitly (`smdob`) decays only to a chattering band (sign term times the sample
/// period, amplified by the slow `l1` loop); the implicit discretisation of the same
/// observer converges far below it (the README has the numbers). So: `smdob` must
/// decay, `smdob-implicit` must converge at least 10x.
#[test]
fn dtilde_decays_for_smdob_and_converges_far_below_for_its_implicit_form() {
    for name in ["one_link", "two_link"] {
        let scenario = paper(name);
        let duration = scenario.run.duration_s;
        for (controller, factor) in [("smdob", 1.0), ("smdob-implicit", 10.0)] {
            let run = inprocess::run(&scenario, controller, RecordsKept::All).unwrap();
            for j in 0..scenario.dof() {
                let first_second = rms_dtilde(&run, j, 0.0, 1.0);
                let second_half = run.metrics.estimation.rms_dtilde_second_half[j];
                assert!(
                    (second_half - rms_dtilde(&run, j, duration / 2.0, duration + 1.0)).abs()
                        < 1e-12
                );
                assert!(
                    second_half * factor < first_second,
                    "{name} {controller} joint {j}: dtilde second half {second_half:.3e} vs first second {first_second:.3e} (need {factor}x)"
                );
            }
        }
    }
}

#[test]
fn pd_baseline_leaves_the_uncertainty_uncompensated() {
    // Figures 2 and 4: without the estimate, dtilde is the whole lumped uncertainty and
    // the error settles far from zero.
    let scenario = paper("two_link");
    let run = inprocess::run(&scenario, "pd", RecordsKept::All).unwrap();
    assert!(run.records.iter().all(|r| r.dhat.iter().all(|&d| d == 0.0)));
    assert!(
        run.metrics
            .tracking
            .rms_e1_second_half
            .iter()
            .all(|&e| e > 0.1)
    );
}

#[test]
fn in_process_runs_are_deterministic() {
    let scenario = paper("two_link");
    let a = inprocess::run(&scenario, "smdob", RecordsKept::All).unwrap();
    let b = inprocess::run(&scenario, "smdob", RecordsKept::All).unwrap();
    // Every value but the stamps, which are the clock's.
    let unstamped = |records: &[monitor::CycleRecord]| -> Vec<monitor::CycleRecord> {
        records
            .iter()
            .map(|r| monitor::CycleRecord {
                stamps: Default::default(),
                ..*r
            })
            .collect()
    };
    assert_eq!(unstamped(&a.records), unstamped(&b.records));
    assert_eq!(format!("{:?}", a.metrics), format!("{:?}", b.metrics));
}
