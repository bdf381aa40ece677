use crate::registry::{self, warnings};
use crate::testkit::*;
use scenario::{LawGains, Warning};

#[test]
fn warnings_none_for_the_paper_scenarios() {
    for two in [false, true] {
        let s = paper_scenario(two);
        for name in registry::names() {
            let w = warnings(&s, name);
            assert!(w.is_empty(), "{} {name}: {w:?}", s.name);
        }
    }
}

fn fields(w: &[Warning]) -> Vec<&str> {
    w.iter().map(|w| w.field.as_str()).collect()
}

#[test]
fn warnings_flag_smdob_theorem_1_conditions() {
    let mut s = paper_scenario(false);
    set_gains(
        &mut s,
        "smdob",
        crate::observer::SmdobGains {
            l1: 0.5,
            l2: 0.8,
            l3: 8.0,
        },
    );
    s.controller.law = LawGains { a1: 0.4, k: 0.9 };
    let w = warnings(&s, "smdob");
    assert_eq!(
        fields(&w),
        [
            "controller.law.k",
            "controller.law.a1",
            "controller.smdob.l1",
            "controller.smdob.l2"
        ]
    );
    assert!(w[2].condition.contains("l1 >= 1"), "{}", w[2]);
    assert_eq!(fields(&warnings(&s, "smdob-implicit")), fields(&w));
    // The same gains are no concern of the PD law.
    assert!(warnings(&s, "pd").is_empty());
}

/// Two-link: the disturbance alone needs l3 >= sup|M^-1(q_d) (d' + l2 d)| + ... ~ 2.
#[test]
fn warnings_flag_l3_below_the_disturbance_bound_of_eq_29() {
    let mut s = paper_scenario(true);
    set_gains(
        &mut s,
        "smdob",
        crate::observer::SmdobGains {
            l1: 8.0,
            l2: 3.0,
            l3: 0.5,
        },
    );
    let w = warnings(&s, "smdob");
    assert_eq!(fields(&w), ["controller.smdob.l3"]);
    assert!(w[0].condition.contains("Eq. (29)"), "{}", w[0]);
    // Without any disturbance, the bound is 0 and the same gain passes.
    for d in &mut s.plant.disturbance {
        *d = scenario::Signal {
            offset: 0.0,
            amplitude: 0.0,
            omega: 0.0,
            shape: scenario::Shape::Constant,
        };
    }
    assert!(warnings(&s, "smdob").is_empty());
}

#[test]
fn warnings_flag_explicit_euler_bounds() {
    let mut s = paper_scenario(false);
    s.run.rate_hz = 20.0; // h = 0.05
    set_gains(
        &mut s,
        "smdob",
        crate::observer::SmdobGains {
            l1: 50.0,
            l2: 3.0,
            l3: 8.0,
        },
    );
    set_gains(&mut s, "leso", crate::observer::LesoGains { w0: 30.0 }); // w0 h = 1.5
    set_gains(&mut s, "ndob", crate::observer::NdobGains { c: 50.0 }); // c h = 2.5
    let w = warnings(&s, "smdob");
    assert_eq!(fields(&w), ["controller.smdob.l1"]);
    assert!(w[0].condition.contains("l1 h < 2"), "{}", w[0]);
    assert!(
        warnings(&s, "smdob-implicit").is_empty(),
        "implicit: no step-size bound"
    );
    let w = warnings(&s, "leso");
    assert_eq!(fields(&w), ["controller.leso.w0"]);
    assert!(w[0].condition.contains("w0 h < 1"), "{}", w[0]);
    set_gains(&mut s, "leso", crate::observer::LesoGains { w0: 50.0 });
    assert!(
        warnings(&s, "leso")[0]
            .condition
            .contains("unstable unless w0 h < 2")
    );
    let w = warnings(&s, "ndob");
    assert!(w[0].condition.contains("c h < 2"), "{}", w[0]);
}

#[test]
fn warnings_flag_sto_k2_below_the_disturbance_rate() {
    let mut s = paper_scenario(true);
    set_gains(
        &mut s,
        "sto",
        crate::observer::StoGains {
            k1: 3.4,
            k2: 0.05,
            k3: 0.0,
        },
    );
    let w = warnings(&s, "sto");
    assert_eq!(fields(&w), ["controller.sto.k2"]);
    assert!(w[0].condition.contains("k2 > C"), "{}", w[0]);
    set_gains(
        &mut s,
        "sto",
        crate::observer::StoGains {
            k1: 3.4,
            k2: 5.5,
            k3: 2500.0,
        },
    );
    assert_eq!(fields(&warnings(&s, "sto")), ["controller.sto.k3"]);
}

#[test]
fn warnings_ignore_unknown_names_and_missing_sections() {
    let mut s = paper_scenario(false);
    s.controller.remove_section("leso");
    assert!(warnings(&s, "leso").is_empty());
    assert!(warnings(&s, "lqr").is_empty());
}
