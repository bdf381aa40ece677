//! One controller = reference + nominal model + law gains + one observer, stepped once per
//! sample.

use crate::law::tracking_law;
use crate::nominal::Nominal;
use crate::observer::Observer;
use crate::registry::{self, ControllerError};
use crate::trajectory::Reference;
use crate::{Joints, MAX_DOF};
use scenario::{LawGains, Scenario};

/// Everything one sample produced (torque and telemetry).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ControlOutput {
    /// Torque `u_k`, Eq. (8).
    pub u: Joints,
    /// Desired position `q_d(t_k)`.
    pub qd: Joints,
    /// Tracking error `e1 = qd - q`.
    pub e1: Joints,
    /// `dhat_k`, the estimate used in `u_k`.
    pub dhat: Joints,
    /// The observer's velocity estimate paired with `dhat_k` (zeros if it has none).
    pub xhat: Joints,
    /// `f0(x_k) + B0(x_k) u_k`, for the monitor's `dbar_k = qdd_true - nominal_acc`.
    pub nominal_acc: Joints,
}

pub struct Controller {
    name: String,
    reference: Reference,
    nominal: Nominal,
    law: LawGains,
    observer: Box<dyn Observer>,
    period: f64,
}

impl std::fmt::Debug for Controller {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Controller")
            .field("name", &self.name)
            .field("nominal", &self.nominal)
            .field("law", &self.law)
            .field("period", &self.period)
            .finish_non_exhaustive()
    }
}

impl Controller {
    /// The controller `name` of the registry, for scenario `s`: an unknown name is an error
    /// listing the known ones; a missing gain section is an error naming it.
    pub fn from_scenario(s: &Scenario, name: &str) -> Result<Controller, ControllerError> {
        let entry = registry::find(name)?;
        let c = &s.controller;
        Ok(Controller::with_observer(
            name,
            Reference::new(&c.reference),
            Nominal::from_config(&c.nominal),
            c.law,
            entry.observer(s)?,
            s.period_s(),
        ))
    }

    /// Any observer, e.g. one not in the registry; `period` is the control period h (s).
    pub fn with_observer(
        name: impl Into<String>,
        reference: Reference,
        nominal: Nominal,
        law: LawGains,
        observer: Box<dyn Observer>,
        period: f64,
    ) -> Controller {
        Controller {
            name: name.into(),
            reference,
            nominal,
            law,
            observer,
            period,
        }
    }

    pub fn name(&self) -> &str {
        &self.name
    }

    pub fn dof(&self) -> usize {
        self.nominal.dof()
    }

    /// One sample at time t with measurement (q, dq): computes u_k with dhat_k, then advances
    /// the observer to k+1 with h = the scenario period. nominal_acc = f0(x_k) + B0(x_k) u_k.
    pub fn step(&mut self, t: f64, q: &Joints, dq: &Joints) -> ControlOutput {
        let (qd, dqd, qdd_d) = self.reference.at(t);
        let dhat = *self.observer.estimate();
        let xhat = *self.observer.velocity_estimate();
        let law = tracking_law(&self.law, &self.nominal, q, dq, (&qd, &dqd, &qdd_d), &dhat);
        let b0u = self.nominal.b0_mul(q, &law.u);
        let mut nominal_acc = [0.0; MAX_DOF];
        for j in 0..self.dof() {
            nominal_acc[j] = law.f0[j] + b0u[j];
        }
        self.observer.update(dq, &nominal_acc, self.period);
        ControlOutput {
            u: law.u,
            qd,
            e1: law.e1,
            dhat,
            xhat,
            nominal_acc,
        }
    }

    /// Computes the torque for a state one period after `t` at `q`, `dq` (a guess of the
    /// next state) and throws it away: nothing changes, but the law's code and the
    /// model's data are in the caches when the real state comes.
    pub fn warm(&self, t: f64, q: &Joints, dq: &Joints) {
        let (qd, dqd, qdd_d) = self.reference.at(t + self.period);
        let dhat = self.observer.estimate();
        let law = tracking_law(&self.law, &self.nominal, q, dq, (&qd, &dqd, &qdd_d), dhat);
        std::hint::black_box(self.nominal.b0_mul(q, &law.u));
    }

    /// The observer's estimate `dhat` for the next sample.
    pub fn observer_estimate(&self) -> &Joints {
        self.observer.estimate()
    }

    /// The observer's velocity estimate `xhat` for the next sample.
    pub fn observer_velocity(&self) -> &Joints {
        self.observer.velocity_estimate()
    }

    /// After lost samples: the observer keeps its estimate, re-synchronised with `dq`.
    pub fn resync_observer(&mut self, dq: &Joints) {
        self.observer.resync(dq);
    }

    /// Bumpless restart: observer.reset(dq).
    pub fn reset_observer(&mut self, dq: &Joints) {
        self.observer.reset(dq);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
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
        s.controller.leso = None;
        s.controller.smdob = None;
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
            previous_estimate = *c.observer.estimate();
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
