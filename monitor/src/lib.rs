//! The monitor's pure logic: what one joined control cycle is ([`record`]), the run's
//! metrics ([`metrics`]), the `summary.json` contract ([`summary`]),
//! the bincode recording written off the receive loop ([`recording`]), figures
//! ([`figures`]), the live status line ([`live`]) and the join of the three message
//! streams into cycle records ([`join`]) with the figures of merit computed from the
//! plant's truth and the scenario ([`truth`]), and when the monitor drains in real time
//! ([`pace`]).
//!
//! Nothing here touches IPC: the [`Recorder`] takes the run's messages from whatever
//! delivers them (the monitor process's subscribers, or the in-process runner).

pub mod export;
pub mod faults;
pub mod figures;
pub mod histogram;
pub mod join;
pub mod live;
pub mod metrics;
pub mod pace;
pub mod record;
pub mod recorder;
pub mod recording;
pub mod report;
pub mod summary;
pub mod truth;

/// The most joints a scenario may have (same constant as the scenario schema and IPC types).
pub const MAX_DOF: usize = scenario::MAX_DOF;

/// Per-joint values; entries at and beyond a record's `dof` are 0.0.
pub type Joints = [f64; MAX_DOF];

pub use figures::{
    FigureError, RunFigures, plot_effort, plot_latency, plot_latency_histogram,
    plot_latency_over_time, plot_overlay, plot_tracking,
};
pub use histogram::LatencyHistogram;
pub use live::status_line;
pub use metrics::{
    ControllerClaims, Effort, Estimation, Metrics, MetricsAccumulator, Tracking, hf_share,
    hf_share_u,
};
pub use record::{CycleRecord, EventRecord};
pub use recorder::{Recorder, RecordsKept};
pub use recording::{
    Damage, Host, ItemDropped, RecordItem, Recording, RecordingError, RecordingHeader,
    RecordingStats, RecordingWriter, SegmentEnd, read_recording, read_recording_status,
    read_segments,
};
pub use summary::{LatencyUs, ProcessMap, RecordingSummary, Summary, SummaryError, Timing};
pub use truth::TruthModel;
