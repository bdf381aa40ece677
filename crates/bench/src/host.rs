//! The host's own floor, measured beside every real-time run: what this machine gives a
//! perfect real-time thread on the same cores, right before and right after the loop.
//!
//! - [`cyclictest`] (rt-tests): two SCHED_FIFO threads, one per core, sleeping to an
//!   absolute timer at the loop's period, as the plant does. Its wake-ups later than the
//!   loop's deadline are the misses a sleeping loop must expect from the host alone.
//! - [`probe_gaps`]: a pinned SCHED_FIFO thread per core that only reads the clock. A
//!   gap between two reads is time the thread did not run. A hypervisor preempts busy
//!   vCPUs more than idle ones, so a spinning probe sees more stalls than a sleeping
//!   loop suffers: an upper bound beside cyclictest, not the floor of the misses.
//! - The same probe estimates the floor of the loop's tail ([`PauseFloor`]): a hop that
//!   lands on a core while the host has paused it waits out the rest of the pause.
//!
//! The bench installs nothing: without `cyclictest` on `PATH` its rows say how to get
//! it and are marked not measured.

mod cyclictest;
mod floor_plan;
mod gap_probe;
mod pause_floor;
mod window;

pub use self::cyclictest::{CyclictestRun, INSTALL_HINT, cyclictest, cyclictest_version};
pub use self::floor_plan::FloorPlan;
pub use self::gap_probe::{CoreGaps, GapProbe, probe_gaps};
pub use self::pause_floor::PauseFloor;
pub use self::window::{HostFloor, HostWindow};
use serde::Serialize;

/// Cores the loop runs on (plant, controller), and so the cores the floor is measured on.
pub const CORES: [usize; 2] = [crate::PARENT_CPU, crate::PEER_CPU];
/// A clock gap this long is a stall: the threshold the loop's own processes use.
pub const STALL_US: f64 = runtime::wait::STALL_NS as f64 / 1e3;
/// A measurement that needs a tool which may be missing.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(untagged)]
pub enum Measured<T> {
    Measured(T),
    NotMeasured { not_measured: String },
}

impl<T> Measured<T> {
    pub fn get(&self) -> Option<&T> {
        match self {
            Measured::Measured(t) => Some(t),
            Measured::NotMeasured { .. } => None,
        }
    }
}

#[cfg(test)]
mod tests;
