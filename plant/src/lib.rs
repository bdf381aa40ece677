//! The simulated robot (pure logic, no IPC): the true rigid-body model, the external
//! disturbance d(t), a fixed-step RK4 integrator, actuator saturation and the brake.
//!
//! [`PlantNode`] is the simulated robot's side of a control cycle (the decision on the
//! torque that arrived and the integration of the period) under every schedule and
//! transport; [`Plant`] is the physics it integrates. [`RobotNode`] is the same side for
//! a robot the framework does not simulate ([`Robot`]: a driver's read-state and
//! write-torque). Both decide a cycle with [`CycleJudge`]. Nothing called per cycle
//! allocates: joint vectors are fixed arrays ([`Joints`]) whose entries beyond the
//! model's `dof` stay 0.0.

pub mod disturbance;
pub mod integrator;
mod judge;
mod misses;
pub mod model;
mod node;
mod plant;
mod robot;
pub mod safety;

pub use disturbance::Disturbance;
pub use integrator::rk4_step;
pub use judge::{Acted, CycleJudge, Verdict};
pub use model::{Dynamics, Model, OneLink, TwoLink, build};
pub use node::PlantNode;
pub use plant::Plant;
pub use robot::{Robot, RobotCommand, RobotNode, RobotTruth};

/// The most joints a plant may have: the message contract's.
pub use ipc_types::MAX_DOF;

/// One value per joint; entries at index `>= dof` are unused and kept at 0.0.
pub type Joints = [f64; MAX_DOF];
