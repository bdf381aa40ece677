//! A controller: a registry entry's name and the cycle it built, stepped once per sample.

use crate::Joints;
use crate::cycle::{ControlOutput, Cycle, ObserverLaw};
use crate::nominal::Nominal;
use crate::observer::Observer;
use crate::registry::{self, ControllerError};
use crate::trajectory::Reference;
use scenario::{LawGains, Scenario};

pub struct Controller {
    name: String,
    cycle: Box<dyn Cycle>,
}

impl std::fmt::Debug for Controller {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Controller")
            .field("name", &self.name)
            .field("dof", &self.cycle.dof())
            .finish_non_exhaustive()
    }
}

impl Controller {
    /// The controller `name` of the registry, for scenario `s`: an unknown name is an error
    /// listing the known ones; a missing gain section, a section no controller owns or a
    /// bad gain (of any controller's section) is an error naming it.
    pub fn from_scenario(s: &Scenario, name: &str) -> Result<Controller, ControllerError> {
        let entry = registry::find(name)?;
        registry::check_sections(s)?;
        Ok(Controller::new(name, entry.build(s)?))
    }

    /// Any cycle under a name, e.g. one not in the registry.
    pub fn new(name: impl Into<String>, cycle: Box<dyn Cycle>) -> Controller {
        Controller {
            name: name.into(),
            cycle,
        }
    }

    /// The law of Eq. (8) with any observer; `period` is the control period h (s).
    pub fn with_observer(
        name: impl Into<String>,
        reference: Reference,
        nominal: Nominal,
        law: LawGains,
        observer: Box<dyn Observer>,
        period: f64,
    ) -> Controller {
        let cycle = ObserverLaw::new(reference, nominal, law, observer, period);
        Controller::new(name, Box::new(cycle))
    }

    pub fn name(&self) -> &str {
        &self.name
    }

    pub fn dof(&self) -> usize {
        self.cycle.dof()
    }

    /// One sample at time t with measurement (q, dq): the torque u_k and its telemetry.
    pub fn step(&mut self, t: f64, q: &Joints, dq: &Joints) -> ControlOutput {
        self.cycle.step(t, q, dq)
    }

    /// Computes the torque for a state one period after `t` at `q`, `dq` (a guess of the
    /// next state) and throws it away: nothing changes, but the law's code and the
    /// model's data are in the caches when the real state comes.
    pub fn warm(&self, t: f64, q: &Joints, dq: &Joints) {
        self.cycle.warm(t, q, dq);
    }

    /// The observer's estimate `dhat` for the next sample.
    pub fn observer_estimate(&self) -> &Joints {
        self.cycle.estimate()
    }

    /// The observer's velocity estimate `xhat` for the next sample.
    pub fn observer_velocity(&self) -> &Joints {
        self.cycle.velocity_estimate()
    }

    /// After lost samples: the observer keeps its estimate, re-synchronised with `dq`.
    pub fn resync_observer(&mut self, dq: &Joints) {
        self.cycle.resync(dq);
    }

    /// Bumpless restart: observer.reset(dq).
    pub fn reset_observer(&mut self, dq: &Joints) {
        self.cycle.reset(dq);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::MAX_DOF;
    use crate::testkit::*;

    #[test]
    fn from_scenario_unknown_name_lists_known_names() {
        let err = Controller::from_scenario(&paper_scenario(false), "lqr").unwrap_err();
        let text = err.to_string();
        assert!(text.contains("`lqr`"), "{text}");
        for name in registry::names() {
            assert!(text.contains(name), "{text} lacks {name}");
        }
    }

    #[test]
    fn from_scenario_missing_section_is_named() {
        let mut s = paper_scenario(true);
        s.controller.remove_section("leso");
        s.controller.remove_section("smdob");
        let text = |name| Controller::from_scenario(&s, name).unwrap_err().to_string();
        assert_eq!(
            text("leso"),
            "controller `leso` needs a [controller.leso] section in the scenario"
        );
        assert_eq!(
            text("smdob-implicit"),
            "controller `smdob-implicit` needs a [controller.smdob] section in the scenario"
        );
        assert!(
            Controller::from_scenario(&s, "pd").is_ok(),
            "pd needs no observer section"
        );
    }

    /// The scenario loads whatever the gain tables hold; the registry's entries check
    /// them, every table whichever controller runs, in one line naming the field.
    #[test]
    fn from_scenario_names_a_bad_gain_or_an_unknown_section() {
        let s = Scenario::from_toml_str(&ONE_LINK_TOML.replace("l1 = 5.0", "l1 = -5.0")).unwrap();
        for name in ["smdob", "pd"] {
            assert_eq!(
                Controller::from_scenario(&s, name).unwrap_err().to_string(),
                "invalid field `controller.smdob.l1`: must be a positive number, got -5"
            );
        }
        let text = ONE_LINK_TOML.replace("[controller.leso]", "[controller.lesso]");
        let s = Scenario::from_toml_str(&text).unwrap();
        assert_eq!(
            Controller::from_scenario(&s, "pd").unwrap_err().to_string(),
            "`controller.lesso`: no controller has gains in this section; known sections: \
             smdob, leso, sto, ndob"
        );
        let s = Scenario::from_toml_str(&ONE_LINK_TOML.replace("l3 = 8.0", "")).unwrap();
        assert_eq!(
            Controller::from_scenario(&s, "leso")
                .unwrap_err()
                .to_string(),
            "`controller.smdob`: missing field `l3`"
        );
    }

    #[test]
    fn from_scenario_builds_every_controller_for_both_paper_scenarios() {
        for two in [false, true] {
            let s = paper_scenario(two);
            for name in registry::names() {
                let c = Controller::from_scenario(&s, name)
                    .unwrap_or_else(|e| panic!("{}: {e}", s.name));
                assert_eq!((c.name(), c.dof()), (name, s.dof()));
            }
        }
    }

    /// The gains in the scenario files, on the scenarios' true plants (a test copy, not
    /// the plant crate), at 1 kHz with the torque held: every observer must cut the
    /// second-half RMS tracking error of `pd` by at least 10x. Measured (rms e1 per joint):
    /// one-link pd 0.25, smdob 1.1e-3, smdob-implicit 6.0e-4, leso 6.4e-3, sto 2.9e-4,
    /// ndob 3.5e-3; two-link pd (0.18, 0.62), smdob (1.2e-3, 2.5e-3), smdob-implicit
    /// (3.1e-4, 1.1e-3), leso (3.2e-3, 1.1e-2), sto (3.4e-4, 8.6e-4), ndob (1.7e-3, 6.1e-3).
    #[test]
    fn every_observer_cuts_pd_tracking_error_10x_on_the_paper_scenarios() {
        for two in [false, true] {
            let s = paper_scenario(two);
            let half = s.run.duration_s / 2.0;
            let rms_e1 = |name: &str| {
                let mut c = Controller::from_scenario(&s, name).unwrap();
                let mut p = TruePlant::from_scenario(&s);
                let samples = run(
                    &mut c,
                    &mut p,
                    s.period_s(),
                    s.run.duration_s,
                    s.plant.substeps.max(4),
                );
                (0..s.dof())
                    .map(|j| rms(&samples, half, |x| x.e1[j]))
                    .collect::<Vec<_>>()
            };
            let pd = rms_e1("pd");
            assert!(
                pd.iter().all(|&e| e > 0.1),
                "{}: pd should fail to track (paper Figs. 2/4): {pd:?}",
                s.name
            );
            for name in registry::names().skip(1) {
                let e = rms_e1(name);
                for j in 0..s.dof() {
                    assert!(
                        e[j] * 10.0 < pd[j],
                        "{} {name} joint {j}: rms e1 {} vs pd {}",
                        s.name,
                        e[j],
                        pd[j]
                    );
                }
            }
        }
    }

    #[test]
    fn step_reports_nominal_acc_and_the_estimate_it_used() {
        let s = paper_scenario(true);
        let mut c = Controller::from_scenario(&s, "smdob").unwrap();
        let nominal = Nominal::from_config(&s.controller.nominal);
        let (mut q, mut dq) = (joints(&[0.1, 0.2]), joints(&[0.3, -0.1]));
        let mut previous_estimate = [0.0; MAX_DOF];
        for k in 0..5 {
            let out = c.step(k as f64 * 1e-3, &q, &dq);
            let (f0, b0u) = (nominal.f0(&q, &dq), nominal.b0_mul(&q, &out.u));
            for j in 0..2 {
                assert!((out.nominal_acc[j] - f0[j] - b0u[j]).abs() < 1e-12);
            }
            assert_eq!(out.dhat, previous_estimate);
            previous_estimate = *c.observer_estimate();
            q[0] += 1e-3;
            dq[1] += 2e-3;
        }
        assert!(previous_estimate != [0.0; MAX_DOF]);
    }

    #[test]
    fn reset_observer_restarts_every_observer_bumplessly() {
        let s = paper_scenario(true);
        let dq = joints(&[0.25, -0.5]);
        for name in registry::names() {
            let mut c = Controller::from_scenario(&s, name).unwrap();
            let mut p = TruePlant::from_scenario(&s);
            run(&mut c, &mut p, s.period_s(), 1.0, 1);
            c.reset_observer(&dq);
            let out = c.step(1.0, &joints(&[0.2, 0.4]), &dq);
            assert_eq!(out.dhat, [0.0; MAX_DOF], "{name}");
            let expected_xhat = if matches!(name, "pd" | "ndob") {
                [0.0; MAX_DOF]
            } else {
                dq
            };
            assert_eq!(out.xhat, expected_xhat, "{name}");
        }
    }

    #[test]
    fn step_does_not_allocate() {
        for two in [false, true] {
            let s = paper_scenario(two);
            for name in registry::names() {
                let mut c = Controller::from_scenario(&s, name).unwrap();
                let (q, dq) = (joints(&[0.1, 0.2]), joints(&[0.3, -0.1]));
                c.step(0.0, &q, &dq);
                let before = allocations();
                for k in 1..1000 {
                    std::hint::black_box(c.step(k as f64 * 1e-3, &q, &dq));
                }
                c.reset_observer(&dq);
                assert_eq!(allocations() - before, 0, "{name} allocated");
            }
        }
        // The counter works: a Vec allocates.
        let before = allocations();
        std::hint::black_box(vec![1u8; 16]);
        assert!(allocations() > before);
    }
}
