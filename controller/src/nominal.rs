//! The controller's nominal model `qdd = f0(q, dq) + B0(q) u` (docs/ARCHITECTURE.md, section 2).
//!
//! The paper's models are the `dynamics` crate's closed forms, the plant's own code with
//! the scenario's nominal parameters (the two-link inverse is the explicit 2x2 inverse);
//! a URDF model uses the rigid-body library (CRBA, RNEA and a Cholesky solve on fixed
//! arrays), with its factor kept per sample. All are cheap enough for every sample and
//! never allocate.

use crate::{Joints, MAX_DOF};
use dynamics::{Dynamics, Pendulum, TwoLink};
use scenario::NominalConfig;
use std::cell::RefCell;

/// Any serial chain from a URDF (the controller's own file and scale factors, never the
/// plant's): `M(q) qdd + h(q, dq) + friction(dq) = u`, so `f0 = -M^-1 (h + friction)` and
/// `B0 = M^-1`, with `M` by the composite rigid-body algorithm, `h` by recursive
/// Newton-Euler and `M^-1` applied by a Cholesky solve.
///
/// One sample asks for `M(q)` or its factor three times at the same `q` (`f0` and
/// `B0^-1` in the law, `B0` for the observer's nominal acceleration), so the last `q`'s
/// `M` and factor are kept: one CRBA and one factorisation per sample instead of three
/// and two. The results are the same bits either way.
#[derive(Debug, Clone)]
pub struct UrdfNominal {
    pub robot: dynamics::Robot,
    factor: RefCell<Factor>,
}

/// `M(q)` and its Cholesky factor at `q` (`valid` false before the first use).
#[derive(Debug, Clone, Copy)]
struct Factor {
    valid: bool,
    q: Joints,
    m: dynamics::MassMatrix,
    l: dynamics::MassMatrix,
}

impl PartialEq for UrdfNominal {
    /// The same model (the cache is not part of it).
    fn eq(&self, other: &Self) -> bool {
        self.robot == other.robot
    }
}

impl UrdfNominal {
    pub fn new(robot: dynamics::Robot) -> UrdfNominal {
        UrdfNominal {
            robot,
            factor: RefCell::new(Factor {
                valid: false,
                q: [0.0; MAX_DOF],
                m: dynamics::MassMatrix::zeros(),
                l: dynamics::MassMatrix::zeros(),
            }),
        }
    }

    /// Calls `f(M(q), L)` with `L L^T = M(q)`, computing both only for a new `q`.
    #[inline]
    fn with_mass<R>(
        &self,
        q: &Joints,
        f: impl FnOnce(&dynamics::MassMatrix, &dynamics::MassMatrix) -> R,
    ) -> R {
        let n = self.robot.dof();
        let mut c = self.factor.borrow_mut();
        if !c.valid || c.q[..n] != q[..n] {
            c.m = self.robot.mass_matrix(q);
            c.l = c.m;
            dynamics::cholesky_in_place(&mut c.l, n);
            c.q = *q;
            c.valid = true;
        }
        f(&c.m, &c.l)
    }

    #[inline]
    fn f0(&self, q: &Joints, dq: &Joints) -> Joints {
        let n = self.robot.dof();
        let (h, fr) = (self.robot.bias(q, dq), self.robot.joint_friction(dq));
        let mut out = [0.0; MAX_DOF];
        for j in 0..n {
            out[j] = -h[j] - fr[j];
        }
        self.with_mass(q, |_, l| dynamics::cholesky_solve(l, n, &mut out));
        out
    }

    #[inline]
    fn b0_mul(&self, q: &Joints, u: &Joints) -> Joints {
        let n = self.robot.dof();
        let mut out = [0.0; MAX_DOF];
        out[..n].copy_from_slice(&u[..n]);
        self.with_mass(q, |_, l| dynamics::cholesky_solve(l, n, &mut out));
        out
    }

    #[inline]
    fn b0_inv_mul(&self, q: &Joints, v: &Joints) -> Joints {
        let n = self.robot.dof();
        self.with_mass(q, |m, _| dynamics::mass_times(m, n, v))
    }
}

/// The nominal model the law and observers use. The URDF model is boxed (it holds up to
/// seven bodies) so the enum stays small.
#[derive(Debug, Clone, PartialEq)]
pub enum Nominal {
    /// `f0 = -gravity_accel sin q - damping dq`, `B0 = 1 / g0`.
    Pendulum(Pendulum),
    /// Paper Eq. (48) plus viscous friction: `f0 = M^-1 (-C dq - G - D dq)`, `B0 = M^-1`.
    TwoLink(TwoLink),
    Urdf(Box<UrdfNominal>),
}

impl Nominal {
    pub fn from_config(config: &NominalConfig) -> Nominal {
        match config {
            NominalConfig::Pendulum(p) => Nominal::Pendulum(Pendulum::new(p)),
            NominalConfig::TwoLink(p) => Nominal::TwoLink(TwoLink::new(p)),
            NominalConfig::Urdf(u) => Nominal::Urdf(Box::new(UrdfNominal::new(u.robot()))),
        }
    }

    pub fn dof(&self) -> usize {
        match self {
            Nominal::Pendulum(m) => m.dof(),
            Nominal::TwoLink(m) => m.dof(),
            Nominal::Urdf(m) => m.robot.dof(),
        }
    }

    /// Drift `f0(q, dq)`: pendulum `-gravity_accel sin q - damping dq`; two-link
    /// `M^-1 (-C dq - G - D dq)`; URDF `-M^-1 (h + friction)`.
    pub fn f0(&self, q: &Joints, dq: &Joints) -> Joints {
        match self {
            Nominal::Pendulum(m) => m.drift(q, dq),
            Nominal::TwoLink(m) => m.drift(q, dq),
            Nominal::Urdf(m) => m.f0(q, dq),
        }
    }

    /// `B0(q) u`: pendulum `u / g0`; two-link and URDF `M(q)^-1 u`.
    pub fn b0_mul(&self, q: &Joints, u: &Joints) -> Joints {
        match self {
            Nominal::Pendulum(m) => m.mass_solve(q, u),
            Nominal::TwoLink(m) => m.mass_solve(q, u),
            Nominal::Urdf(m) => m.b0_mul(q, u),
        }
    }

    /// `B0(q)^-1 v`: pendulum `g0 v`; two-link and URDF `M(q) v`.
    pub fn b0_inv_mul(&self, q: &Joints, v: &Joints) -> Joints {
        match self {
            Nominal::Pendulum(m) => m.mass_times(q, v),
            Nominal::TwoLink(m) => m.mass_times(q, v),
            Nominal::Urdf(m) => m.b0_inv_mul(q, v),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testkit::{joints, paper_scenario, paper_two_link_params};

    fn arm(friction: [f64; 2], gravity: f64) -> Nominal {
        Nominal::TwoLink(TwoLink::new(&scenario::TwoLinkParams {
            friction,
            gravity,
            ..paper_two_link_params()
        }))
    }

    fn grid() -> impl Iterator<Item = Joints> {
        (-6..=6).flat_map(|a| (-6..=6).map(move |b| joints(&[0.5 * a as f64, 0.5 * b as f64])))
    }

    #[test]
    fn two_link_b0_mul_inverts_b0_inv_mul() {
        let n = arm([0.3, 0.3], 9.8);
        for q in grid() {
            for v in [
                joints(&[1.0, -2.0]),
                joints(&[-0.3, 7.5]),
                joints(&[1e3, 1e-3]),
            ] {
                let back = n.b0_mul(&q, &n.b0_inv_mul(&q, &v));
                // The round trip is exact to rounding relative to the vector, not to each
                // entry (M mixes them).
                let scale = v[0].abs().max(v[1].abs()).max(1.0);
                for j in 0..2 {
                    assert!(
                        (back[j] - v[j]).abs() <= 1e-14 * scale,
                        "q={q:?} v={v:?} back={back:?}"
                    );
                }
            }
        }
    }

    /// The nominal two-link is the plant's model with the nominal parameters: its drift,
    /// `B0 u` and `B0^-1 v` are the true model's forward dynamics and mass matrix, bit for
    /// bit (one implementation, not two formulas that round differently).
    #[test]
    fn two_link_nominal_is_the_plants_model_bit_for_bit() {
        let s = paper_scenario(true);
        let scenario::NominalConfig::TwoLink(p) = &s.controller.nominal else {
            unreachable!()
        };
        let (n, truth) = (Nominal::from_config(&s.controller.nominal), TwoLink::new(p));
        let zero = [0.0; MAX_DOF];
        for q in grid() {
            let (dq, u) = (joints(&[0.7 - q[1], q[0] * 1.3]), joints(&[31.0, -4.5]));
            assert_eq!(n.f0(&q, &dq), truth.forward_dynamics(&q, &dq, &zero));
            let m = truth.mass_matrix(&q);
            assert_eq!(n.b0_mul(&q, &u), truth.mass_solve(&q, &u), "B0 u at {q:?}");
            let mv = n.b0_inv_mul(&q, &u);
            assert_eq!(mv[0], m[0][0] * u[0] + m[0][1] * u[1], "M v at {q:?}");
            assert_eq!(mv[1], m[1][0] * u[0] + m[1][1] * u[1], "M v at {q:?}");
        }
    }

    /// Without friction and torque, `T + V` is conserved along the nominal drift: f0 is
    /// the model's own acceleration, not a separate formula.
    #[test]
    fn two_link_conserves_energy_without_friction_or_torque() {
        let n = arm([0.0, 0.0], 9.8);
        let Nominal::TwoLink(m) = &n else {
            unreachable!()
        };
        let (mut q, mut dq) = (joints(&[0.3, -0.4]), joints(&[2.0, -3.0]));
        let e0 = m.energy(&q, &dq);
        for k in 0..20_000 {
            crate::testkit::rk4(&mut q, &mut dq, k as f64 * 1e-4, 1e-4, |_, q, dq| {
                n.f0(q, dq)
            });
        }
        let drift = (m.energy(&q, &dq) - e0).abs();
        assert!(
            drift < 1e-8 * e0.abs().max(1.0),
            "energy drift {drift} from {e0}"
        );
        // The motion is not trivial: the arm has moved.
        assert!((q[0] - 0.3).abs() > 0.1);
    }

    fn scenario_file(name: &str) -> scenario::Scenario {
        scenario::Scenario::load(format!(
            "{}/../scenarios/{name}.toml",
            env!("CARGO_MANIFEST_DIR")
        ))
        .unwrap_or_else(|e| panic!("{e}"))
    }

    /// The URDF nominal of the paper's two-link (robots/paper_two_link.urdf without its
    /// damping) is the closed-form Eq. (48) model: f0, B0 u and B0^-1 v agree to 1e-12.
    #[test]
    fn urdf_nominal_of_the_paper_two_link_equals_the_closed_form() {
        let urdf = Nominal::from_config(&scenario_file("two_link_urdf").controller.nominal);
        let hand = Nominal::from_config(&paper_scenario(true).controller.nominal);
        assert!(matches!(urdf, Nominal::Urdf(_)));
        assert_eq!(urdf.dof(), 2);
        let close = |a: &Joints, b: &Joints| {
            let scale = b[0].abs().max(b[1].abs()).max(1.0);
            (0..MAX_DOF).all(|j| (a[j] - b[j]).abs() <= 1e-12 * scale)
        };
        for q in grid() {
            for (dq, u) in [
                (joints(&[0.0, 0.0]), joints(&[1.0, -2.0])),
                (joints(&[1.5, -2.5]), joints(&[30.0, 4.0])),
                (joints(&[-4.0, 0.7]), joints(&[-100.0, 7.5])),
            ] {
                assert!(
                    close(&urdf.f0(&q, &dq), &hand.f0(&q, &dq)),
                    "f0 at {q:?} {dq:?}"
                );
                assert!(
                    close(&urdf.b0_mul(&q, &u), &hand.b0_mul(&q, &u)),
                    "B0 u at {q:?}"
                );
                assert!(
                    close(&urdf.b0_inv_mul(&q, &u), &hand.b0_inv_mul(&q, &u)),
                    "B0^-1 v at {q:?}"
                );
            }
        }
    }

    /// The 7-joint nominal: B0 and B0^-1 are inverses, f0 = -M^-1 (h + friction) of the
    /// scaled chain, and nothing allocates per call.
    #[test]
    fn panda_nominal_is_consistent_and_does_not_allocate() {
        let s = scenario_file("panda");
        let n = Nominal::from_config(&s.controller.nominal);
        assert_eq!(n.dof(), 7);
        let Nominal::Urdf(m) = &n else { unreachable!() };
        let q = joints(&[0.2, -0.6, 0.1, -2.2, 0.3, 1.7, 0.5]);
        let dq = joints(&[0.3, -0.2, 0.5, 0.1, -0.7, 0.4, 1.0]);
        let v = joints(&[1.0, -2.0, 0.5, 3.0, -0.2, 0.1, 0.05]);
        let back = n.b0_mul(&q, &n.b0_inv_mul(&q, &v));
        assert!(
            (0..7).all(|j| (back[j] - v[j]).abs() < 1e-12 * 3.0),
            "{back:?}"
        );
        // M f0 + h + friction = 0.
        let f0 = n.f0(&q, &dq);
        let (h, fr) = (m.robot.bias(&q, &dq), m.robot.joint_friction(&dq));
        let mf0 = n.b0_inv_mul(&q, &f0);
        assert!(
            (0..7).all(|j| (mf0[j] + h[j] + fr[j]).abs() < 1e-10),
            "{mf0:?}"
        );
        // The nominal is the scaled file: heavier links 2, 4, 6, lighter 1, 3, 5, 7.
        let plant_mass: Vec<f64> = match &s.plant.model {
            scenario::ModelConfig::Urdf(u) => {
                u.robot().joints().iter().map(|j| j.body.mass).collect()
            }
            _ => unreachable!(),
        };
        for (j, joint) in m.robot.joints().iter().enumerate() {
            let ratio = joint.body.mass / plant_mass[j];
            assert!(
                (ratio - if j % 2 == 0 { 0.8 } else { 1.2 }).abs() < 1e-12,
                "joint {j}: {ratio}"
            );
        }
        let before = crate::testkit::allocations();
        for _ in 0..100 {
            std::hint::black_box((n.f0(&q, &dq), n.b0_mul(&q, &v), n.b0_inv_mul(&q, &v)));
        }
        assert_eq!(crate::testkit::allocations() - before, 0);
        let mut c = crate::Controller::from_scenario(&s, "smdob").unwrap();
        c.step(0.0, &q, &dq);
        let before = crate::testkit::allocations();
        for k in 1..500 {
            std::hint::black_box(c.step(k as f64 * 1e-3, &q, &dq));
        }
        assert_eq!(
            crate::testkit::allocations() - before,
            0,
            "controller step allocated"
        );
    }

    /// The kept factor of the last `q` gives the same bits as a fresh computation, and
    /// a new `q` is not answered from the old one.
    #[test]
    fn urdf_nominal_cache_returns_the_same_bits_as_a_fresh_model() {
        let config = scenario_file("panda").controller.nominal;
        let kept = Nominal::from_config(&config);
        let fresh = || Nominal::from_config(&config);
        let qs = [
            joints(&[0.2, -0.6, 0.1, -2.2, 0.3, 1.7, 0.5]),
            joints(&[-0.4, 0.1, 0.9, -1.2, -0.3, 2.1, -0.5]),
        ];
        let dq = joints(&[0.3, -0.2, 0.5, 0.1, -0.7, 0.4, 1.0]);
        let v = joints(&[1.0, -2.0, 0.5, 3.0, -0.2, 0.1, 0.05]);
        for q in [qs[0], qs[1], qs[0], qs[0], qs[1]] {
            assert_eq!(kept.f0(&q, &dq), fresh().f0(&q, &dq));
            assert_eq!(kept.b0_mul(&q, &v), fresh().b0_mul(&q, &v));
            assert_eq!(kept.b0_inv_mul(&q, &v), fresh().b0_inv_mul(&q, &v));
        }
        assert_ne!(kept.b0_mul(&qs[0], &v), kept.b0_mul(&qs[1], &v));
    }

    #[test]
    fn pendulum_nominal_matches_its_formula() {
        let n = Nominal::from_config(&NominalConfig::Pendulum(scenario::PendulumParams {
            gravity_accel: 3.9,
            damping: 0.5,
            g0: 0.8,
        }));
        let (q, dq, u) = (joints(&[0.7]), joints(&[-1.5]), joints(&[2.0]));
        assert!((n.f0(&q, &dq)[0] - (-3.9 * 0.7f64.sin() + 0.75)).abs() < 1e-15);
        assert!((n.b0_mul(&q, &u)[0] - 2.5).abs() < 1e-15);
        assert!((n.b0_inv_mul(&q, &u)[0] - 1.6).abs() < 1e-15);
        assert!(n.f0(&q, &dq)[1..].iter().all(|&x| x == 0.0));
        assert_eq!(n.dof(), 1);
    }
}
