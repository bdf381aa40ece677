//! What every robot model offers, whatever computes it: a closed-form paper model
//! ([`crate::analytic`]) or a chain from a URDF ([`Robot`]). The plant integrates
//! [`Dynamics::forward_dynamics`] of its true model; the controller's law and observers
//! use the drift and the mass matrix of its nominal one.

use crate::robot::{Joints, MAX_DOF, Robot, cholesky_in_place, cholesky_solve, mass_times};

/// `M(q) qdd + h(q, dq) + friction(dq) = tau`: a model's forward dynamics and its mass
/// matrix. Every output is zero at index `>= dof`.
pub trait Dynamics: Send + Sync {
    /// Degrees of freedom; only entries `0..dof` of the joint arrays are used.
    fn dof(&self) -> usize;

    /// The joint acceleration for state `(q, dq)` under the applied joint torque `tau`
    /// (actuator plus external).
    fn forward_dynamics(&self, q: &Joints, dq: &Joints, tau: &Joints) -> Joints;

    /// The acceleration without torque, `f0(q, dq) = -M^-1 (h + friction)`.
    fn drift(&self, q: &Joints, dq: &Joints) -> Joints {
        self.forward_dynamics(q, dq, &[0.0; MAX_DOF])
    }

    /// `M(q)^-1 v`: the acceleration torque `v` alone gives.
    fn mass_solve(&self, q: &Joints, v: &Joints) -> Joints;

    /// `M(q) v`: the torque that gives acceleration `v` alone.
    fn mass_times(&self, q: &Joints, v: &Joints) -> Joints;

    /// Kinetic plus gravitational potential energy; conserved without friction and torque.
    fn energy(&self, q: &Joints, dq: &Joints) -> f64;
}

impl Dynamics for Robot {
    #[inline]
    fn dof(&self) -> usize {
        Robot::dof(self)
    }

    #[inline]
    fn forward_dynamics(&self, q: &Joints, dq: &Joints, tau: &Joints) -> Joints {
        Robot::forward_dynamics(self, q, dq, tau)
    }

    fn mass_solve(&self, q: &Joints, v: &Joints) -> Joints {
        let n = Robot::dof(self);
        let mut m = self.mass_matrix(q);
        cholesky_in_place(&mut m, n);
        let mut out = [0.0; MAX_DOF];
        out[..n].copy_from_slice(&v[..n]);
        cholesky_solve(&m, n, &mut out);
        out
    }

    fn mass_times(&self, q: &Joints, v: &Joints) -> Joints {
        mass_times(&self.mass_matrix(q), Robot::dof(self), v)
    }

    fn energy(&self, q: &Joints, dq: &Joints) -> f64 {
        Robot::energy(self, q, dq)
    }
}
