//! A run's summary and figures from its recording segments alone (`hil report`): the
//! same accumulator over the same records as the live monitor, so for a clean run the
//! two summaries are equal; after a monitor was killed (and perhaps restarted) the
//! summary covers every recorded cycle and says which cycles were not recorded. The
//! segments are streamed: what it keeps does not grow with the run's length.

use crate::RecordItem;
use crate::faults::Faults;
use crate::figures::{FigureSample, RunFigures};
use crate::recorder::MAX_EVENTS;
use crate::recording::{RecordingError, RunReader, segment_file};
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

/// A run rebuilt from its recordings, read as a stream: what it keeps is bounded
/// whatever the run's length (the figures' sample, the first events).
pub struct FromRecordings {
    pub summary: Summary,
    /// The records the figures are drawn from (the live monitor's sample).
    pub figure_records: Vec<CycleRecord>,
    /// The first [`MAX_EVENTS`] events.
    pub events: Vec<EventRecord>,
    /// Every recorded cycle's latency.
    pub histogram: LatencyHistogram,
    /// What was wrong with the segments (truncation, damage), one line each.
    pub notes: Vec<String>,
}

/// The cycles a run should have recorded: the plant's count at the end (as the
/// monitor heard it announced, or from the plant's own report); for a run whose
/// plant was lost, the cycles it got to (`seen`); otherwise the scenario's
/// rate x duration.
pub fn expected_cycles(
    run_end: Option<u64>,
    plant: Option<&PlantTiming>,
    plant_lost_after: Option<u64>,
    scenario: &scenario::Scenario,
) -> u64 {
    run_end
        .or(plant.map(|p| p.cycles))
        .or(plant_lost_after)
        .unwrap_or_else(|| scenario.cycles())
}

/// Reads every segment in `dir` and rebuilds the run's summary.
pub fn from_recordings(dir: &Path) -> Result<FromRecordings, ReportError> {
    if !dir.join(segment_file(0)).exists() {
        return Err(ReportError::NoRecording(dir.to_path_buf()));
    }
    let mut reader = RunReader::open(dir)?;
    let header = reader.header().clone();
    let scenario = header.scenario().map_err(|e| ReportError::Scenario {
        path: dir.join(segment_file(0)),
        reason: format!("the header's scenario does not load: {e}"),
    })?;
    let ends = reader.ends_at_tails()?;
    let last_end = ends.last().cloned().flatten();
    let run_end = ends.iter().rev().find_map(|e| e.as_ref()?.run_end);
    let plant = PlantTiming::read(dir).ok();
    let mut metrics = MetricsAccumulator::new(scenario.dof(), scenario.run.duration_s);
    let mut histogram = LatencyHistogram::new();
    let mut sample = FigureSample::for_run(scenario.cycles());
    let mut events = Vec::new();
    let mut last_cycle = None;
    let mut without_telemetry = 0;
    let plant_lost = last_end.as_ref().and_then(|e| e.plant_lost.clone());
    // The run's count is known before the stream when the ends or the plant give it;
    // otherwise it is decided at the end, and no recorded cycle lies beyond it (the
    // scenario's count, or the cycles a lost plant got to).
    let known = run_end.or(plant.as_ref().map(|p| p.cycles));
    let mut tally = RecordingTally::new(known.unwrap_or(u64::MAX));
    while let Some(item) = reader.next_item()? {
        match item {
            RecordItem::Cycle(r) => {
                if r.has_telemetry() {
                    metrics.push(&r);
                } else {
                    metrics.push_without_estimate(&r);
                    without_telemetry += 1;
                }
                histogram.push(&r);
                sample.push(&r);
                last_cycle = Some(r.cycle);
                tally.push(r.cycle);
            }
            RecordItem::Event(e) if events.len() < MAX_EVENTS => events.push(e),
            _ => {}
        }
    }
    let lost_after = plant_lost.as_ref().map(|_| last_cycle.map_or(0, |c| c + 1));
    let cycles = expected_cycles(run_end, plant.as_ref(), lost_after, &scenario);
    let segments = reader.segments();
    let telemetry_lost: u64 = segments
        .iter()
        .filter_map(|s| s.end.as_ref())
        .map(|e| e.telemetry_lost)
        .sum();
    let mut summary = Summary::new(
        &scenario,
        &header.controller,
        &header.mode,
        metrics.finish(),
    );
    summary.cycles = cycles;
    summary.recording = tally.finish(cycles, telemetry_lost);
    summary.processes = match segments.last().and_then(|s| s.end.as_ref()) {
        Some(end) => end.processes(),
        None => processes_from_supervisor(dir).unwrap_or_default(),
    };
    apply_plant(&mut summary, plant);
    if plant_lost.is_some() || without_telemetry > 0 {
        summary.faults = Some(Faults {
            plant_lost,
            cycles_without_telemetry: Some(without_telemetry),
            injection: None,
        });
    }
    Ok(FromRecordings {
        summary,
        figure_records: sample.into_records(),
        events,
        histogram,
        notes: reader.notes(),
    })
}

/// Rebuilds the run in `dir` and writes its `summary.json` and figures there.
pub fn write_report(dir: &Path) -> Result<FromRecordings, ReportError> {
    let mut report = from_recordings(dir)?;
    let path = dir.join("summary.json");
    // Why the live monitor's writer stopped is in no segment (it could not be written):
    // the summary it left says.
    if let Ok(live) = Summary::read_json(&path) {
        report.summary.recording.writer_error = live.recording.writer_error;
    }
    report.summary.write_json(&path)?;
    if !report.figure_records.is_empty() {
        RunFigures {
            records: &report.figure_records,
            events: &report.events,
            histogram: &report.histogram,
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

/// The recording group counted as the recorded cycles stream by: which of a run's
/// cycles were not recorded (cycles come in order, each once).
#[derive(Debug, Clone)]
pub struct RecordingTally {
    /// Cycles at and beyond this are not the run's (the run's count, or an upper bound
    /// of it when the count is learnt at the end).
    bound: u64,
    samples: u64,
    unrecorded: u64,
    ranges: Vec<[u64; 2]>,
    next: u64,
}

impl RecordingTally {
    pub fn new(bound: u64) -> Self {
        RecordingTally {
            bound,
            samples: 0,
            unrecorded: 0,
            ranges: Vec::new(),
            next: 0,
        }
    }

    pub fn push(&mut self, cycle: u64) {
        self.samples += 1;
        if cycle < self.bound {
            self.gap(cycle);
            self.next = cycle + 1;
        }
    }

    fn gap(&mut self, to: u64) {
        if to > self.next {
            self.unrecorded += to - self.next;
            if self.ranges.len() < RecordingSummary::MAX_RANGES {
                self.ranges.push([self.next, to - 1]);
            }
        }
    }

    /// The group of a run of `cycles` (at most the bound), with `telemetry_lost`
    /// samples of the controller lost in transport.
    pub fn finish(mut self, cycles: u64, telemetry_lost: u64) -> RecordingSummary {
        self.gap(cycles.min(self.bound));
        RecordingSummary {
            samples: self.samples,
            lost: self.unrecorded + telemetry_lost,
            expected: cycles,
            unrecorded: self.unrecorded,
            unrecorded_ranges: self.ranges,
            writer_error: None,
        }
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

    fn recording_summary(cycles: &[u64], expected: u64, telemetry_lost: u64) -> RecordingSummary {
        let mut t = RecordingTally::new(expected);
        cycles.iter().for_each(|&k| t.push(k));
        t.finish(expected, telemetry_lost)
    }

    #[test]
    fn unrecorded_cycles_are_counted_and_listed() {
        let s = recording_summary(&[0, 1, 2, 5, 6, 9], 12, 4);
        assert_eq!(s.samples, 6);
        assert_eq!(s.unrecorded, 6);
        assert_eq!(s.unrecorded_ranges, [[3, 4], [7, 8], [10, 11]]);
        assert_eq!(s.lost, 10);
        let clean = recording_summary(&[0, 1, 2], 3, 0);
        assert_eq!((clean.unrecorded, clean.lost), (0, 0));
        assert!(clean.unrecorded_ranges.is_empty());
        let late_start = recording_summary(&[1500, 1501], 1502, 0);
        assert_eq!(late_start.unrecorded_ranges, [[0, 1499]]);
    }
}
