//! How a run is paced: lockstep or clocked real time. The node code, the schedules and
//! the reports all need it; none of them needs the command line it is parsed from.

use crate::link::Delivery;
use clap::ValueEnum;
use serde::{Deserialize, Serialize};

/// How the plant paces the loop.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Mode {
    /// Deterministic, as fast as the IPC allows: the plant waits for each torque.
    Lockstep,
    /// Paced by the clock at the scenario rate, with a deadline on every cycle.
    Realtime,
}

impl Mode {
    pub fn as_str(self) -> &'static str {
        match self {
            Mode::Lockstep => "lockstep",
            Mode::Realtime => "realtime",
        }
    }

    /// How the monitoring streams behave in this mode.
    pub fn delivery(self) -> Delivery {
        match self {
            Mode::Lockstep => Delivery::Lossless,
            Mode::Realtime => Delivery::DropWhenFull,
        }
    }

    /// The hybrid wait's spin past the start of a wait: as configured in real time; in
    /// lockstep at least [`LOCKSTEP_SPIN_NS`].
    pub fn hybrid_spin_ns(self, configured_ns: u64) -> u64 {
        match self {
            Mode::Lockstep => configured_ns.max(LOCKSTEP_SPIN_NS),
            Mode::Realtime => configured_ns,
        }
    }
}

/// In lockstep the answer is due at once, so a hybrid wait spins this long before it
/// sleeps: long enough to ride out the monitor taking the waiter's core (it drains a
/// batch of cycles at a time; a sleep there costs a kernel wake-up per cycle that follows
/// it, docs/REALTIME.md "Costs behind the defaults"), short enough that a slow or
/// stalled peer lets it sleep.
pub const LOCKSTEP_SPIN_NS: u64 = 2_000_000;
