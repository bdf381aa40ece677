//! The paper's closed-form models, each with the parameters a scenario gives it: the
//! one-link arm of Eq. (44), the two-link arm of Eqs. (47)-(48), and the pendulum in the
//! acceleration form `qdd = f0 + B0 u` that the paper's one-link controller is written in.
//! The plant builds them with the true parameters, the controller with the nominal ones;
//! both go through [`Dynamics`].

use crate::model::Dynamics;
use crate::robot::{Joints, MAX_DOF};
use serde::{Deserialize, Serialize};

/// Parameters of the one-link arm, paper Eq. (44).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OneLinkParams {
    /// Moment of inertia M (kg m^2).
    pub inertia: f64,
    /// Link mass m (kg).
    pub mass: f64,
    /// Link length l (m).
    pub length: f64,
    /// Gravity g (m/s^2).
    pub gravity: f64,
    /// Viscous friction coefficient (N m s/rad).
    pub damping: f64,
}

/// Parameters of the two-link planar arm, paper Eqs. (47)-(48).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TwoLinkParams {
    pub m1: f64,
    pub m2: f64,
    pub l1: f64,
    pub l2: f64,
    /// Distance from joint 1 to link 1's centre of mass.
    pub lc1: f64,
    /// Distance from joint 2 to link 2's centre of mass.
    pub lc2: f64,
    pub gravity: f64,
    /// Viscous friction diagonal D (N m s/rad), one per joint.
    pub friction: [f64; 2],
}

/// Parameters of the pendulum in acceleration form: `f0 = -gravity_accel sin q - damping
/// dq`, `B0 = 1 / g0` (paper Sec. 4.1: `f0 = -3.9 sin q`, `g0 = 0.8`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PendulumParams {
    pub gravity_accel: f64,
    #[serde(default)]
    pub damping: f64,
    pub g0: f64,
}

/// One-link manipulator, paper Eq. (44): `M qdd + 0.5 m g l sin q + b dq = tau`, with `M`
/// the inertia and `b` the viscous damping (the paper has `b = 1`).
#[derive(Debug, Clone, PartialEq)]
pub struct OneLink {
    inertia: f64,
    /// `0.5 m g l`, the gravity torque amplitude.
    half_mgl: f64,
    damping: f64,
}

impl OneLink {
    pub fn new(p: &OneLinkParams) -> OneLink {
        OneLink {
            inertia: p.inertia,
            half_mgl: 0.5 * p.mass * p.gravity * p.length,
            damping: p.damping,
        }
    }
}

impl Dynamics for OneLink {
    #[inline]
    fn dof(&self) -> usize {
        1
    }

    /// Eq. (44) solved for `qdd`.
    #[inline]
    fn forward_dynamics(&self, q: &Joints, dq: &Joints, tau: &Joints) -> Joints {
        let mut out = [0.0; MAX_DOF];
        out[0] = (tau[0] - self.half_mgl * q[0].sin() - self.damping * dq[0]) / self.inertia;
        out
    }

    fn mass_solve(&self, _q: &Joints, v: &Joints) -> Joints {
        let mut out = [0.0; MAX_DOF];
        out[0] = v[0] / self.inertia;
        out
    }

    fn mass_times(&self, _q: &Joints, v: &Joints) -> Joints {
        let mut out = [0.0; MAX_DOF];
        out[0] = self.inertia * v[0];
        out
    }

    /// `0.5 M dq^2 - 0.5 m g l cos q`: the potential of Eq. (44)'s gravity term
    /// (`d/dq (-0.5 m g l cos q) = 0.5 m g l sin q`).
    fn energy(&self, q: &Joints, dq: &Joints) -> f64 {
        0.5 * self.inertia * dq[0] * dq[0] - self.half_mgl * q[0].cos()
    }
}

/// 2x2 matrix, row major.
pub type Mat2 = [[f64; 2]; 2];

/// Two-link planar manipulator, paper Eqs. (47)-(48):
/// `M(q) qdd + C(q, dq) dq + G(q) + D dq = tau`, with point-mass links (no link inertia
/// terms, as in Eq. (48)) and angles measured from the horizontal (G uses cosines).
#[derive(Debug, Clone, PartialEq)]
pub struct TwoLink {
    /// `m1 lc1^2 + m2 (l1^2 + lc2^2)`: the constant part of `M11`.
    a: f64,
    /// `m2 l1 lc2`: the coupling coefficient in `M` and `C`.
    b: f64,
    /// `m2 lc2^2`: `M22`.
    c: f64,
    /// `(m1 lc1 + m2 l1) g`: the `cos q1` gravity coefficient.
    g1: f64,
    /// `m2 lc2 g`: the `cos(q1 + q2)` gravity coefficient.
    g2: f64,
    friction: [f64; 2],
}

impl TwoLink {
    pub fn new(p: &TwoLinkParams) -> TwoLink {
        TwoLink {
            a: p.m1 * p.lc1 * p.lc1 + p.m2 * (p.l1 * p.l1 + p.lc2 * p.lc2),
            b: p.m2 * p.l1 * p.lc2,
            c: p.m2 * p.lc2 * p.lc2,
            g1: (p.m1 * p.lc1 + p.m2 * p.l1) * p.gravity,
            g2: p.m2 * p.lc2 * p.gravity,
            friction: p.friction,
        }
    }

    /// `M(q)` of Eq. (48): `[[M11, M12], [M12, M22]]` with
    /// `M11 = m1 lc1^2 + m2 (l1^2 + lc2^2 + 2 l1 lc2 cos q2)`,
    /// `M12 = m2 l1 lc2 cos q2 + m2 lc2^2`, `M22 = m2 lc2^2`. Its determinant
    /// `m1 m2 lc1^2 lc2^2 + m2^2 l1^2 lc2^2 sin^2 q2` is positive for the positive masses
    /// and lengths that scenario validation enforces.
    pub fn mass_matrix(&self, q: &Joints) -> Mat2 {
        self.mass_matrix_from_cos(q[1].cos())
    }

    /// `C(q, dq)` of Eq. (48), with `h = m2 l1 lc2 sin q2`:
    /// `[[-h dq2, -h (dq1 + dq2)], [h dq1, 0]]`.
    pub fn coriolis(&self, q: &Joints, dq: &Joints) -> Mat2 {
        self.coriolis_from_sin(q[1].sin(), dq)
    }

    /// `G(q)` of Eq. (48):
    /// `[m1 lc1 g cos q1 + m2 g (lc2 cos(q1 + q2) + l1 cos q1), m2 g lc2 cos(q1 + q2)]`.
    pub fn gravity(&self, q: &Joints) -> [f64; 2] {
        let c12 = (q[0] + q[1]).cos();
        [self.g1 * q[0].cos() + self.g2 * c12, self.g2 * c12]
    }

    #[inline]
    fn mass_matrix_from_cos(&self, c2: f64) -> Mat2 {
        let m12 = self.b * c2 + self.c;
        [[self.a + 2.0 * self.b * c2, m12], [m12, self.c]]
    }

    #[inline]
    fn coriolis_from_sin(&self, s2: f64, dq: &Joints) -> Mat2 {
        let h = self.b * s2;
        [[-h * dq[1], -h * (dq[0] + dq[1])], [h * dq[0], 0.0]]
    }

    /// `M^-1 r` by Cramer's rule.
    #[inline]
    fn solve(m: &Mat2, r: [f64; 2]) -> Joints {
        let det = m[0][0] * m[1][1] - m[0][1] * m[1][0];
        let mut out = [0.0; MAX_DOF];
        out[0] = (m[1][1] * r[0] - m[0][1] * r[1]) / det;
        out[1] = (m[0][0] * r[1] - m[1][0] * r[0]) / det;
        out
    }
}

impl Dynamics for TwoLink {
    #[inline]
    fn dof(&self) -> usize {
        2
    }

    /// Solves `M qdd = tau - C dq - G - D dq` by Cramer's rule.
    #[inline]
    fn forward_dynamics(&self, q: &Joints, dq: &Joints, tau: &Joints) -> Joints {
        // One sin_cos of q2 serves both M and C.
        let (s2, c2) = q[1].sin_cos();
        let m = self.mass_matrix_from_cos(c2);
        let cm = self.coriolis_from_sin(s2, dq);
        let g = self.gravity(q);
        let r0 = tau[0] - (cm[0][0] * dq[0] + cm[0][1] * dq[1]) - g[0] - self.friction[0] * dq[0];
        let r1 = tau[1] - (cm[1][0] * dq[0] + cm[1][1] * dq[1]) - g[1] - self.friction[1] * dq[1];
        TwoLink::solve(&m, [r0, r1])
    }

    #[inline]
    fn mass_solve(&self, q: &Joints, v: &Joints) -> Joints {
        TwoLink::solve(&self.mass_matrix(q), [v[0], v[1]])
    }

    #[inline]
    fn mass_times(&self, q: &Joints, v: &Joints) -> Joints {
        let m = self.mass_matrix(q);
        let mut out = [0.0; MAX_DOF];
        out[0] = m[0][0] * v[0] + m[0][1] * v[1];
        out[1] = m[1][0] * v[0] + m[1][1] * v[1];
        out
    }

    /// Kinetic `0.5 dq^T M(q) dq` plus potential
    /// `(m1 lc1 + m2 l1) g sin q1 + m2 lc2 g sin(q1 + q2)`, whose gradient is `G(q)`.
    fn energy(&self, q: &Joints, dq: &Joints) -> f64 {
        let m = self.mass_matrix(q);
        let kinetic = 0.5
            * (m[0][0] * dq[0] * dq[0] + 2.0 * m[0][1] * dq[0] * dq[1] + m[1][1] * dq[1] * dq[1]);
        kinetic + self.g1 * q[0].sin() + self.g2 * (q[0] + q[1]).sin()
    }
}

/// The pendulum `qdd = -gravity_accel sin q - damping dq + u / g0`: Eq. (44) divided by
/// the inertia, with the paper's nominal inverse input gain `g0` in place of the inertia.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pendulum {
    pub params: PendulumParams,
}

impl Pendulum {
    pub fn new(params: &PendulumParams) -> Pendulum {
        Pendulum { params: *params }
    }
}

impl Dynamics for Pendulum {
    #[inline]
    fn dof(&self) -> usize {
        1
    }

    #[inline]
    fn forward_dynamics(&self, q: &Joints, dq: &Joints, tau: &Joints) -> Joints {
        let mut out = self.drift(q, dq);
        out[0] += tau[0] / self.params.g0;
        out
    }

    #[inline]
    fn drift(&self, q: &Joints, dq: &Joints) -> Joints {
        let p = &self.params;
        let mut out = [0.0; MAX_DOF];
        out[0] = -p.gravity_accel * q[0].sin() - p.damping * dq[0];
        out
    }

    #[inline]
    fn mass_solve(&self, _q: &Joints, v: &Joints) -> Joints {
        let mut out = [0.0; MAX_DOF];
        out[0] = v[0] / self.params.g0;
        out
    }

    #[inline]
    fn mass_times(&self, _q: &Joints, v: &Joints) -> Joints {
        let mut out = [0.0; MAX_DOF];
        out[0] = self.params.g0 * v[0];
        out
    }

    /// `g0 (0.5 dq^2 - gravity_accel cos q)`: the inertia `g0` times the energy per unit
    /// inertia.
    fn energy(&self, q: &Joints, dq: &Joints) -> f64 {
        let p = &self.params;
        p.g0 * (0.5 * dq[0] * dq[0] - p.gravity_accel * q[0].cos())
    }
}
