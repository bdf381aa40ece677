//! The simulated robot (pure logic, no IPC): the true rigid-body model, the external
//! disturbance d(t), a fixed-step RK4 integrator, actuator saturation and the brake.
//!
//! [`Plant::step_period`] is the single function that advances the physics by one control
//! period; the in-process reference runner and the lockstep plant process both call it, so
//! their trajectories are bit-identical. Nothing called per cycle allocates: joint vectors
//! are fixed arrays ([`Joints`]) whose entries beyond the model's `dof` stay 0.0.

pub mod cycle;
pub mod disturbance;
pub mod integrator;
pub mod model;
mod plant;
pub mod safety;

pub use disturbance::Disturbance;
pub use integrator::rk4_step;
pub use model::{Dynamics, Model, OneLink, TwoLink, build};
pub use plant::Plant;

/// The most joints a plant may have (same constant as the scenario and the messages).
pub const MAX_DOF: usize = scenario::MAX_DOF;

/// One value per joint; entries at index `>= dof` are unused and kept at 0.0.
pub type Joints = [f64; MAX_DOF];
