//! The true robot model: the scenario's `[plant.model]` with its true parameters, one of
//! the models of the `dynamics` crate, solved for the joint acceleration under the total
//! generalized torque `tau = u + d(t)`.

pub mod cost;

pub use dynamics::{Dynamics, OneLink, TwoLink};

use crate::Joints;
use scenario::ModelConfig;

/// One of the supported models. An enum rather than a `Box<dyn Dynamics>` so that the
/// per-stage call in the integrator is a predictable branch the compiler can inline.
/// The URDF chain, with the scenario's gravity and scale factors, is boxed (it holds up
/// to seven bodies) so the enum stays small.
#[derive(Debug, Clone, PartialEq)]
pub enum Model {
    OneLink(OneLink),
    TwoLink(TwoLink),
    Urdf(Box<dynamics::Robot>),
}

/// Builds the model a scenario describes (the scenario is assumed validated).
pub fn build(model: &ModelConfig) -> Model {
    match model {
        ModelConfig::OneLink(p) => Model::OneLink(OneLink::new(p)),
        ModelConfig::TwoLink(p) => Model::TwoLink(TwoLink::new(p)),
        ModelConfig::Urdf(u) => Model::Urdf(Box::new(u.robot())),
    }
}

impl Dynamics for Model {
    #[inline]
    fn dof(&self) -> usize {
        match self {
            Model::OneLink(m) => m.dof(),
            Model::TwoLink(m) => m.dof(),
            Model::Urdf(m) => Dynamics::dof(m.as_ref()),
        }
    }

    #[inline]
    fn forward_dynamics(&self, q: &Joints, dq: &Joints, tau: &Joints) -> Joints {
        match self {
            Model::OneLink(m) => m.forward_dynamics(q, dq, tau),
            Model::TwoLink(m) => m.forward_dynamics(q, dq, tau),
            Model::Urdf(m) => m.forward_dynamics(q, dq, tau),
        }
    }

    fn mass_solve(&self, q: &Joints, v: &Joints) -> Joints {
        match self {
            Model::OneLink(m) => m.mass_solve(q, v),
            Model::TwoLink(m) => m.mass_solve(q, v),
            Model::Urdf(m) => m.mass_solve(q, v),
        }
    }

    fn mass_times(&self, q: &Joints, v: &Joints) -> Joints {
        match self {
            Model::OneLink(m) => m.mass_times(q, v),
            Model::TwoLink(m) => m.mass_times(q, v),
            Model::Urdf(m) => m.mass_times(q, v),
        }
    }

    /// Total mechanical energy (kinetic plus gravitational potential); conserved when
    /// friction, actuator torque and disturbance are all zero.
    fn energy(&self, q: &Joints, dq: &Joints) -> f64 {
        match self {
            Model::OneLink(m) => m.energy(q, dq),
            Model::TwoLink(m) => m.energy(q, dq),
            Model::Urdf(m) => m.energy(q, dq),
        }
    }
}
