//! A run's summary and figures from its recording segments alone (`hil report`): the
//! same accumulator over the same records as the live monitor, so for a clean run the
//! two summaries are equal; after a monitor was killed (and perhaps restarted) the
//! summary covers every recorded cycle and says which cycles were not recorded.

use crate::faults::Faults;
use crate::figures::RunFigures;
use crate::recording::{RecordingError, RunRecording, read_run, segment_file};
use crate::summary::{ProcessMap, RecordingSummary, Summary, SummaryError, Timing};
use crate::{CycleRecord, EventRecord, FigureError, LatencyHistogram, MetricsAccumulator};
use runtime::reports::PlantTiming;
use std::path::{Path, PathBuf};

#[derive(Debug, thiserror::Error)]
pub enum ReportError {
    #[error("{0}: no recording (recording-0.bin) in this directory")]
    NoRecording(PathBuf),
    #[error("{path}: {reason}")]
    Scenario { path: PathBuf, reason: String },
    #[error(transparent)]
    Recording(#[from] RecordingError),
    #[error(transparent)]
    Summary(#[from] SummaryError),
    #[error(transparent)]
    Figure(#[from] FigureError),
}

/// A run rebuilt from its recordings.
pub struct FromRecordings {
    pub summary: Summary,
    /// Every recorded cycle, in cycle order (each once).
    pub records: Vec<CycleRecord>,
    pub events: Vec<EventRecord>,
    /// What was wrong with the segments (truncation, damage), one line each.
    pub notes: Vec<String>,
}

/// Reads every segment in `dir` and rebuilds the run's summary.
pub fn from_recordings(dir: &Path) -> Result<FromRecordings, ReportError> {
    if !dir.join(segment_file(0)).exists() {
        return Err(ReportError::NoRecording(dir.to_path_buf()));
    }
    let RunRecording {
        header,
        segments,
        records,
        events,
        notes,
    } = read_run(dir)?;
    let scenario = header.scenario().map_err(|e| ReportError::Scenario {
        path: dir.join(segment_file(0)),
        reason: format!("the header's scenario does not load: {e}"),
    })?;
    let mut metrics = MetricsAccumulator::new(scenario.dof(), scenario.run.duration_s);
    for r in &records {
        if r.has_telemetry() {
            metrics.push(r);
        } else {
            metrics.push_without_estimate(r);
        }
    }
    let last = segments
        .last()
        .map(|(_, s)| s)
        .expect("one segment at least");
    let plant = PlantTiming::read(dir).ok();
    let cycles = last
        .end()
        .and_then(|e| e.run_end)
        .or(plant.as_ref().map(|p| p.cycles))
        .unwrap_or_else(|| records.last().map_or(0, |r| r.cycle + 1));
    let ends: Vec<_> = segments.iter().filter_map(|(_, s)| s.end()).collect();
    let telemetry_lost: u64 = ends.iter().map(|e| e.telemetry_lost).sum();
    let mut summary = Summary::new(
        &scenario,
        &header.controller,
        &header.mode,
        metrics.finish(),
    );
    summary.cycles = cycles;
    summary.recording = recording_summary(&records, cycles, telemetry_lost);
    summary.processes = match last.end() {
        Some(end) => end.processes(),
        None => processes_from_supervisor(dir).unwrap_or_default(),
    };
    apply_plant(&mut summary, plant);
    let without_telemetry = records.iter().filter(|r| !r.has_telemetry()).count() as u64;
    let plant_lost = last.end().and_then(|e| e.plant_lost.clone());
    if plant_lost.is_some() || without_telemetry > 0 {
        summary.faults = Some(Faults {
            plant_lost,
            cycles_without_telemetry: Some(without_telemetry),
            injection: None,
        });
    }
    Ok(FromRecordings {
        summary,
        records,
        events,
        notes,
    })
}

/// Rebuilds the run in `dir` and writes its `summary.json` and figures there.
pub fn write_report(dir: &Path) -> Result<FromRecordings, ReportError> {
    let report = from_recordings(dir)?;
    report.summary.write_json(dir.join("summary.json"))?;
    if !report.records.is_empty() {
        RunFigures {
            records: &report.records,
            events: &report.events,
            histogram: &LatencyHistogram::from_records(&report.records),
            title: &title(&report.summary),
            realtime: report.summary.mode == "realtime",
        }
        .write(dir)?;
    }
    Ok(report)
}

/// The figures' title of a run.
pub fn title(s: &Summary) -> String {
    format!(
        "{} / {} ({}, {} Hz)",
        s.scenario, s.controller, s.mode, s.rate_hz
    )
}

/// The timing group and the safe stop from the plant's own report, in every mode.
pub fn apply_plant(summary: &mut Summary, plant: Option<PlantTiming>) {
    summary.safe_stop_at_end = plant.as_ref().and_then(PlantTiming::safe_stop);
    if let Some(p) = plant {
        summary.timing = Some(Timing::from_plant(&p));
    }
}

/// The recording group of the cycles in `records` (in order, each once) out of a run of
/// `cycles`.
pub fn recording_summary(
    records: &[CycleRecord],
    cycles: u64,
    telemetry_lost: u64,
) -> RecordingSummary {
    let mut ranges = Vec::new();
    let mut unrecorded = 0;
    let mut next = 0;
    let mut gap = |from: u64, to: u64, ranges: &mut Vec<[u64; 2]>| {
        if to > from {
            unrecorded += to - from;
            if ranges.len() < RecordingSummary::MAX_RANGES {
                ranges.push([from, to - 1]);
            }
        }
    };
    for r in records.iter().take_while(|r| r.cycle < cycles) {
        gap(next, r.cycle, &mut ranges);
        next = r.cycle + 1;
    }
    gap(next, cycles, &mut ranges);
    let samples = records.len() as u64;
    RecordingSummary {
        samples,
        lost: unrecorded + telemetry_lost,
        unrecorded,
        unrecorded_ranges: ranges,
    }
}

/// The last incarnation of each process, from the supervisor's `processes.json`.
fn processes_from_supervisor(dir: &Path) -> Option<ProcessMap> {
    #[derive(serde::Deserialize)]
    struct Started {
        process: ipc_types::messages::Process,
        pid: u32,
    }
    #[derive(serde::Deserialize)]
    struct File {
        started: Vec<Started>,
    }
    let text = std::fs::read_to_string(dir.join("processes.json")).ok()?;
    let file: File = serde_json::from_str(&text).ok()?;
    let mut map = ProcessMap::new();
    for s in file.started {
        map.insert(s.process, s.pid);
    }
    Some(map)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn at(cycles: &[u64]) -> Vec<CycleRecord> {
        cycles
            .iter()
            .map(|&k| CycleRecord::zeroed(k, k as f64, 1))
            .collect()
    }

    #[test]
    fn unrecorded_cycles_are_counted_and_listed() {
        let s = recording_summary(&at(&[0, 1, 2, 5, 6, 9]), 12, 4);
        assert_eq!(s.samples, 6);
        assert_eq!(s.unrecorded, 6);
        assert_eq!(s.unrecorded_ranges, [[3, 4], [7, 8], [10, 11]]);
        assert_eq!(s.lost, 10);
        let clean = recording_summary(&at(&[0, 1, 2]), 3, 0);
        assert_eq!((clean.unrecorded, clean.lost), (0, 0));
        assert!(clean.unrecorded_ranges.is_empty());
        let late_start = recording_summary(&at(&[1500, 1501]), 1502, 0);
        assert_eq!(late_start.unrecorded_ranges, [[0, 1499]]);
    }
}
