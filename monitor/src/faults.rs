//! The `faults` group of `summary.json`, typed: what the monitor saw itself (a lost
//! plant, cycles recorded without the controller's telemetry) and, after a run with
//! injected faults, the supervisor's report (who detected each fault and when, the safe
//! reaction, re-arms, re-convergence).

use ipc_types::messages::{EventKind, Process};
use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Faults {
    /// How the plant was lost (died, silent, interrupted), if it was.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub plant_lost: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cycles_without_telemetry: Option<u64>,
    #[serde(flatten, default, skip_serializing_if = "Option::is_none")]
    pub injection: Option<InjectionReport>,
}

/// The report on the faults the supervisor injected.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct InjectionReport {
    pub injected: Vec<InjectedFaultReport>,
    /// Every fault that needs detecting was detected.
    pub all_detected: bool,
    pub max_detection_us: f64,
    pub brake_engagements: u64,
    pub rearms: Vec<Rearm>,
    /// RMS e1 over the last quarter within 3x of the fault-free run's (after a restart).
    pub reconverged: Option<bool>,
    pub tracking_after_recovery: Option<TrackingAfterRecovery>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct InjectedFaultReport {
    pub index: usize,
    /// `kill`, `stop` or `restart`.
    pub action: String,
    pub process: Process,
    pub at_s: f64,
    pub pid: u32,
    /// The plant cycle when it was carried out.
    pub cycle: u64,
    pub detection_required: bool,
    pub detected: Option<Response>,
    pub safe_reaction: Option<Response>,
    /// A fault of the network between two hosts: how it was carried out and how the
    /// link and the plant came back.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub network: Option<NetworkFaultDetail>,
}

/// What a network fault did beyond its detection and the brake.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct NetworkFaultDetail {
    /// `nftables`, `netem` or `emulated in the bridge`.
    pub mechanism: String,
    pub duration_s: f64,
    /// The plant-side bridge stopped hearing its peer, and heard it again.
    pub link_lost: Option<Response>,
    pub link_restored: Option<Response>,
    /// The plant re-armed after the link came back.
    pub rearmed: Option<Response>,
    /// Packets the kernel dropped into and out of the plant's host.
    pub dropped_in: Option<u64>,
    pub dropped_out: Option<u64>,
}

/// The first event that answered a fault.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Response {
    pub by: Process,
    pub event: EventKind,
    pub cycle: u64,
    pub after_cycles: i64,
    pub after_us: f64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Rearm {
    pub cycle: u64,
    pub stamp_ns: u64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrackingAfterRecovery {
    pub rms_e1_last_quarter: Vec<f64>,
    pub fault_free_rms_e1_last_quarter: Vec<f64>,
}
