//! Every observer of the registry against the same known plant (the paper's one-link
//! nominal model as exact truth, 1 kHz, the one-link scenario's gains) and the same two
//! disturbances: how close its late estimate comes, against a bound derived from its
//! own dynamics (the derivation of each bound is beside it).

use crate::registry;
use crate::testkit::*;

/// One observer's expected accuracy: `max |dhat - d|` over the second half of 20 s.
struct Accuracy {
    controller: &'static str,
    /// Bounds for the constant and the sine disturbance.
    constant: f64,
    sine: f64,
    /// A floor under the sine error, where theory predicts a lag: a much smaller error
    /// would mean the gain is not what we think.
    sine_at_least: f64,
}

fn cases() -> Vec<Accuracy> {
    let w0 = one_link_gains::<super::LesoGains>("leso").w0;
    let c = one_link_gains::<super::NdobGains>("ndob").c;
    let k2 = one_link_gains::<super::StoGains>("sto").k2;
    vec![
        // Sliding with the explicit sign: dhat moves by h l3 = 8e-3 every sample and xt
        // oscillates over a few samples, so the error is chattering-limited; measured
        // 0.13 (constant) and 0.165 (sine).
        Accuracy {
            controller: "smdob",
            constant: 0.25,
            sine: 0.25,
            sine_at_least: 0.0,
        },
        // No chattering: the ZOH floor, plus 1.5 samples of lag on a changing d; measured
        // 2.0e-3 and 5.0e-3.
        Accuracy {
            controller: "smdob-implicit",
            constant: ZOH_FLOOR,
            sine: ZOH_FLOOR + SINE_SAMPLE_LAG,
            sine_at_least: 0.0,
        },
        // Type-1 in dhat: a constant is estimated exactly up to the ZOH floor (measured
        // 2.0e-3); a ramp-like d lags by 2 d'/w0 (error transfer s(s + 2 w0)/(s + w0)^2),
        // 0.04 plus sample lag and floor; measured 0.041.
        Accuracy {
            controller: "leso",
            constant: ZOH_FLOOR,
            sine: 2.0 * SINE_RATE / w0 + SINE_SAMPLE_LAG + ZOH_FLOOR,
            sine_at_least: 0.5 * 2.0 * SINE_RATE / w0,
        },
        // Sliding with the explicit sign: dhat chatters by about h k2 (3.3e-3) per sample
        // around d, plus the ZOH floor; measured 6.8e-3 and 1.06e-2.
        Accuracy {
            controller: "sto",
            constant: 4.0 * 1e-3 * k2 + ZOH_FLOOR,
            sine: 4.0 * 1e-3 * k2 + ZOH_FLOOR,
            sine_at_least: 0.0,
        },
        // First-order low-pass: a constant within the floor (measured 2.0e-3), a ramp lags
        // by d'/c (0.02) plus sample lag and floor; measured 0.023.
        Accuracy {
            controller: "ndob",
            constant: ZOH_FLOOR,
            sine: SINE_RATE / c + SINE_SAMPLE_LAG + ZOH_FLOOR,
            sine_at_least: 0.5 * SINE_RATE / c,
        },
    ]
}

#[test]
fn every_observer_estimates_both_disturbances_within_its_bound() {
    let cases = cases();
    // Every observer of the registry has a bound here (pd, which has none, is checked below).
    assert_eq!(
        cases.len() + 1,
        registry::CONTROLLERS.len(),
        "an observer of the registry has no accuracy bound"
    );
    for case in cases {
        let observer = || one_link_observer(case.controller);
        let e = late_estimate_error(&run_known_plant(observer(), constant_disturbance, 20.0));
        assert!(
            e < case.constant,
            "{}: constant d, max |dhat - d| = {e} >= {}",
            case.controller,
            case.constant
        );
        let e = late_estimate_error(&run_known_plant(observer(), sine_disturbance, 20.0));
        assert!(
            e < case.sine && e > case.sine_at_least,
            "{}: sine d, max |dhat - d| = {e}, expected in ({}, {})",
            case.controller,
            case.sine_at_least,
            case.sine
        );
    }
}

#[test]
fn pd_estimate_is_always_zero() {
    let pd = one_link_observer("pd");
    let samples = run_known_plant(pd, sine_disturbance, 5.0);
    assert!(samples.iter().all(|x| x.dhat == [0.0; crate::MAX_DOF]));
    // The disturbance is really there: the estimate error is the whole disturbance.
    assert!(late_estimate_error(&samples) > 0.9);
}
