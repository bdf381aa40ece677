//! Rigid-body dynamics of serial robot arms: the paper's closed-form models and any chain
//! loaded from URDF, behind one trait.
//!
//! - [`Dynamics`] is what a model offers (forward dynamics, drift, mass matrix products,
//!   energy); the plant integrates its true model through it and the controller inverts its
//!   nominal one.
//! - [`analytic`] has the paper's one-link and two-link arms and the pendulum in
//!   acceleration form, with their parameter types.
//! - [`urdf::load_file`] reads a URDF with `urdf-rs` and reduces it to a [`Robot`]: a
//!   serial chain of at most [`MAX_DOF`] revolute, continuous or prismatic joints on a
//!   fixed base (fixed joints folded into the bodies), or a one-line error naming the
//!   element it cannot express.
//! - [`Robot`] has the recursive Newton-Euler algorithm ([`Robot::inverse_dynamics`],
//!   [`Robot::bias`], [`Robot::gravity_torques`]), the composite rigid-body algorithm
//!   ([`Robot::mass_matrix`]), forward dynamics by the articulated-body algorithm and by a
//!   Cholesky solve of `M qdd = tau - h` ([`Robot::forward_dynamics`] uses the one measured
//!   faster), and the energies.
//! - [`spatial`] is the 6D vector algebra underneath, on nalgebra's fixed-size types.
//! - [`alloc_count`] counts allocations per thread, for the tests that prove no step
//!   allocates (here, in the plant and in the controller).
//!
//! Nothing here allocates after loading: joint vectors are [`Joints`] arrays whose entries
//! beyond the chain's `dof` are 0.0, as everywhere in the framework. Conventions and
//! sources: docs/DYNAMICS.md.

pub mod alloc_count;
pub mod analytic;
pub mod cost;
mod joint;
mod linalg;
mod model;
mod robot;
pub mod spatial;
pub mod urdf;
mod xml_depth;

pub use analytic::{OneLink, OneLinkParams, Pendulum, PendulumParams, TwoLink, TwoLinkParams};
pub use model::Dynamics;
pub use robot::{
    ChainError, DEFAULT_FRICTION_VELOCITY, Joint, JointKind, Joints, Limits, MAX_DOF, MassMatrix,
    Robot, STANDARD_GRAVITY, Scales, cholesky_in_place, cholesky_solve, inertia_tensor, mass_times,
};
pub use urdf::{Loaded, UrdfError, UrdfWarning};
