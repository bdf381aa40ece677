//! What the plant reports about its run: timing counters, safety events and its own CPU
//! use, written as `plant_timing.json` so the timing survives a dead monitor.

use anyhow::{Context, Result};
use ipc_types::cli::Mode;
use ipc_types::messages::{Event, EventKind, Process};
use ipc_types::realtime::RealtimeReport;
use ipc_types::timing::{CycleTiming, TimingCounters};
use serde::Serialize;
use std::path::Path;

/// Most safety events kept for the report (a flapping controller must not grow memory).
const MAX_EVENTS: usize = 10_000;

pub struct Outcome {
    pub cycles_run: u64,
    pub timing: CycleTiming,
    pub events: Vec<Event>,
    /// Cycles the plant itself started late by more than a period (it was stalled).
    pub overruns: u64,
    pub cpu_ns: u64,
    pub wall_ns: u64,
    /// Set when the run stopped early; the process then exits non-zero with this text.
    pub aborted: Option<String>,
}

impl Outcome {
    pub fn new() -> Outcome {
        Outcome {
            cycles_run: 0,
            timing: CycleTiming::new(),
            events: Vec::new(),
            overruns: 0,
            cpu_ns: 0,
            wall_ns: 0,
            aborted: None,
        }
    }

    pub fn keep(&mut self, event: Event) {
        if self.events.len() < MAX_EVENTS {
            self.events.push(event);
        }
    }
}

#[derive(Serialize)]
struct EventJson {
    cycle: u64,
    t: f64,
    stamp_ns: u64,
    kind: &'static str,
    source: &'static str,
    value: u64,
}

#[derive(Serialize)]
struct PlantTiming<'a> {
    mode: &'static str,
    cycles: u64,
    overruns: u64,
    cpu_share: f64,
    wall_s: f64,
    counters: TimingCounters,
    latency_curve_us: Vec<(f64, f64)>,
    realtime: &'a RealtimeReport,
    events: Vec<EventJson>,
}

pub fn check_writable(dir: &Path) -> Result<()> {
    std::fs::create_dir_all(dir)
        .with_context(|| format!("cannot create output directory {}", dir.display()))?;
    let probe = dir.join(".plant-write-test");
    std::fs::write(&probe, b"")
        .with_context(|| format!("output directory {} is not writable", dir.display()))?;
    let _ = std::fs::remove_file(probe);
    Ok(())
}

pub fn write(dir: &Path, outcome: &Outcome, realtime: &RealtimeReport, mode: Mode) -> Result<()> {
    let events = outcome
        .events
        .iter()
        .map(|e| EventJson {
            cycle: e.seq,
            t: e.t,
            stamp_ns: e.stamp_ns,
            kind: EventKind::from_u32(e.kind).map_or("unknown", |k| k.as_str()),
            source: Process::from_u32(e.source).map_or("unknown", |p| p.as_str()),
            value: e.value,
        })
        .collect();
    let report = PlantTiming {
        mode: mode.as_str(),
        cycles: outcome.cycles_run,
        overruns: outcome.overruns,
        cpu_share: if outcome.wall_ns > 0 {
            outcome.cpu_ns as f64 / outcome.wall_ns as f64
        } else {
            0.0
        },
        wall_s: outcome.wall_ns as f64 / 1e9,
        counters: outcome.timing.counters(),
        latency_curve_us: outcome.timing.percentile_curve(),
        realtime,
        events,
    };
    let path = dir.join("plant_timing.json");
    let text = serde_json::to_string_pretty(&report)? + "\n";
    std::fs::write(&path, text).with_context(|| format!("cannot write {}", path.display()))?;
    Ok(())
}
