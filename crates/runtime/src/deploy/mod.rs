//! One deployment layer: how a loop is laid out ([`LoopSpec`]: schedule, transport,
//! placement) and the one place that sets it up and runs it. The plant's side is
//! [`run_plant`] (real-time knobs, link, ports, handshake, schedule, end of run), the
//! controller's [`serve_controller`] (watching its plant with [`PlantWatch`]); the in-process runner and the bench run
//! [`LoopSpec::run_schedule`] over ports of their own.
//!
//! Adding a transport: a [`crate::transport`] module with its two ends (`PlantPort`,
//! `ControllerPort`), a [`Transport`] variant, and its arm in [`plant::PlantEnd`] and
//! [`controller::ControllerEnd`] (how the ends meet at start-up). The monitoring streams
//! (truth, telemetry, events, announcements) stay on iceoryx2 whatever carries the loop.

mod controller;
mod plant;
mod plant_watch;
mod socket;

pub use controller::{ControllerEnd, ControllerRun, ControllerSetup, serve_controller};
pub use plant::{PlantEnd, PlantRun, PlantSetup, run_plant};
pub use plant_watch::{PlantGone, PlantWatch};
pub use socket::socket_path;

use crate::mode::Mode;
use crate::node::PlantCycle;
use crate::schedule::{Clocked, Lockstep, RunEnd, Schedule};
use crate::transport::PlantPort;
use anyhow::Result;
use clap::ValueEnum;
use serde::{Deserialize, Serialize};
use std::time::Duration;

/// What carries a cycle's state and torque between the plant and the controller.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, ValueEnum, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Transport {
    /// iceoryx2 zero-copy shared memory (the default).
    #[default]
    Iceoryx2,
    /// A Unix-domain socket carrying the messages' bytes.
    Uds,
    /// The controller called in place, in the plant's thread (direct calls).
    Local,
}

impl Transport {
    pub fn as_str(self) -> &'static str {
        match self {
            Transport::Iceoryx2 => "iceoryx2",
            Transport::Uds => "uds",
            Transport::Local => "local",
        }
    }
}

impl std::fmt::Display for Transport {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

/// Where the plant and the controller run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Placement {
    /// One thread: the controller is called in place (the [`Transport::Local`] loop).
    InProcess,
    /// Two threads of one process (the bench's iceoryx2 `local` service row).
    Threads,
    /// Two processes.
    Processes,
}

/// How one loop is laid out: its schedule, what carries its messages, where its two
/// sides run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct LoopSpec {
    pub mode: Mode,
    pub transport: Transport,
    pub placement: Placement,
}

impl LoopSpec {
    /// The loop of a run's processes: the plant's process calls the controller in place
    /// over [`Transport::Local`], otherwise plant and controller are two processes.
    pub fn of_run(mode: Mode, transport: Transport) -> LoopSpec {
        LoopSpec {
            mode,
            transport,
            placement: match transport {
                Transport::Local => Placement::InProcess,
                Transport::Iceoryx2 | Transport::Uds => Placement::Processes,
            },
        }
    }

    /// Runs `node`'s whole run over `port` under this spec's schedule.
    pub fn run_schedule<N: PlantCycle, P: PlantPort>(
        &self,
        timing: &ScheduleTiming,
        node: &mut N,
        port: &mut P,
    ) -> Result<RunEnd> {
        match self.mode {
            Mode::Lockstep => Lockstep {
                timeout: timing.lockstep_timeout,
            }
            .run(node, port),
            Mode::Realtime => timing.clocked.run(node, port),
        }
    }
}

/// The schedules' settings: lockstep's bound on a missing answer, the clocked ticks'.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ScheduleTiming {
    pub lockstep_timeout: Duration,
    pub clocked: Clocked,
}

impl ScheduleTiming {
    /// No bound on an answer (the in-process loop, whose answer is always there).
    pub fn unbounded() -> ScheduleTiming {
        ScheduleTiming {
            lockstep_timeout: Duration::MAX,
            clocked: Clocked::default(),
        }
    }
}
