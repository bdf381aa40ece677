//! The orchestration layer: everything above the three processes.
//!
//! - [`offline`]: the in-process reference runner (plant and controller in one loop, no
//!   IPC): the result the lockstep run must match bit for bit, and the loop's speed limit.
//! - [`supervisor`]: starts monitor, controller and plant for one run, injects faults,
//!   propagates failures and cleans up.
//! - [`faults`]: the `--fault` schedule.
//! - [`runs`]: run ids and output directories.
//! - [`bench`]: the latency baselines (shared cache line, raw iceoryx2, Unix socket).
//! - [`compare`]: the controller comparison and the SMDOB rate sweep (`hil compare`).

pub mod bench;
pub mod compare;
pub mod fault_report;
pub mod faults;
pub mod offline;
pub mod runs;
pub mod supervisor;
