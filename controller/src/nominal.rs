//! The controller's nominal model `qdd = f0(q, dq) + B0(q) u` (DESIGN.md section 2).
//!
//! Everything is closed form on fixed arrays (the two-link inverse is the explicit 2x2
//! inverse), so it is cheap enough for every sample and never allocates.

use crate::{Joints, MAX_DOF};
use scenario::{NominalConfig, PendulumNominal, TwoLinkParams};

/// `f0 = -gravity_accel sin q - damping dq`, `B0 = 1 / g0` (paper Sec. 4.1: `f0 = -3.9 sin q`,
/// `g0 = 0.8`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PendulumModel {
    pub gravity_accel: f64,
    pub damping: f64,
    pub g0: f64,
}

/// Rigid-body two-link arm of paper Eq. (48) plus viscous friction `D dq`:
/// `M(q) qdd + C(q, dq) dq + G(q) + D dq = u`. Angles are measured from the horizontal
/// (gravity enters through `cos`).
#[derive(Debug, Clone, PartialEq)]
pub struct TwoLinkModel {
    pub params: TwoLinkParams,
}

/// 2x2 matrix, row major.
pub type Mat2 = [[f64; 2]; 2];

impl TwoLinkModel {
    /// `M(q)` of Eq. (48):
    /// `M11 = m1 lc1^2 + m2 (l1^2 + lc2^2 + 2 l1 lc2 cos q2)`, `M12 = M21 = m2 l1 lc2 cos q2 + m2 lc2^2`,
    /// `M22 = m2 lc2^2`. Its determinant is at least `m1 m2 lc1^2 lc2^2 > 0`.
    pub fn mass_matrix(&self, q: &Joints) -> Mat2 {
        let p = &self.params;
        let c2 = q[1].cos();
        let m22 = p.m2 * p.lc2 * p.lc2;
        let m12 = p.m2 * p.l1 * p.lc2 * c2 + m22;
        let m11 =
            p.m1 * p.lc1 * p.lc1 + p.m2 * (p.l1 * p.l1 + p.lc2 * p.lc2 + 2.0 * p.l1 * p.lc2 * c2);
        [[m11, m12], [m12, m22]]
    }

    /// `C(q, dq) dq` of Eq. (48), with `h = m2 l1 lc2 sin q2`:
    /// `C = [[-h dq2, -h (dq1 + dq2)], [h dq1, 0]]`.
    pub fn coriolis_times_dq(&self, q: &Joints, dq: &Joints) -> [f64; 2] {
        let p = &self.params;
        let h = p.m2 * p.l1 * p.lc2 * q[1].sin();
        [
            -h * dq[1] * dq[0] - h * (dq[0] + dq[1]) * dq[1],
            h * dq[0] * dq[0],
        ]
    }

    /// `G(q)` of Eq. (48).
    pub fn gravity(&self, q: &Joints) -> [f64; 2] {
        let p = &self.params;
        let c12 = (q[0] + q[1]).cos();
        [
            p.m1 * p.lc1 * p.gravity * q[0].cos()
                + p.m2 * p.gravity * (p.lc2 * c12 + p.l1 * q[0].cos()),
            p.m2 * p.gravity * p.lc2 * c12,
        ]
    }

    fn solve(m: &Mat2, v: [f64; 2]) -> Joints {
        let det = m[0][0] * m[1][1] - m[0][1] * m[1][0];
        let mut out = [0.0; MAX_DOF];
        out[0] = (m[1][1] * v[0] - m[0][1] * v[1]) / det;
        out[1] = (m[0][0] * v[1] - m[1][0] * v[0]) / det;
        out
    }
}

/// The nominal model the law and observers use.
#[derive(Debug, Clone, PartialEq)]
pub enum Nominal {
    Pendulum(PendulumModel),
    TwoLink(TwoLinkModel),
}

impl Nominal {
    pub fn from_config(config: &NominalConfig) -> Nominal {
        match config {
            NominalConfig::Pendulum(PendulumNominal {
                gravity_accel,
                damping,
                g0,
            }) => Nominal::Pendulum(PendulumModel {
                gravity_accel: *gravity_accel,
                damping: *damping,
                g0: *g0,
            }),
            NominalConfig::TwoLink(params) => Nominal::TwoLink(TwoLinkModel {
                params: params.clone(),
            }),
        }
    }

    pub fn dof(&self) -> usize {
        match self {
            Nominal::Pendulum(_) => 1,
            Nominal::TwoLink(_) => 2,
        }
    }

    /// Drift `f0(q, dq)`: pendulum `-gravity_accel sin q - damping dq`; two-link
    /// `M^-1 (-C dq - G - D dq)`.
    pub fn f0(&self, q: &Joints, dq: &Joints) -> Joints {
        match self {
            Nominal::Pendulum(p) => {
                let mut out = [0.0; MAX_DOF];
                out[0] = -p.gravity_accel * q[0].sin() - p.damping * dq[0];
                out
            }
            Nominal::TwoLink(m) => {
                let (c, g, d) = (m.coriolis_times_dq(q, dq), m.gravity(q), m.params.friction);
                let rhs = [-c[0] - g[0] - d[0] * dq[0], -c[1] - g[1] - d[1] * dq[1]];
                TwoLinkModel::solve(&m.mass_matrix(q), rhs)
            }
        }
    }

    /// `B0(q) u`: pendulum `u / g0`; two-link `M(q)^-1 u`.
    pub fn b0_mul(&self, q: &Joints, u: &Joints) -> Joints {
        match self {
            Nominal::Pendulum(p) => {
                let mut out = [0.0; MAX_DOF];
                out[0] = u[0] / p.g0;
                out
            }
            Nominal::TwoLink(m) => TwoLinkModel::solve(&m.mass_matrix(q), [u[0], u[1]]),
        }
    }

    /// `B0(q)^-1 v`: pendulum `g0 v`; two-link `M(q) v`.
    pub fn b0_inv_mul(&self, q: &Joints, v: &Joints) -> Joints {
        let mut out = [0.0; MAX_DOF];
        match self {
            Nominal::Pendulum(p) => out[0] = p.g0 * v[0],
            Nominal::TwoLink(m) => {
                let mm = m.mass_matrix(q);
                out[0] = mm[0][0] * v[0] + mm[0][1] * v[1];
                out[1] = mm[1][0] * v[0] + mm[1][1] * v[1];
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testkit::{joints, paper_two_link_params};

    fn arm(friction: [f64; 2], gravity: f64) -> Nominal {
        Nominal::TwoLink(TwoLinkModel {
            params: TwoLinkParams {
                friction,
                gravity,
                ..paper_two_link_params()
            },
        })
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
                for j in 0..2 {
                    assert!(
                        (back[j] - v[j]).abs() <= 1e-12 * v[j].abs().max(1.0),
                        "q={q:?} v={v:?} back={back:?}"
                    );
                }
            }
        }
    }

    #[test]
    fn two_link_mass_matrix_is_symmetric_positive_definite() {
        let Nominal::TwoLink(m) = arm([0.0, 0.0], 9.8) else {
            unreachable!()
        };
        let p = m.params.clone();
        // det M = m1 m2 lc1^2 lc2^2 + m2^2 l1^2 lc2^2 sin^2 q2 (expand Eq. (48)).
        let det_min = p.m1 * p.m2 * p.lc1.powi(2) * p.lc2.powi(2);
        for q in grid() {
            let mm = m.mass_matrix(&q);
            assert_eq!(mm[0][1], mm[1][0]);
            let det = mm[0][0] * mm[1][1] - mm[0][1] * mm[1][0];
            assert!(
                mm[0][0] > 0.0 && det >= det_min * (1.0 - 1e-12),
                "q={q:?} M={mm:?}"
            );
        }
    }

    /// Without friction and torque, `T + V` is conserved only if M, C and G of Eq. (48) are
    /// mutually consistent (C from the Christoffel symbols of M, G the gradient of V).
    #[test]
    fn two_link_conserves_energy_without_friction_or_torque() {
        let n = arm([0.0, 0.0], 9.8);
        let Nominal::TwoLink(m) = &n else {
            unreachable!()
        };
        let p = m.params.clone();
        let energy = |q: &Joints, dq: &Joints| {
            let mm = m.mass_matrix(q);
            let t = 0.5
                * (mm[0][0] * dq[0] * dq[0]
                    + 2.0 * mm[0][1] * dq[0] * dq[1]
                    + mm[1][1] * dq[1] * dq[1]);
            let v = p.gravity
                * (p.m1 * p.lc1 * q[0].sin()
                    + p.m2 * (p.l1 * q[0].sin() + p.lc2 * (q[0] + q[1]).sin()));
            t + v
        };
        let (mut q, mut dq) = (joints(&[0.3, -0.4]), joints(&[2.0, -3.0]));
        let e0 = energy(&q, &dq);
        for k in 0..20_000 {
            crate::testkit::rk4(&mut q, &mut dq, k as f64 * 1e-4, 1e-4, |_, q, dq| {
                n.f0(q, dq)
            });
        }
        let drift = (energy(&q, &dq) - e0).abs();
        assert!(
            drift < 1e-8 * e0.abs().max(1.0),
            "energy drift {drift} from {e0}"
        );
        // The motion is not trivial: the arm has moved.
        assert!((q[0] - 0.3).abs() > 0.1);
    }

    #[test]
    fn pendulum_nominal_matches_its_formula() {
        let n = Nominal::from_config(&NominalConfig::Pendulum(PendulumNominal {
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
