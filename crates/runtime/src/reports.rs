//! The side files a process leaves in the run directory, typed: the writer and every
//! reader (monitor, supervisor, bench) share these structs, so a field cannot be
//! misspelled on one side.

use crate::mode::Mode;
use crate::realtime::RealtimeReport;
use crate::timing::TimingCounters;
use anyhow::{Context, Result};
use ipc_types::messages::{EventKind, EventRecord};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// `plant_timing.json`: the plant's own account of its run (it survives a dead monitor).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PlantTiming {
    pub mode: Mode,
    pub cycles: u64,
    /// Ticks the plant itself reached more than a period late (it was stalled).
    pub overruns: u64,
    /// Ticks whose state the plant sent more than a tenth of a period late: their
    /// deadline counted from the send.
    pub late_ticks: u64,
    /// Plant CPU time over the loop's wall time.
    pub cpu_share: f64,
    pub wall_s: f64,
    /// Cycles over the loop's wall time: in lockstep the loop's speed, in real time
    /// about the rate.
    #[serde(default)]
    pub cycles_per_s: Option<f64>,
    pub counters: TimingCounters,
    /// (percentile, us) pairs of the latency distribution.
    pub latency_curve_us: Vec<(f64, f64)>,
    /// (percentile, us) pairs of the round-trip distribution.
    #[serde(default)]
    pub round_trip_curve_us: Vec<(f64, f64)>,
    pub realtime: RealtimeReport,
    /// Why the plant stopped the run early, if it did (its state diverged).
    pub stopped: Option<String>,
    /// The plant's safety events (at most [`PlantTiming::MAX_EVENTS`]).
    pub events: Vec<EventRecord>,
    /// The controller's wake-ups after each state (see [`WakeUps`]).
    #[serde(default)]
    pub wake_ups: WakeUps,
}

/// The wake-up events a process owed its peer, one per sample sent: how many it sent,
/// and how many it skipped because the reply came first (the peer was awake).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct WakeUps {
    pub sent: u64,
    pub skipped: u64,
}

/// How a run ended when it ended braked: the plant's brake was engaged at its end, or
/// the plant stopped the run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SafeStop {
    /// The cycle the (last) brake engaged at.
    pub cycle: u64,
    pub reason: String,
}

impl PlantTiming {
    pub const FILE: &'static str = "plant_timing.json";

    /// How the run ended braked, if it did.
    pub fn safe_stop(&self) -> Option<SafeStop> {
        let last_brake = self
            .events
            .iter()
            .rev()
            .find(|e| e.kind == EventKind::BrakeEngaged || e.kind == EventKind::StateDiverged);
        let cycle = last_brake.map_or(self.cycles, |e| e.cycle);
        match (&self.stopped, self.counters.braked_at_end, last_brake) {
            (Some(reason), _, _) => Some(SafeStop {
                cycle,
                reason: reason.clone(),
            }),
            (None, true, Some(e)) => {
                let c = &self.counters;
                let rejected = [
                    (c.nonfinite_torques, "non-finite"),
                    (c.malformed_torques, "malformed"),
                    (c.late_torques, "late"),
                    (c.impossible_stamp_torques, "impossible-stamp"),
                    (c.future_torques, "future-cycle"),
                ]
                .iter()
                .filter(|(n, _)| *n > 0)
                .map(|(n, what)| format!("{n} {what}"))
                .collect::<Vec<_>>();
                let why = if rejected.is_empty() {
                    String::new()
                } else {
                    format!(" ({} torques rejected)", rejected.join(", "))
                };
                Some(SafeStop {
                    cycle,
                    reason: format!(
                        "the brake engaged after {} missed deadlines and was not re-armed{why}",
                        e.value
                    ),
                })
            }
            (None, true, None) => Some(SafeStop {
                cycle,
                reason: "the brake was engaged at the end".to_string(),
            }),
            (None, false, _) => None,
        }
    }
    /// Most events kept (a flapping controller must not grow the plant's memory).
    pub const MAX_EVENTS: usize = 10_000;

    pub fn path(dir: &Path) -> PathBuf {
        dir.join(Self::FILE)
    }

    pub fn read(dir: &Path) -> Result<PlantTiming> {
        read_json(&Self::path(dir))
    }

    pub fn write(&self, dir: &Path) -> Result<()> {
        write_json(&Self::path(dir), self)
    }
}

/// `controller_stats_<pid>.json`: one per controller incarnation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ControllerStats {
    pub controller: String,
    pub answered: u64,
    /// Why it stopped serving.
    pub end: String,
    pub cpu_share: f64,
    pub wall_s: f64,
    /// The plant's wake-ups after each torque (see [`WakeUps`]).
    #[serde(default)]
    pub wake_ups: WakeUps,
    /// The hybrid wait's early wake-up margin at the end (us), as it adapted.
    #[serde(default)]
    pub wake_early_us: Option<f64>,
}

impl ControllerStats {
    pub const PREFIX: &'static str = "controller_stats_";

    pub fn write(&self, dir: &Path) -> Result<()> {
        std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
        write_json(
            &dir.join(format!("{}{}.json", Self::PREFIX, std::process::id())),
            self,
        )
    }

    /// Every controller incarnation's stats in `dir` (unreadable files are skipped).
    pub fn read_all(dir: &Path) -> Vec<ControllerStats> {
        std::fs::read_dir(dir)
            .into_iter()
            .flatten()
            .flatten()
            .filter(|e| e.file_name().to_string_lossy().starts_with(Self::PREFIX))
            .filter_map(|e| read_json(&e.path()).ok())
            .collect()
    }
}

pub fn read_json<T: for<'de> Deserialize<'de>>(path: &Path) -> Result<T> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?;
    serde_json::from_str(&text).with_context(|| format!("{} is not valid", path.display()))
}

pub fn write_json<T: Serialize>(path: &Path, value: &T) -> Result<()> {
    let text = serde_json::to_string_pretty(value)? + "\n";
    crate::out_file::write_replacing(path, text.as_bytes())
        .with_context(|| format!("cannot write {}", path.display()))
}
