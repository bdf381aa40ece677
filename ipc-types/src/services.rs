//! Service names and quality of service. Every name carries the run id, and every run
//! gets its own iceoryx2 prefix, so two runs (or two tests) on one machine never meet.

/// Longest accepted run id; keeps shared-memory file names well under NAME_MAX.
pub const MAX_RUN_ID_LEN: usize = 48;

/// Samples the monitor's subscribers can queue. At 10 kHz that is 1.6 s of slack, far
/// above the monitor's drain gaps on a loaded 2-core machine (docs/REALTIME.md, "Costs
/// behind the defaults").
pub const MONITOR_BUFFER: usize = 16_384;
/// Batches the monitor's batch subscribers can queue: the same cycles as
/// [`MONITOR_BUFFER`], [`crate::messages::BATCH`] to a sample.
pub const MONITOR_BATCH_BUFFER: usize = MONITOR_BUFFER / crate::messages::BATCH;
/// States the controller can queue: it answers them in order, so after a stall the
/// queued ones are answered late and the plant rejects them as stale.
pub const CONTROLLER_STATE_BUFFER: usize = 4;
/// Torques the plant can queue between two cycles (stale ones are drained and counted).
pub const PLANT_TORQUE_BUFFER: usize = 16;
/// Announcements kept for late joiners (history), e.g. a monitor restarted mid-run.
pub const CONTROL_HISTORY: usize = 8;

// Every process opens every service with these limits (`open_or_create`), so whichever
// process comes first creates it and every later request is met. A foreign process must
// ask for the same: iceoryx2 refuses to open a service created with smaller limits.
/// Publishers per pub-sub service.
pub const MAX_PUBLISHERS: usize = 4;
/// Subscribers per pub-sub service.
pub const MAX_SUBSCRIBERS: usize = 4;
/// Nodes per service (pub-sub and event).
pub const MAX_NODES: usize = 8;
/// Samples a subscriber may hold at once.
pub const SUBSCRIBER_MAX_BORROWED_SAMPLES: usize = 2;
/// Samples a publisher may have loaned at once (one preloaned, one being written).
pub const PUBLISHER_MAX_LOANED_SAMPLES: usize = 2;
/// Notifiers per wake-up event service.
pub const MAX_NOTIFIERS: usize = 4;
/// Listeners per wake-up event service.
pub const MAX_LISTENERS: usize = 4;

/// How a run's pub-sub services treat a full subscriber queue; it depends on the mode, and
/// every process of a run must ask for the same (`safe_overflow` must match to open).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct DeliveryQos {
    /// A full queue drops its oldest sample (iceoryx2's safe overflow) ...
    pub safe_overflow: bool,
    /// ... or makes the publisher retry until the sample is delivered.
    pub retry_until_delivered: bool,
    /// Cycles the plant's truths and the controller's telemetry are sent in at once: 1
    /// sends each at once on `truth` and `telemetry`; more sends up to this many in one
    /// sample on `truth.batch` and `telemetry.batch`.
    pub monitor_batch: usize,
}

/// Lockstep: nothing may be lost, a full monitor queue makes the sender wait.
/// Its monitoring streams travel in batches: nothing waits for them, and the monitor's
/// per-sample cost was the largest part of what it cost the loop.
pub const LOCKSTEP_DELIVERY: DeliveryQos = DeliveryQos {
    safe_overflow: false,
    retry_until_delivered: true,
    monitor_batch: crate::messages::BATCH,
};
/// Real time: the loop never waits for the monitor; a full queue drops (counted as lost).
/// Each cycle's truth and telemetry go out at once, so the monitor and a live view see
/// a fault the cycle it happens.
pub const REALTIME_DELIVERY: DeliveryQos = DeliveryQos {
    safe_overflow: true,
    retry_until_delivered: false,
    monitor_batch: 1,
};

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
    /// plant -> monitor in lockstep: truths in batches
    TruthBatch,
    /// controller -> monitor in lockstep: telemetry in batches (a controller may also
    /// send it one by one on `Telemetry`)
    TelemetryBatch,
    /// plant, controller, supervisor -> monitor
    Events,
    /// everyone -> everyone: hello, goodbye, run end
    Control,
}

impl Topic {
    pub const ALL: [Topic; 8] = [
        Topic::State,
        Topic::Torque,
        Topic::Truth,
        Topic::Telemetry,
        Topic::TruthBatch,
        Topic::TelemetryBatch,
        Topic::Events,
        Topic::Control,
    ];

    /// The payload type carried on this topic (its Rust name in [`crate::messages`]).
    pub fn payload(self) -> &'static str {
        match self {
            Topic::State => "State",
            Topic::Torque => "Torque",
            Topic::Truth => "Truth",
            Topic::Telemetry => "Telemetry",
            Topic::TruthBatch => "TruthBatch",
            Topic::TelemetryBatch => "TelemetryBatch",
            Topic::Events => "Event",
            Topic::Control => "Announce",
        }
    }

    /// Samples kept for late joiners: announcements only (a monitor restarted mid-run
    /// still learns who is there); a late state or torque is worthless.
    pub fn history_size(self) -> usize {
        if self == Topic::Control {
            CONTROL_HISTORY
        } else {
            0
        }
    }

    /// The most samples a subscriber of this topic may queue (the service's setting):
    /// a batch holds many cycles, so its queue is that much shorter.
    pub fn max_buffer(self) -> usize {
        match self {
            Topic::TruthBatch | Topic::TelemetryBatch => MONITOR_BATCH_BUFFER,
            _ => MONITOR_BUFFER,
        }
    }

    pub fn as_str(self) -> &'static str {
        match self {
            Topic::State => "state",
            Topic::Torque => "torque",
            Topic::Truth => "truth",
            Topic::Telemetry => "telemetry",
            Topic::TruthBatch => "truth.batch",
            Topic::TelemetryBatch => "telemetry.batch",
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
    pub const ALL: [Wake; 2] = [Wake::StateReady, Wake::TorqueReady];

    /// The pub-sub topic whose samples this event announces.
    pub fn topic(self) -> Topic {
        match self {
            Wake::StateReady => Topic::State,
            Wake::TorqueReady => Topic::Torque,
        }
    }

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
