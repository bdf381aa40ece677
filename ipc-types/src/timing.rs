//! Cycle timing accounting: latency histogram, deadline misses and their longest run,
//! stale and rejected torques. The plant keeps one (and writes it to the run directory,
//! so it survives a dead monitor); the monitor rebuilds one from the truth stream.

use hdrhistogram::Histogram;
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
    pub saturated_cycles: u64,
    pub safe_stop: bool,
    pub latency_us: Option<LatencyUs>,
}

/// Streaming accumulator of [`TimingCounters`].
pub struct CycleTiming {
    histogram: Histogram<u64>,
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
        CycleTiming {
            // 1 ns .. 10 s at 3 significant digits: allocated once, recording is O(1).
            histogram: Histogram::new_with_bounds(1, 10_000_000_000, 3)
                .expect("static histogram bounds"),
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
    pub fn saturated(&mut self) {
        self.counters.saturated_cycles += 1;
    }
    pub fn set_safe_stop(&mut self) {
        self.counters.safe_stop = true;
    }

    /// p99 so far, in us (for live progress).
    pub fn p99_us(&self) -> Option<f64> {
        (!self.histogram.is_empty()).then(|| self.histogram.value_at_quantile(0.99) as f64 / 1e3)
    }

    /// The counters with percentiles filled in.
    pub fn counters(&self) -> TimingCounters {
        let mut counters = self.counters.clone();
        counters.latency_us = (!self.histogram.is_empty()).then(|| {
            let at = |q: f64| self.histogram.value_at_quantile(q) as f64 / 1e3;
            LatencyUs {
                p50: at(0.5),
                p99: at(0.99),
                p999: at(0.999),
                p9999: at(0.9999),
                max: self.histogram.max() as f64 / 1e3,
            }
        });
        counters
    }

    /// The latency distribution as (percentile, us) pairs for figures.
    pub fn percentile_curve(&self) -> Vec<(f64, f64)> {
        if self.histogram.is_empty() {
            return Vec::new();
        }
        [
            50.0, 75.0, 90.0, 95.0, 99.0, 99.5, 99.9, 99.95, 99.99, 99.999, 100.0,
        ]
        .iter()
        .map(|&p| (p, self.histogram.value_at_quantile(p / 100.0) as f64 / 1e3))
        .collect()
    }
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
    }
}
