//! The controller: reference trajectory, nominal model, the tracking law of paper Eq. (8)
//! and the disturbance observers it can be combined with (the paper's SMDOB and others
//! for comparison), listed in one [`registry`]. No IPC here: [`ControllerNode`] answers
//! one state per cycle, whatever transport carried it.
//!
//! Every per-sample function works on fixed arrays ([`Joints`]) and never allocates.
//! The controller knows only the scenario's `[controller]` section (its nominal model and
//! gains), never the true plant; the one exception is [`conditions`], a load-time sanity
//! check that reads the disturbance signal to estimate a gain bound.

pub mod conditions;
mod controller;
pub mod cost;
pub mod cycle;
pub mod gains;
pub mod law;
mod node;
pub mod nominal;
pub mod observer;
pub mod registry;
pub mod trajectory;

#[cfg(test)]
mod testkit;

pub use controller::Controller;
pub use cycle::{ControlOutput, Cycle, ObserverLaw};
pub use gains::Gains;
pub use law::{LawOutput, tracking_law};
pub use node::ControllerNode;
pub use nominal::Nominal;
pub use observer::Observer;
pub use registry::{ControllerError, warnings};
pub use trajectory::Reference;

/// The most joints a controller handles: the message contract's.
pub use ipc_types::MAX_DOF;

/// One value per joint; entries at and beyond the model's `dof` are 0.0.
pub type Joints = [f64; MAX_DOF];
