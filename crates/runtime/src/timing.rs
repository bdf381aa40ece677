//! Cycle timing accounting: latency histogram, deadline misses and their longest run,
//! stale and rejected torques. The plant keeps one (and writes it to the run directory,
//! so it survives a dead monitor); the monitor rebuilds one from the truth stream.

use hdrhistogram::Histogram;
use ipc_types::messages::CycleStamps;
use serde::{Deserialize, Serialize};

/// Latency percentiles in microseconds.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct LatencyUs {
    pub p50: f64,
    pub p99: f64,
    pub p999: f64,
    pub p9999: f64,
    pub max: f64,
}

/// Why cycles missed their deadline. The first five partition the misses (judged from
/// the cycle's stamps); the last two count misses that also had that circumstance.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct MissCauses {
    /// The state reached the controller so late that waking, not computing, took most
    /// of the budget.
    pub controller_woke_late: u64,
    /// The controller had the state in time but sent its torque after the deadline.
    pub controller_computed_late: u64,
    /// The torque was sent by the deadline but the plant closed the cycle before it saw it.
    pub torque_seen_late: u64,
    /// No answer at all (the controller was stopped, killed, or stalled throughout), or
    /// the answer was rejected as malformed or non-finite.
    pub controller_silent: u64,
    /// The answer broke the contract: its stamps were impossible, or the controller
    /// answered a cycle not sent yet instead (docs/CONTRACT.md).
    #[serde(default)]
    pub contract_violated: u64,
    /// Of all misses: those of cycles the plant itself was late at the tick.
    pub plant_late_at_tick: u64,
    /// Of all misses: those around which a process noticed its clock jump (a host stall).
    pub with_host_stall: u64,
}

impl MissCauses {
    /// Misses whose stamps name the part of the cycle that was late (all but the
    /// silent ones, whose torque never came).
    pub fn classified(&self) -> u64 {
        self.controller_woke_late + self.controller_computed_late + self.torque_seen_late
    }

    /// `woke late 3, computed late 1, ...` (the non-zero causes).
    pub fn describe(&self) -> String {
        let parts: Vec<String> = [
            ("controller woke late", self.controller_woke_late),
            ("controller computed late", self.controller_computed_late),
            ("torque seen late", self.torque_seen_late),
            ("controller silent", self.controller_silent),
            ("contract violated", self.contract_violated),
            ("plant late at the tick", self.plant_late_at_tick),
            ("with a host stall", self.with_host_stall),
        ]
        .iter()
        .filter(|(_, n)| *n > 0)
        .map(|(what, n)| format!("{what} {n}"))
        .collect();
        if parts.is_empty() {
            "none".into()
        } else {
            parts.join(", ")
        }
    }
}

/// The timing counters of one run, as written to JSON.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct TimingCounters {
    pub cycles: u64,
    pub on_time: u64,
    pub deadline_misses: u64,
    pub max_consecutive_misses: u64,
    pub stale_torques: u64,
    pub nonfinite_torques: u64,
    pub malformed_torques: u64,
    /// Torques answering their cycle but sent after its deadline.
    pub late_torques: u64,
    /// Torques claiming to answer a cycle whose state was not sent yet (dropped).
    #[serde(default)]
    pub future_torques: u64,
    /// Torques answering their cycle with impossible stamps (rejected).
    #[serde(default)]
    pub impossible_stamp_torques: u64,
    pub saturated_cycles: u64,
    /// The brake engaged at some point of the run.
    pub safe_stop: bool,
    /// The brake was still engaged when the run ended (no re-arm after the last brake).
    pub braked_at_end: bool,
    /// State sent -> torque sent, per on-time cycle (the latency the physics sees).
    pub latency_us: Option<LatencyUs>,
    /// State sent -> torque seen by the plant, per on-time cycle: both hops, the figure
    /// to set beside a ping-pong round trip.
    #[serde(default)]
    pub round_trip_us: Option<LatencyUs>,
    /// The round trip's three parts, per on-time cycle.
    #[serde(default)]
    pub hops_us: Option<HopsUs>,
    pub misses_by_cause: MissCauses,
}

/// The parts of a round trip, from the cycle's stamps: state sent -> received by the
/// controller, received -> torque sent (the controller's answer), torque sent -> seen
/// by the plant.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct HopsUs {
    pub state_hop: LatencyUs,
    pub answer: LatencyUs,
    pub torque_hop: LatencyUs,
}

/// Streaming accumulator of [`TimingCounters`].
pub struct CycleTiming {
    histogram: Histogram<u64>,
    round_trips: Histogram<u64>,
    /// State hop, answer, torque hop.
    hops: [Histogram<u64>; 3],
    counters: TimingCounters,
    current_miss_run: u64,
}

impl Default for CycleTiming {
    fn default() -> Self {
        Self::new()
    }
}

impl CycleTiming {
    pub fn new() -> Self {
        // 1 ns .. 10 s at 3 significant digits: allocated once, recording is O(1).
        let histogram =
            || Histogram::new_with_bounds(1, 10_000_000_000, 3).expect("static histogram bounds");
        CycleTiming {
            histogram: histogram(),
            round_trips: histogram(),
            hops: [histogram(), histogram(), histogram()],
            counters: TimingCounters::default(),
            current_miss_run: 0,
        }
    }

    /// A cycle whose torque arrived `latency_ns` after the state was sent.
    pub fn on_time(&mut self, latency_ns: u64) {
        self.counters.cycles += 1;
        self.counters.on_time += 1;
        self.current_miss_run = 0;
        self.histogram.saturating_record(latency_ns.max(1));
    }

    /// The round trip of an on-time cycle: its torque was seen `ns` after the state was sent.
    pub fn round_trip(&mut self, ns: u64) {
        self.round_trips.saturating_record(ns.max(1));
    }

    /// [`CycleTiming::round_trip`] from the cycle's stamps, with its hops: state sent ->
    /// received by the controller -> torque sent -> torque seen. Only ordered stamps
    /// are taken ([`CycleStamps::answer_fault`]): one out of order would record a hop
    /// of nearly `u64::MAX`, or of 0, as if it were measured. Whether they were taken.
    pub fn round_trip_with_hops(&mut self, s: &CycleStamps) -> bool {
        if s.answer_fault().is_some() {
            return false;
        }
        self.round_trip(s.torque_seen_ns - s.state_sent_ns);
        let parts = [
            s.state_received_ns - s.state_sent_ns,
            s.torque_sent_ns - s.state_received_ns,
            s.torque_seen_ns - s.torque_sent_ns,
        ];
        for (h, ns) in self.hops.iter_mut().zip(parts) {
            h.saturating_record(ns.max(1));
        }
        true
    }

    /// A cycle with no valid torque before its deadline.
    pub fn missed(&mut self) {
        self.counters.cycles += 1;
        self.counters.deadline_misses += 1;
        self.current_miss_run += 1;
        self.counters.max_consecutive_misses = self
            .counters
            .max_consecutive_misses
            .max(self.current_miss_run);
    }

    /// Consecutive misses up to now.
    pub fn current_miss_run(&self) -> u64 {
        self.current_miss_run
    }

    pub fn stale(&mut self, n: u64) {
        self.counters.stale_torques += n;
    }
    pub fn nonfinite(&mut self) {
        self.counters.nonfinite_torques += 1;
    }
    pub fn malformed(&mut self) {
        self.counters.malformed_torques += 1;
    }
    pub fn late(&mut self) {
        self.counters.late_torques += 1;
    }
    pub fn future(&mut self, n: u64) {
        self.counters.future_torques += n;
    }
    pub fn impossible_stamps(&mut self) {
        self.counters.impossible_stamp_torques += 1;
    }
    pub fn saturated(&mut self) {
        self.counters.saturated_cycles += 1;
    }
    /// The cause of a miss counted by [`CycleTiming::missed`]; a miss first counted as
    /// silent may be explained later (its torque arrived as a stale one).
    pub fn causes_mut(&mut self) -> &mut MissCauses {
        &mut self.counters.misses_by_cause
    }

    pub fn set_safe_stop(&mut self) {
        self.counters.safe_stop = true;
        self.counters.braked_at_end = true;
    }
    pub fn rearmed(&mut self) {
        self.counters.braked_at_end = false;
    }

    /// p99 so far, in us (for live progress).
    pub fn p99_us(&self) -> Option<f64> {
        (!self.histogram.is_empty()).then(|| self.histogram.value_at_quantile(0.99) as f64 / 1e3)
    }

    /// The counters with percentiles filled in.
    pub fn counters(&self) -> TimingCounters {
        let mut counters = self.counters.clone();
        counters.latency_us = percentiles(&self.histogram);
        counters.round_trip_us = percentiles(&self.round_trips);
        let [state_hop, answer, torque_hop] = &self.hops;
        counters.hops_us = percentiles(state_hop).map(|state_hop| HopsUs {
            state_hop,
            answer: percentiles(answer).expect("recorded with the state hop"),
            torque_hop: percentiles(torque_hop).expect("recorded with the state hop"),
        });
        counters
    }

    /// The latency distribution as (percentile, us) pairs for figures.
    pub fn percentile_curve(&self) -> Vec<(f64, f64)> {
        curve(&self.histogram)
    }

    /// The round-trip distribution as (percentile, us) pairs for figures.
    pub fn round_trip_curve(&self) -> Vec<(f64, f64)> {
        curve(&self.round_trips)
    }
}

fn percentiles(h: &Histogram<u64>) -> Option<LatencyUs> {
    (!h.is_empty()).then(|| {
        let at = |q: f64| h.value_at_quantile(q) as f64 / 1e3;
        LatencyUs {
            p50: at(0.5),
            p99: at(0.99),
            p999: at(0.999),
            p9999: at(0.9999),
            max: h.max() as f64 / 1e3,
        }
    })
}

fn curve(h: &Histogram<u64>) -> Vec<(f64, f64)> {
    if h.is_empty() {
        return Vec::new();
    }
    [
        50.0, 75.0, 90.0, 95.0, 99.0, 99.5, 99.9, 99.95, 99.99, 99.999, 100.0,
    ]
    .iter()
    .map(|&p| (p, h.value_at_quantile(p / 100.0) as f64 / 1e3))
    .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn counts_misses_runs_and_percentiles() {
        let mut t = CycleTiming::new();
        for i in 1..=1000 {
            t.on_time(i * 1000);
        }
        t.missed();
        t.missed();
        t.on_time(5000);
        t.missed();
        let c = t.counters();
        assert_eq!(
            (
                c.cycles,
                c.on_time,
                c.deadline_misses,
                c.max_consecutive_misses
            ),
            (1004, 1001, 3, 2)
        );
        let l = c.latency_us.unwrap();
        assert!(l.p50 <= l.p99 && l.p99 <= l.p999 && l.p999 <= l.max);
        assert!((l.p50 - 500.0).abs() < 5.0, "p50 {}", l.p50);
        assert!((l.max - 1000.0).abs() < 2.0, "max {}", l.max);
        assert!(c.hops_us.is_none(), "no round trip recorded");
    }

    #[test]
    fn a_round_trip_is_split_into_its_hops() {
        let mut t = CycleTiming::new();
        // 2 us to the controller, 1 us to answer, 3 us back.
        assert!(t.round_trip_with_hops(&stamps(10_000, 12_000, 13_000, 16_000)));
        let c = t.counters();
        let near = |v: f64, want: f64| (v - want).abs() < 0.01 * want;
        assert!(near(c.round_trip_us.unwrap().p50, 6.0));
        let hops = c.hops_us.unwrap();
        assert!(near(hops.state_hop.p50, 2.0), "{hops:?}");
        assert!(near(hops.answer.p50, 1.0), "{hops:?}");
        assert!(near(hops.torque_hop.p50, 3.0), "{hops:?}");
    }

    fn stamps(sent: u64, received: u64, torque_sent: u64, seen: u64) -> CycleStamps {
        CycleStamps {
            state_sent_ns: sent,
            state_received_ns: received,
            torque_sent_ns: torque_sent,
            torque_seen_ns: seen,
            ..Default::default()
        }
    }

    #[test]
    fn stamps_out_of_order_never_reach_a_hop_histogram() {
        let mut t = CycleTiming::new();
        for k in 0..100 {
            let sent = 1_000_000 * (k + 1);
            assert!(t.round_trip_with_hops(&stamps(
                sent,
                sent + 2_000,
                sent + 3_000,
                sent + 6_000
            )));
        }
        // Not received (0: its answer hop would fill the histogram's 10 s top bucket),
        // received after the torque was sent, sent in the plant's future: none is taken.
        let sent = 500_000_000;
        for bad in [
            stamps(sent, 0, sent + 3_000, sent + 6_000),
            stamps(sent, sent + 5_000, sent + 3_000, sent + 6_000),
            stamps(sent, sent + 2_000, sent + 9_000, sent + 6_000),
        ] {
            assert!(!t.round_trip_with_hops(&bad), "{bad:?}");
        }
        let hops = t.counters().hops_us.unwrap();
        for (name, hop, want) in [
            ("state", hops.state_hop, 2.0),
            ("answer", hops.answer, 1.0),
            ("torque", hops.torque_hop, 3.0),
        ] {
            assert!((hop.max - want).abs() < 0.01 * want, "{name} hop {hop:?}");
        }
        assert!((t.counters().round_trip_us.unwrap().max - 6.0).abs() < 0.06);
    }
}
