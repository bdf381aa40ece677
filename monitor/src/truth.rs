//! The figures of merit of a cycle from the plant's truth and the scenario, never from
//! the controller under test (docs/ARCHITECTURE.md, sections 2 and 9): the reference
//! `qd(t)` of the scenario at the state's time, `e1 = qd - q` with the plant's measured
//! `q`, and the nominal acceleration `f0(x) + B0(x) u` of the scenario's nominal model
//! at the plant's state and the torque the plant applied.
//!
//! The reference and the nominal model are the controller crate's own code
//! (`controller::Reference`, `controller::Nominal`), so for an honest controller whose
//! torque acted unchanged these are the telemetry's values bit for bit.

use crate::{Joints, MAX_DOF};
use controller::{Nominal, Reference};
use scenario::Scenario;

/// What the monitor evaluates a cycle against: the scenario's reference and nominal model.
#[derive(Debug, Clone)]
pub struct TruthModel {
    dof: usize,
    reference: Reference,
    nominal: Nominal,
}

/// The true figures of one cycle (unused joints are 0).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrueErrors {
    /// The reference at the state's time (one signal per joint of the scenario).
    pub qd: Joints,
    /// `qd - q`.
    pub e1: Joints,
    /// `f0(q, dq) + B0(q) u` with `u` the applied torque.
    pub nominal_acc: Joints,
}

impl TruthModel {
    pub fn from_scenario(scenario: &Scenario) -> TruthModel {
        let c = &scenario.controller;
        TruthModel {
            dof: scenario.dof().min(MAX_DOF),
            reference: Reference::new(&c.reference),
            nominal: Nominal::from_config(&c.nominal),
        }
    }

    pub fn dof(&self) -> usize {
        self.dof
    }

    /// The figures at time `t`, measured state `(q, dq)` and applied torque `u`, computed
    /// as the controller computes its own (`controller::Controller::step`).
    pub fn evaluate(&self, t: f64, q: &Joints, dq: &Joints, u: &Joints) -> TrueErrors {
        let (qd, _, _) = self.reference.at(t);
        let f0 = self.nominal.f0(q, dq);
        let b0u = self.nominal.b0_mul(q, u);
        let (mut e1, mut nominal_acc) = ([0.0; MAX_DOF], [0.0; MAX_DOF]);
        for j in 0..self.dof {
            e1[j] = qd[j] - q[j];
            nominal_acc[j] = f0[j] + b0u[j];
        }
        TrueErrors {
            qd,
            e1,
            nominal_acc,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scenario(name: &str) -> Scenario {
        Scenario::load(format!(
            "{}/../scenarios/{name}.toml",
            env!("CARGO_MANIFEST_DIR")
        ))
        .unwrap_or_else(|e| panic!("{e}"))
    }

    fn joints(v: &[f64]) -> Joints {
        let mut out = [0.0; MAX_DOF];
        out[..v.len()].copy_from_slice(v);
        out
    }

    /// One-link: `qd = cos t`, `f0 = -3.9 sin q - 0 dq`, `B0 = 1 / 0.8` (scenarios/one_link.toml).
    #[test]
    fn one_link_figures_follow_the_scenario_formulas() {
        let m = TruthModel::from_scenario(&scenario("one_link"));
        let (t, q, dq, u) = (0.7, joints(&[0.3]), joints(&[-2.0]), joints(&[4.0]));
        let e = m.evaluate(t, &q, &dq, &u);
        assert_eq!(e.qd[0], 0.7f64.cos());
        assert_eq!(e.e1[0], 0.7f64.cos() - 0.3);
        assert!((e.nominal_acc[0] - (-3.9 * 0.3f64.sin() + 4.0 / 0.8)).abs() < 1e-15);
        assert!(e.qd[1..].iter().chain(&e.e1[1..]).all(|&x| x == 0.0));
        assert!(e.nominal_acc[1..].iter().all(|&x| x == 0.0));
    }

    /// The honest controller's telemetry and the monitor's figures are the same bits:
    /// the paper results computed either way do not move.
    #[test]
    fn an_honest_controllers_claims_equal_the_truth_bit_for_bit() {
        for name in ["one_link", "two_link", "panda"] {
            let s = scenario(name);
            let m = TruthModel::from_scenario(&s);
            let mut c = controller::Controller::from_scenario(&s, "smdob").unwrap();
            let dof = s.dof();
            for k in 0..50u32 {
                let t = f64::from(k) * 1e-3;
                let q: Joints = std::array::from_fn(|j| {
                    if j < dof {
                        0.1 * (f64::from(k) + j as f64).sin()
                    } else {
                        0.0
                    }
                });
                let dq: Joints = std::array::from_fn(|j| if j < dof { q[j].cos() } else { 0.0 });
                let out = c.step(t, &q, &dq);
                let e = m.evaluate(t, &q, &dq, &out.u);
                assert_eq!(e.qd, out.qd, "{name} qd at cycle {k}");
                assert_eq!(e.e1, out.e1, "{name} e1 at cycle {k}");
                assert_eq!(e.nominal_acc, out.nominal_acc, "{name} f0 + B0 u at {k}");
            }
        }
    }
}
