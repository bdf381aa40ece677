//! The loop's client side over a C ABI, for controllers and robots written in C, C++ or any
//! language with a C FFI: one implementation of the wire (docs/CONTRACT.md), the built-in
//! controller's own ports, waits and plant watch, behind a small set of `hil_*` calls
//! declared in `include/hil_client.h` (which includes `hil_contract.h` for the message
//! structs).
//!
//! - [`status`]: every call returns an `int` status ([`status::HilStatus`]); the
//!   message is `hil_last_error()`; nothing unwinds across the ABI.
//! - [`controller`]: a controller joined to a run (open, wait for a state, send,
//!   close).
//! - [`plant`]: a robot (a driver's read-state and write-torque callbacks) run as the
//!   run's plant, under the built-in plant's deadlines and safety policy.
//! - [`contract`]: the contract the library was built with, as JSON.
//! - [`scenario`]: the scenario as plain data, its reference and nominal model
//!   evaluated by the project's code.
//!
//! Handles are opaque, created and freed by the library; one thread uses a handle at a
//! time. Waiting and sending allocate nothing.

pub mod contract;
pub mod controller;
pub mod plant;
pub mod scenario;
pub mod status;

pub use controller::HilController;
pub use plant::{HilRobot, HilRobotCommand, HilRobotTruth};
pub use scenario::HilScenario;
pub use status::HilStatus;
