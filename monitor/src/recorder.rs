//! What the monitor does with every message of a run, whoever delivers them: the
//! monitor process drains its iceoryx2 subscribers into a [`Recorder`]; the in-process
//! runner's direct transport feeds one the same messages in the same order. The join
//! into cycle records, the metrics, the timing rebuilt from the truth stream, the
//! recording and the figures' sample are therefore one piece of code for both, and a
//! lockstep run's numbers equal the in-process run's by construction.

use crate::figures::FigureSample;
use crate::join::Joiner;
use crate::truth::TruthModel;
use crate::{CycleRecord, LatencyHistogram, MetricsAccumulator, RecordItem, RecordingWriter};
use ipc_types::messages::{Event, EventRecord, State, Telemetry, Torque, Truth, cycle_flags};
use runtime::timing::CycleTiming;
use runtime::transport::Tap;
use scenario::Scenario;

/// Events kept in memory for the summary (the recording has all).
pub const MAX_EVENTS: usize = 100_000;

/// Which records the recorder keeps in memory.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RecordsKept {
    /// Every record (an in-process run that returns them).
    All,
    /// A bounded, evenly spaced sample for the figures ([`FigureSample`]).
    ForFigures,
}

pub struct Recorder {
    joiner: Joiner,
    /// Timing as the truth stream shows it (the plant's own counters supersede it).
    timing: CycleTiming,
    sink: Sink,
    events: Vec<EventRecord>,
    /// Join as soon as a truth arrives (a transport that delivers cycle by cycle), rather
    /// than when the caller drains.
    drain_on_truth: bool,
}

/// Where joined cycles go: metrics, the kept records, the recording, the live view.
struct Sink {
    metrics: MetricsAccumulator,
    records: FigureSample,
    writer: Option<RecordingWriter>,
    last_abs_e1: Vec<f64>,
    /// Every cycle's latency (the kept records are only a sample).
    latency: LatencyHistogram,
}

impl Sink {
    fn take(&mut self, record: &CycleRecord, complete: bool) {
        if complete {
            self.metrics.push(record);
        } else {
            self.metrics.push_without_estimate(record);
        }
        self.latency.push(record);
        for (j, e) in self.last_abs_e1.iter_mut().enumerate() {
            *e = record.e1[j].abs();
        }
        self.records.push(record);
        if let Some(writer) = &mut self.writer {
            let _ = writer.send(RecordItem::Cycle(*record));
        }
    }
}

impl Recorder {
    /// A recorder for `scenario`, giving up on a cycle's telemetry once the plant is
    /// `lag` cycles further (`u64::MAX`: never, as lockstep must).
    pub fn new(
        scenario: &Scenario,
        lag: u64,
        keep: RecordsKept,
        writer: Option<RecordingWriter>,
    ) -> Self {
        let dof = scenario.dof();
        let records = match keep {
            RecordsKept::All => FigureSample::every(),
            RecordsKept::ForFigures => FigureSample::for_run(scenario.cycles()),
        };
        Recorder {
            joiner: Joiner::new(TruthModel::from_scenario(scenario), lag),
            timing: CycleTiming::new(),
            sink: Sink {
                metrics: MetricsAccumulator::new(dof, scenario.run.duration_s),
                records,
                writer,
                last_abs_e1: vec![0.0; dof],
                latency: LatencyHistogram::new(),
            },
            events: Vec::new(),
            drain_on_truth: false,
        }
    }

    /// A recorder fed one whole cycle at a time, in order (the direct transport).
    pub fn in_order(scenario: &Scenario, keep: RecordsKept) -> Self {
        let mut r = Recorder::new(scenario, u64::MAX, keep, None);
        r.drain_on_truth = true;
        r
    }

    /// Joins and takes every cycle complete so far.
    pub fn drain(&mut self) {
        let sink = &mut self.sink;
        self.joiner
            .emit(false, |record, complete| sink.take(record, complete));
        if let Some(writer) = &mut self.sink.writer {
            writer.hand_off_if_due();
        }
    }

    /// Joins and takes everything still pending (end of run, or the plant is gone).
    pub fn flush(&mut self) {
        let sink = &mut self.sink;
        self.joiner
            .emit(true, |record, complete| sink.take(record, complete));
    }

    /// Records an event raised outside the streams (by the monitor itself).
    pub fn note(&mut self, event: &Event) {
        self.event(event);
    }

    pub fn joiner(&self) -> &Joiner {
        &self.joiner
    }

    pub fn timing(&self) -> &CycleTiming {
        &self.timing
    }

    pub fn metrics(&self) -> &MetricsAccumulator {
        &self.sink.metrics
    }

    pub fn records(&self) -> &[CycleRecord] {
        self.sink.records.records()
    }

    /// Samples lost so far: gaps in the streams, and the cycles taken that the
    /// recording does not hold (dropped, or lost when its writer failed).
    pub fn lost(&self) -> u64 {
        self.joiner.lost() + self.cycles_not_recorded()
    }

    /// Cycles taken that the recording does not hold (see
    /// [`RecordingWriter::cycles_not_recorded`]).
    pub fn cycles_not_recorded(&self) -> u64 {
        self.sink
            .writer
            .as_ref()
            .map_or(0, RecordingWriter::cycles_not_recorded)
    }

    /// The recording's writer has stopped (an I/O error): the rest of the run is not
    /// recorded.
    pub fn recording_stopped(&self) -> bool {
        self.sink
            .writer
            .as_ref()
            .is_some_and(RecordingWriter::failed)
    }

    pub fn events(&self) -> &[EventRecord] {
        &self.events
    }

    /// The latency of every cycle taken.
    pub fn latency_histogram(&self) -> &LatencyHistogram {
        &self.sink.latency
    }

    /// |e1| per joint of the last cycle taken (for the live line).
    pub fn last_abs_e1(&self) -> &[f64] {
        &self.sink.last_abs_e1
    }

    /// Ends the recorder: the records it kept and its recording writer (to finish).
    pub fn into_parts(self) -> (Vec<CycleRecord>, Option<RecordingWriter>) {
        (self.sink.records.into_records(), self.sink.writer)
    }
}

impl Tap for Recorder {
    fn state(&mut self, state: &State) {
        self.joiner.on_state(state);
    }

    /// Nothing to take: the truth has the applied torque, the telemetry the commanded
    /// one (the monitor does not subscribe to torques).
    fn torque(&mut self, _torque: &Torque) {}

    fn truth(&mut self, truth: &Truth) {
        if truth.flags & cycle_flags::MISSED != 0 {
            self.timing.missed();
        } else {
            self.timing.on_time(truth.latency_ns);
        }
        self.joiner.on_truth(truth);
        if self.drain_on_truth {
            self.drain();
        }
    }

    fn telemetry(&mut self, telemetry: &Telemetry) {
        self.joiner.on_telemetry(telemetry);
    }

    fn event(&mut self, event: &Event) {
        let Some(record) = event.record() else {
            return;
        };
        if let Some(writer) = &mut self.sink.writer {
            let _ = writer.send(RecordItem::Event(record));
        }
        if self.events.len() < MAX_EVENTS {
            self.events.push(record);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::recording::{RecordingHeader, RecordingWriter, WriteLimit};
    use crate::{MAX_DOF, status_line};
    use std::time::{Duration, Instant};

    fn one_link() -> Scenario {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../scenarios/one_link.toml");
        Scenario::load(path).unwrap()
    }

    fn feed(recorder: &mut Recorder, k: u64) {
        let t = k as f64 * 1e-3;
        let state = State {
            seq: k,
            t,
            dof: 1,
            ..Default::default()
        };
        let truth = Truth {
            seq: k,
            t,
            dof: 1,
            applied_u: [1.0; MAX_DOF],
            ..Default::default()
        };
        let telemetry = Telemetry {
            seq: k,
            t,
            count: k,
            controller_id: 1,
            dof: 1,
            ..Default::default()
        };
        recorder.state(&state);
        recorder.telemetry(&telemetry);
        recorder.truth(&truth);
    }

    /// Regression: after the recording's disk filled, the live line went on saying
    /// "lost 0": it counted only the streams' gaps, not the cycles the recording lost.
    #[test]
    fn the_live_line_counts_the_cycles_a_failed_recording_lost() {
        let scenario = one_link();
        let header = RecordingHeader::new(&scenario, "smdob", "lockstep", 0, "live-lost");
        let sink = WriteLimit::new(std::io::sink(), 100_000);
        let writer = RecordingWriter::spawn_into("full.bin".into(), sink, header, 1 << 16).unwrap();
        let mut recorder =
            Recorder::new(&scenario, u64::MAX, RecordsKept::ForFigures, Some(writer));
        let taken = 5000;
        for k in 0..taken {
            feed(&mut recorder, k);
            recorder.drain();
        }
        let give_up = Instant::now() + Duration::from_secs(30);
        while !recorder.recording_stopped() && Instant::now() < give_up {
            std::thread::sleep(Duration::from_millis(5));
            recorder.drain();
        }
        assert!(recorder.recording_stopped());
        assert_eq!(recorder.joiner().lost(), 0, "no gap in the streams");
        let lost = recorder.lost();
        let (_, writer) = recorder.into_parts();
        let written = writer.unwrap().finish().unwrap_err().stats.cycles;
        assert!(written > 0 && written < taken, "{written}");
        assert_eq!(lost, taken - written);
        let line = status_line(5.0, 10.0, &[0.0], None, 0, lost, true);
        assert!(
            line.ends_with(&format!("lost {lost}  RECORDING STOPPED")),
            "{line}"
        );
    }
}
