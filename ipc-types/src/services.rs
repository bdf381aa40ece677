//! Service names and quality of service. Every name carries the run id, and every run
//! gets its own iceoryx2 prefix, so two runs (or two tests) on one machine never meet.

/// Longest accepted run id; keeps shared-memory file names well under NAME_MAX.
pub const MAX_RUN_ID_LEN: usize = 48;

/// Samples the monitor's subscribers can queue. At 10 kHz that is 1.6 s of slack, far
/// above the 5-10 ms drain gaps measured on a loaded 2-core machine.
pub const MONITOR_BUFFER: usize = 16_384;
/// States the controller can queue: it answers them in order, so after a stall the
/// queued ones are answered late and the plant rejects them as stale.
pub const CONTROLLER_STATE_BUFFER: usize = 4;
/// Torques the plant can queue between two cycles (stale ones are drained and counted).
pub const PLANT_TORQUE_BUFFER: usize = 16;
/// Announcements kept for late joiners (history), e.g. a monitor restarted mid-run.
pub const CONTROL_HISTORY: usize = 8;

/// The pub-sub topics of a run, in data-path order.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Topic {
    /// plant -> controller, monitor
    State,
    /// controller -> plant, monitor
    Torque,
    /// plant -> monitor (ground truth, never to the controller)
    Truth,
    /// controller -> monitor
    Telemetry,
    /// plant, controller, supervisor -> monitor
    Events,
    /// everyone -> everyone: hello, goodbye, run end
    Control,
}

impl Topic {
    pub fn as_str(self) -> &'static str {
        match self {
            Topic::State => "state",
            Topic::Torque => "torque",
            Topic::Truth => "truth",
            Topic::Telemetry => "telemetry",
            Topic::Events => "events",
            Topic::Control => "control",
        }
    }
}

/// Wake-up event services paired with the pub-sub topics that sleepers wait on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Wake {
    /// The plant published a state (the controller may sleep on it).
    StateReady,
    /// The controller published a torque (the plant may sleep on it).
    TorqueReady,
}

impl Wake {
    pub fn as_str(self) -> &'static str {
        match self {
            Wake::StateReady => "state.wake",
            Wake::TorqueReady => "torque.wake",
        }
    }
}

/// `hil/<run-id>/<topic>`.
pub fn service_name(run_id: &str, topic: &str) -> String {
    format!("hil/{run_id}/{topic}")
}

/// The iceoryx2 file prefix of a run: `hil_<run-id>_`. Its files in `/dev/shm` and
/// `/tmp/iceoryx2` are this run's alone, which is what lets stale ones be found.
pub fn run_prefix(run_id: &str) -> String {
    format!("hil_{run_id}_")
}

/// Checks a run id: 1 to 48 characters of `[A-Za-z0-9_-]`.
pub fn validate_run_id(run_id: &str) -> Result<(), String> {
    if run_id.is_empty() || run_id.len() > MAX_RUN_ID_LEN {
        return Err(format!(
            "run id `{run_id}` must be 1 to {MAX_RUN_ID_LEN} characters long"
        ));
    }
    match run_id
        .chars()
        .find(|c| !(c.is_ascii_alphanumeric() || *c == '_' || *c == '-'))
    {
        Some(c) => Err(format!(
            "run id `{run_id}` contains `{c}`; use only letters, digits, `_` and `-`"
        )),
        None => Ok(()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_carry_the_run_id() {
        assert_eq!(service_name("r1", Topic::State.as_str()), "hil/r1/state");
        assert_ne!(service_name("a", "state"), service_name("b", "state"));
        assert_eq!(run_prefix("r1"), "hil_r1_");
    }

    #[test]
    fn run_ids_are_checked() {
        assert!(validate_run_id("run-2026_01").is_ok());
        assert!(validate_run_id("").is_err());
        assert!(validate_run_id("a/b").unwrap_err().contains('/'));
        assert!(validate_run_id(&"x".repeat(49)).is_err());
    }
}
