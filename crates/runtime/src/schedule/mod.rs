//! Who runs the loop, and when. A schedule is timing only: it asks the plant node for
//! the state, hands it to the transport, waits for the answer as its rule says, and
//! gives the node what arrived. Each is written once, generic over node and transport.
//!
//! - [`lockstep`]: deterministic; waits for the answer however long it takes.
//! - [`clocked`]: real time; ticks on absolute `CLOCK_MONOTONIC` times, with a deadline
//!   on every cycle.
//! - [`serve`]: the controller's side of either: answer each state as it comes.

pub mod clocked;
pub mod lockstep;
pub mod serve;

pub use clocked::Clocked;
pub use lockstep::Lockstep;

use crate::node::{CycleOutcome, PlantCycle};
use crate::transport::PlantPort;
use anyhow::Result;

/// How a schedule ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RunEnd {
    /// Cycles closed.
    pub cycles_run: u64,
    /// SIGINT/SIGTERM arrived before the last cycle.
    pub interrupted: bool,
    /// The node stopped the run, for this reason.
    pub stopped: Option<&'static str>,
    /// `CLOCK_MONOTONIC` ns when cycle 0 ran, and when the loop ended.
    pub started_ns: u64,
    pub ended_ns: u64,
}

/// Publishes what closing cycle `k` produced and counts it; `true` when the node
/// stopped the run there.
fn publish_closed(
    port: &mut impl PlantPort,
    closed: &CycleOutcome<'_>,
    k: u64,
    end: &mut RunEnd,
) -> Result<bool> {
    port.send_truth(&closed.truth)?;
    for event in closed.events {
        port.send_event(event)?;
    }
    end.cycles_run = k + 1;
    end.stopped = closed.stop;
    Ok(closed.stop.is_some())
}

/// Runs the whole of `node`'s run under `schedule` over `port`.
pub trait Schedule {
    fn run<N: PlantCycle, P: PlantPort>(&self, node: &mut N, port: &mut P) -> Result<RunEnd>;
}
