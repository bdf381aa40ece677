//! Whether the host's stalls come at a fixed phase of a period: a host that stalls its
//! vCPUs every 100 ms (a scheduler period, an agent, on bare metal a periodic SMI) puts
//! most of a loop's misses at one phase of it. Pure: stamps in, shares out.

use ipc_types::messages::{EventKind, EventRecord};
use serde::Serialize;

/// Periods the stalls are folded on (ns).
pub const PERIODS_NS: [u64; 7] = [
    10_000_000,
    20_000_000,
    50_000_000,
    100_000_000,
    250_000_000,
    500_000_000,
    1_000_000_000,
];
/// Phase bins per period.
const BINS: usize = 50;
/// Adjacent bins of the window around one phase: 6 % of the period.
const WINDOW_BINS: usize = 3;
/// Stalls needed before a phase is looked for.
pub const MIN_STALLS: usize = 20;

/// The phase of one period that holds the most stalls.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Phase {
    pub period_ms: f64,
    /// Start of the window (ms into the period, on `CLOCK_MONOTONIC`).
    pub from_ms: f64,
    /// The window's length: 6 % of the period.
    pub window_ms: f64,
    pub stalls: usize,
    pub in_window: usize,
}

impl Phase {
    /// The share of the stalls in the window (0.06 if they come at random).
    pub fn share(&self) -> f64 {
        self.in_window as f64 / self.stalls.max(1) as f64
    }

    /// Whether a stamp falls in the window, in any period.
    pub fn holds(&self, stamp_ns: u64) -> bool {
        let period = (self.period_ms * 1e6) as u64;
        let from = (self.from_ms * 1e6) as u64;
        let window = (self.window_ms * 1e6) as u64;
        let offset = (stamp_ns % period + period - from) % period;
        offset < window
    }
}

/// The densest phase window of `stamps_ns` folded on `period_ns`.
pub fn densest(stamps_ns: &[u64], period_ns: u64) -> Phase {
    let mut bins = [0usize; BINS];
    for &t in stamps_ns {
        let bin = ((t % period_ns) as u128 * BINS as u128 / period_ns as u128) as usize;
        bins[bin.min(BINS - 1)] += 1;
    }
    let window = |start: usize| (0..WINDOW_BINS).map(|i| bins[(start + i) % BINS]).sum();
    let (start, in_window) = (0..BINS)
        .map(|s| (s, window(s)))
        .max_by_key(|&(s, n)| (n, std::cmp::Reverse(s)))
        .unwrap_or((0, 0));
    let bin_ms = period_ns as f64 / 1e6 / BINS as f64;
    Phase {
        period_ms: period_ns as f64 / 1e6,
        from_ms: start as f64 * bin_ms,
        window_ms: WINDOW_BINS as f64 * bin_ms,
        stalls: stamps_ns.len(),
        in_window,
    }
}

/// The period of [`PERIODS_NS`] the stalls keep to, if any: the longest whose densest
/// window holds at least 90 % of the best share (a 100 ms source is as dense on 10, 20 and
/// 50 ms), and at least three times the share of stalls at random. `None` with fewer than
/// [`MIN_STALLS`] stalls.
pub fn strongest(stamps_ns: &[u64]) -> Option<Phase> {
    if stamps_ns.len() < MIN_STALLS {
        return None;
    }
    let phases: Vec<Phase> = PERIODS_NS.iter().map(|&p| densest(stamps_ns, p)).collect();
    let best = phases.iter().map(Phase::share).fold(0.0, f64::max);
    let random = WINDOW_BINS as f64 / BINS as f64;
    if best < 3.0 * random {
        return None;
    }
    phases.into_iter().rev().find(|p| p.share() >= 0.9 * best)
}

/// When each streak of missed deadlines began, from the plant's events.
pub fn miss_streaks_ns(events: &[EventRecord]) -> Vec<u64> {
    events
        .iter()
        .filter(|e| e.kind == EventKind::DeadlineMissed)
        .map(|e| e.stamp_ns)
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A tiny deterministic generator (no dependency for a test's noise).
    fn noise(seed: &mut u64) -> u64 {
        *seed ^= *seed << 13;
        *seed ^= *seed >> 7;
        *seed ^= *seed << 17;
        *seed
    }

    #[test]
    fn stalls_every_100_ms_at_one_phase_are_found_at_100_ms() {
        let mut seed = 7;
        // 40 stalls 83 ms into a 100 ms period (give or take 1 ms), 30 at random.
        let mut stamps: Vec<u64> = (0..40u64)
            .map(|k| 5_000_000_000 + k * 100_000_000 + 83_000_000 + noise(&mut seed) % 1_000_000)
            .collect();
        stamps.extend((0..30).map(|_| 5_000_000_000 + noise(&mut seed) % 4_000_000_000));
        let phase = strongest(&stamps).expect("a period");
        assert_eq!(phase.period_ms, 100.0);
        assert!(phase.in_window >= 40, "{phase:?}");
        assert!(
            phase.holds(7_083_500_000) && !phase.holds(7_040_000_000),
            "{phase:?}"
        );
    }

    #[test]
    fn stalls_at_random_keep_to_no_period() {
        let mut seed = 11;
        let stamps: Vec<u64> = (0..500)
            .map(|_| noise(&mut seed) % 60_000_000_000)
            .collect();
        assert_eq!(strongest(&stamps), None);
        assert_eq!(strongest(&stamps[..MIN_STALLS - 1]), None);
    }

    #[test]
    fn a_window_wraps_around_the_end_of_the_period() {
        // Stalls 99.5 ms and 0.5 ms into a 100 ms period: one phase across the wrap.
        let stamps: Vec<u64> = (0..30u64)
            .map(|k| k * 100_000_000 + if k % 2 == 0 { 99_500_000 } else { 100_500_000 })
            .collect();
        let phase = densest(&stamps, 100_000_000);
        assert_eq!(phase.in_window, 30, "{phase:?}");
        assert!(phase.holds(300_000_000 + 99_800_000) && phase.holds(300_200_000));
    }
}
