//! The monitor's pure logic: what one joined control cycle is ([`record`]), the run's
//! metrics ([`metrics`], DESIGN.md section 6), the `summary.json` contract ([`summary`]),
//! the bincode recording written off the receive loop ([`recording`]), figures
//! ([`figures`]), the live status line ([`live`]) and the join of the three message
//! streams into cycle records ([`join`]).
//!
//! Nothing here touches IPC: the monitor binary joins the plant's, controller's and
//! truth messages into [`CycleRecord`]s and hands them to these modules.

pub mod figures;
pub mod join;
pub mod live;
pub mod metrics;
pub mod record;
pub mod recording;
pub mod summary;

/// The most joints a scenario may have (same constant as the scenario schema and IPC types).
pub const MAX_DOF: usize = scenario::MAX_DOF;

/// Per-joint values; entries at and beyond a record's `dof` are 0.0.
pub type Joints = [f64; MAX_DOF];

pub use figures::{FigureError, plot_effort, plot_latency, plot_overlay, plot_tracking};
pub use live::status_line;
pub use metrics::{
    Effort, Estimation, Metrics, MetricsAccumulator, Tracking, hf_share, hf_share_u,
};
pub use record::{CycleRecord, EventRecord};
pub use recording::{
    Full, RecordItem, Recording, RecordingError, RecordingHeader, RecordingStats, RecordingWriter,
    read_recording, read_recording_status,
};
pub use summary::{LatencyUs, ProcessMap, RecordingSummary, Summary, SummaryError, Timing};
