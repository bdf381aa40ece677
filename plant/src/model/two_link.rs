//! Two-link planar manipulator, paper Eqs. (47)-(48):
//! `M(q) qdd + C(q, dq) dq + G(q) + D dq = tau`, with point-mass links (no link inertia
//! terms, as in Eq. (48)) and angles measured from the horizontal (G uses cosines).

use super::Dynamics;
use crate::Joints;
use scenario::TwoLinkParams;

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
    /// `M12 = m2 l1 lc2 cos q2 + m2 lc2^2`, `M22 = m2 lc2^2`.
    pub fn mass_matrix(&self, q: &Joints) -> [[f64; 2]; 2] {
        mass_matrix_from_cos(self, q[1].cos())
    }

    /// `C(q, dq)` of Eq. (48), with `h = m2 l1 lc2 sin q2`:
    /// `[[-h dq2, -h (dq1 + dq2)], [h dq1, 0]]`.
    pub fn coriolis(&self, q: &Joints, dq: &Joints) -> [[f64; 2]; 2] {
        coriolis_from_sin(self, q[1].sin(), dq)
    }

    /// `G(q)` of Eq. (48):
    /// `[m1 lc1 g cos q1 + m2 g (lc2 cos(q1 + q2) + l1 cos q1), m2 g lc2 cos(q1 + q2)]`.
    pub fn gravity(&self, q: &Joints) -> [f64; 2] {
        let c12 = (q[0] + q[1]).cos();
        [self.g1 * q[0].cos() + self.g2 * c12, self.g2 * c12]
    }

    /// Kinetic `0.5 dq^T M(q) dq` plus potential
    /// `(m1 lc1 + m2 l1) g sin q1 + m2 lc2 g sin(q1 + q2)`, whose gradient is `G(q)`.
    pub fn energy(&self, q: &Joints, dq: &Joints) -> f64 {
        let m = self.mass_matrix(q);
        let kinetic = 0.5
            * (m[0][0] * dq[0] * dq[0] + 2.0 * m[0][1] * dq[0] * dq[1] + m[1][1] * dq[1] * dq[1]);
        kinetic + self.g1 * q[0].sin() + self.g2 * (q[0] + q[1]).sin()
    }
}

#[inline]
fn mass_matrix_from_cos(m: &TwoLink, c2: f64) -> [[f64; 2]; 2] {
    let m12 = m.b * c2 + m.c;
    [[m.a + 2.0 * m.b * c2, m12], [m12, m.c]]
}

#[inline]
fn coriolis_from_sin(m: &TwoLink, s2: f64, dq: &Joints) -> [[f64; 2]; 2] {
    let h = m.b * s2;
    [[-h * dq[1], -h * (dq[0] + dq[1])], [h * dq[0], 0.0]]
}

impl Dynamics for TwoLink {
    #[inline]
    fn dof(&self) -> usize {
        2
    }

    /// Solves `M qdd = tau - C dq - G - D dq` by Cramer's rule. `det M =
    /// m1 m2 lc1^2 lc2^2 + m2^2 l1^2 lc2^2 sin^2 q2 > 0` for the positive masses and lengths
    /// that validation enforces, so the division is safe.
    #[inline]
    fn acceleration(&self, q: &Joints, dq: &Joints, tau: &Joints, out: &mut Joints) {
        // One sin_cos of q2 serves both M and C.
        let (s2, c2) = q[1].sin_cos();
        let m = mass_matrix_from_cos(self, c2);
        let cm = coriolis_from_sin(self, s2, dq);
        let g = self.gravity(q);
        let r0 = tau[0] - (cm[0][0] * dq[0] + cm[0][1] * dq[1]) - g[0] - self.friction[0] * dq[0];
        let r1 = tau[1] - (cm[1][0] * dq[0] + cm[1][1] * dq[1]) - g[1] - self.friction[1] * dq[1];
        let det = m[0][0] * m[1][1] - m[0][1] * m[1][0];
        out[0] = (m[1][1] * r0 - m[0][1] * r1) / det;
        out[1] = (m[0][0] * r1 - m[1][0] * r0) / det;
    }
}
