//! What the monitor does with every message of a run, whoever delivers them: the
//! monitor process drains its iceoryx2 subscribers into a [`Recorder`]; the in-process
//! runner's direct transport feeds one the same messages in the same order. The join
//! into cycle records, the metrics, the timing rebuilt from the truth stream, the
//! recording and the figures' sample are therefore one piece of code for both, and a
//! lockstep run's numbers equal the in-process run's by construction.

use crate::join::Joiner;
use crate::truth::TruthModel;
use crate::{CycleRecord, LatencyHistogram, MetricsAccumulator, RecordItem, RecordingWriter};
use ipc_types::messages::{Event, EventRecord, State, Telemetry, Torque, Truth, cycle_flags};
use runtime::timing::CycleTiming;
use runtime::transport::Tap;
use scenario::Scenario;

/// Points kept for the figures when not every record is kept (the recording has all).
const FIGURE_POINTS: u64 = 20_000;
/// Events kept in memory for the summary (the recording has all).
const MAX_EVENTS: usize = 100_000;

/// Which records the recorder keeps in memory.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Keep {
    /// Every record (an in-process run that returns them).
    All,
    /// About 20 000, evenly spaced, for the figures.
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
    records: Vec<CycleRecord>,
    decimation: u64,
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
        if record.cycle.is_multiple_of(self.decimation) {
            self.records.push(*record);
        }
        if let Some(writer) = &mut self.writer {
            let _ = writer.send(RecordItem::Cycle(*record));
        }
    }
}

impl Recorder {
    /// A recorder for `scenario`, giving up on a cycle's telemetry once the plant is
    /// `lag` cycles further (`u64::MAX`: never, as lockstep must).
    pub fn new(scenario: &Scenario, lag: u64, keep: Keep, writer: Option<RecordingWriter>) -> Self {
        let dof = scenario.dof();
        let decimation = match keep {
            Keep::All => 1,
            Keep::ForFigures => (scenario.cycles() / FIGURE_POINTS).max(1),
        };
        Recorder {
            joiner: Joiner::new(TruthModel::from_scenario(scenario), lag),
            timing: CycleTiming::new(),
            sink: Sink {
                metrics: MetricsAccumulator::new(dof, scenario.run.duration_s),
                records: Vec::new(),
                decimation,
                writer,
                last_abs_e1: vec![0.0; dof],
                latency: LatencyHistogram::new(),
            },
            events: Vec::new(),
            drain_on_truth: false,
        }
    }

    /// A recorder fed one whole cycle at a time, in order (the direct transport).
    pub fn in_order(scenario: &Scenario, keep: Keep) -> Self {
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
        &self.sink.records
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
        (self.sink.records, self.sink.writer)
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
