//! How an experiment is carried out, above the three processes.
//!
//! - [`experiment`]: one run as a user asks for it (scenario, controller, mode, faults,
//!   real-time knobs), validated before anything starts, then carried out.
//! - [`supervisor`]: starts monitor, controller and plant with their typed arguments,
//!   injects faults, propagates failures and cleans up.
//! - [`inprocess`]: the same nodes in one thread (the reference a lockstep run equals).
//! - [`external`]: a controller that is not built in (a command, or started by hand).
//! - [`faults`], [`fault_report`]: the `--fault` schedule and the report on it.
//! - [`run_dir`]: run ids and output directories.
//! - [`two_host`], [`netfaults`]: one host's side of a two-host run (the bridge in the
//!   plan, the network's share in the summary) and the network's faults; [`netns`]: two
//!   such hosts on one machine (network namespaces), for the benchmark.

mod children;
pub mod experiment;
pub mod external;
mod fallback_summary;
pub mod fault_report;
pub mod faults;
pub mod inprocess;
mod logs;
pub mod netfaults;
pub mod netns;
pub mod overrides;
pub mod pause;
mod processes_file;
pub mod replay;
pub mod run_dir;
mod run_end;
pub mod supervisor;
mod transport_check;
pub mod two_host;
