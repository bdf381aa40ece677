//! When the monitor drains its queues in real time: in the loop's slack, half a period
//! after a tick, rather than every millisecond of its own clock.
//!
//! A monitor that wakes on its own clock drifts through every phase of the loop's cycle,
//! and a wake-up that lands in the few microseconds when the plant or the controller
//! runs on the same core delays that cycle (a context switch and a cold cache), often
//! enough to set the loop's p99 (docs/REALTIME.md). Waking at `tick + period / 2` keeps
//! it out.

/// Drains at most this often (in ns): the live view and the plant's watch need no more.
const MIN_INTERVAL_NS: u64 = 1_000_000;
/// Loops slower than this are not paced: half their period would keep the monitor's
/// watch of the plant (its 50 ms silence) and a stop request waiting, and their slack
/// is wide enough that a 1 ms clock seldom meets their active microseconds.
const MAX_PERIOD_NS: u64 = 10_000_000;

/// The monitor's drain schedule for a loop of period `period_ns`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct DrainPace {
    period_ns: u64,
    /// Whole periods between drains (at least a millisecond's worth).
    every: u64,
}

impl DrainPace {
    /// The pace for a loop of `rate_hz`; `None` for a loop slower than 100 Hz.
    pub fn new(rate_hz: f64) -> Option<DrainPace> {
        let period_ns = ((1e9 / rate_hz).round() as u64).max(1);
        (period_ns <= MAX_PERIOD_NS).then(|| DrainPace {
            period_ns,
            every: MIN_INTERVAL_NS.div_ceil(period_ns).max(1),
        })
    }

    /// The drain interval in ns.
    pub fn interval_ns(&self) -> u64 {
        self.every * self.period_ns
    }

    /// The first drain time after `now_ns` that lies half a period after a tick of the
    /// loop whose last tick seen was `tick_ns`, on the drain interval's grid from it.
    /// `None` when the tick is not usable (in the future, or so old that the plant is
    /// not ticking): drain on the monitor's own clock then.
    pub fn next_after(&self, now_ns: u64, tick_ns: u64) -> Option<u64> {
        let interval = self.interval_ns();
        let first = tick_ns.checked_add(self.period_ns / 2)?;
        if tick_ns > now_ns || now_ns - tick_ns > 1_000 * interval {
            return None;
        }
        if first > now_ns {
            return Some(first);
        }
        let steps = (now_ns - first) / interval + 1;
        Some(first + steps * interval)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn drains_half_a_period_after_a_tick_at_least_every_millisecond() {
        let p = DrainPace::new(1000.0).unwrap();
        assert_eq!(p.interval_ns(), 1_000_000);
        // Tick at 10 ms, now 10.2 ms: the drain is at 10.5 ms.
        assert_eq!(p.next_after(10_200_000, 10_000_000), Some(10_500_000));
        // Now 10.7 ms (past this tick's slack): the next tick's, 11.5 ms.
        assert_eq!(p.next_after(10_700_000, 10_000_000), Some(11_500_000));
        // Exactly at a drain time: the next one (never a drain at `now` twice).
        assert_eq!(p.next_after(11_500_000, 10_000_000), Some(12_500_000));
    }

    #[test]
    fn fast_loops_drain_every_few_periods_in_the_same_phase() {
        let p = DrainPace::new(10_000.0).unwrap();
        assert_eq!(p.interval_ns(), 1_000_000);
        let next = p.next_after(5_123_456, 5_000_000).unwrap();
        assert!(next > 5_123_456 && next <= 5_123_456 + 1_000_000);
        assert_eq!(
            (next - 5_000_000) % 100_000,
            50_000,
            "half a period after a tick"
        );
        // A period that does not divide a millisecond: whole periods, never shorter.
        let p = DrainPace::new(3000.0).unwrap();
        assert_eq!(p.interval_ns(), 4 * 333_333);
    }

    #[test]
    fn an_unusable_tick_falls_back_to_the_monitors_clock() {
        let p = DrainPace::new(1000.0).unwrap();
        assert_eq!(p.next_after(1_000, 2_000), None, "a tick in the future");
        assert_eq!(
            p.next_after(10_000_000_000, 1_000),
            None,
            "a plant long silent"
        );
        assert_eq!(p.next_after(u64::MAX - 1, u64::MAX - 10), None, "overflow");
        assert!(DrainPace::new(f64::INFINITY).unwrap().interval_ns() >= 1);
    }

    #[test]
    fn slow_loops_are_not_paced() {
        assert_eq!(DrainPace::new(100.0).unwrap().interval_ns(), 10_000_000);
        assert_eq!(DrainPace::new(99.0), None);
        assert_eq!(DrainPace::new(1.0), None);
    }
}
