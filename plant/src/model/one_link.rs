//! One-link manipulator, paper Eq. (44):
//! `M qdd + 0.5 m g l sin q + b dq = tau`, with `M` the inertia and `b` the viscous damping
//! (the paper has `b = 1`).

use super::Dynamics;
use crate::Joints;
use scenario::OneLinkParams;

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

    /// `0.5 M dq^2 - 0.5 m g l cos q`: the potential of Eq. (44)'s gravity term
    /// (`d/dq (-0.5 m g l cos q) = 0.5 m g l sin q`).
    pub fn energy(&self, q: f64, dq: f64) -> f64 {
        0.5 * self.inertia * dq * dq - self.half_mgl * q.cos()
    }
}

impl Dynamics for OneLink {
    #[inline]
    fn dof(&self) -> usize {
        1
    }

    /// Eq. (44) solved for `qdd`.
    #[inline]
    fn acceleration(&self, q: &Joints, dq: &Joints, tau: &Joints, out: &mut Joints) {
        out[0] = (tau[0] - self.half_mgl * q[0].sin() - self.damping * dq[0]) / self.inertia;
    }
}
