//! What the supervisor starts besides the built-in binaries: a controller of the user's
//! (a command, or one started by hand), or the controller called in place, and a plant
//! command in place of the `plant` binary.

use runtime::cli::ControllerArgs;
use runtime::realtime::RealtimeRequest;
use std::time::Duration;

/// A plant that is not built in: `argv` started with the run's parameters in `env` (the
/// client library reads them, and applies the real-time knobs itself).
#[derive(Debug, Clone)]
pub struct PlantCommand {
    pub argv: Vec<String>,
    pub env: Vec<(String, String)>,
}

/// Who answers the plant: the built-in controller, the user's command in its place, or
/// a process started by hand (docs/CONTRACT.md).
#[derive(Debug, Clone)]
pub enum ControllerPlan {
    /// The `controller` binary with its typed arguments.
    Builtin(ControllerArgs),
    /// `argv` started with the run's parameters in `env`; the real-time knobs are
    /// applied to its process from outside.
    Command {
        argv: Vec<String>,
        env: Vec<(String, String)>,
        realtime: RealtimeRequest,
    },
    /// Nothing is started: the run waits up to `timeout` for a controller's hello and
    /// prints the environment to start it with.
    ByHand {
        env: Vec<(String, String)>,
        timeout: Duration,
    },
    /// Nothing is started: the plant calls the controller in place (`--transport local`)
    /// and announces it from its own process.
    InPlant,
}
