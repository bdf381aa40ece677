//! The host's floor measured around one real-time run, and what it expects of the run.

use super::{CyclictestRun, GapProbe, Measured, PauseFloor};
use crate::periodic::Phase;
use crate::steal::StealTime;
use serde::Serialize;

/// The floor around one real-time run: cyclictest and the probe, before and after.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct HostWindow {
    pub cyclictest_before: Measured<CyclictestRun>,
    pub cyclictest_after: Measured<CyclictestRun>,
    pub probe_before: GapProbe,
    pub probe_after: GapProbe,
    /// The host's steal time from the loop's cores during the run and during
    /// cyclictest's windows; `None` where `/proc/stat` has none.
    pub steal: Option<StealTime>,
}

impl HostWindow {
    /// cyclictest's wake-ups later than the deadline over a window equal to the run's
    /// (half before it, half after), both threads summed; `None` if not measured.
    pub fn misses_expected(&self) -> Option<u64> {
        self.cyclictest_sum(|c| c.later_than_deadline)
    }

    /// The deadlines cyclictest's late wake-ups passed over the window, both threads
    /// summed (see [`CyclictestRun::deadlines_passed`]); `None` if not measured.
    pub fn deadlines_passed(&self) -> Option<u64> {
        self.cyclictest_sum(|c| c.deadlines_passed)
    }

    /// cyclictest's count `pick` over the window: the sum of its two halves.
    fn cyclictest_sum(&self, pick: fn(&CyclictestRun) -> u64) -> Option<u64> {
        Some(pick(self.cyclictest_before.get()?) + pick(self.cyclictest_after.get()?))
    }

    /// cyclictest's percentile `pick` over the window: the mean of its two equal halves.
    pub fn cyclictest_us(&self, pick: fn(&CyclictestRun) -> f64) -> Option<f64> {
        Some(0.5 * (pick(self.cyclictest_before.get()?) + pick(self.cyclictest_after.get()?)))
    }

    /// The floor of the loop's tail from both probes (equal windows: their shares averaged).
    pub fn pause_floor(&self) -> Option<PauseFloor> {
        let cores: Vec<Vec<(f64, f64)>> = self
            .probe_before
            .cores
            .iter()
            .zip(&self.probe_after.cores)
            .map(|(b, a)| {
                b.pause_share
                    .iter()
                    .zip(&a.pause_share)
                    .map(|(&(x, sb), &(_, sa))| (x, 0.5 * (sb + sa)))
                    .collect()
            })
            .collect();
        PauseFloor::from_shares(&cores)
    }

    /// The probe's gaps over the deadline on both cores, scaled to `window_s`.
    pub fn probe_gaps_expected(&self, window_s: f64) -> f64 {
        0.5 * (self.probe_before.gaps_over_deadline_per(window_s)
            + self.probe_after.gaps_over_deadline_per(window_s))
    }
}

/// What the host's floor around a run expects of it: a real-time row's `host_*` fields.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct HostFloor {
    /// cyclictest's wake-ups later than the deadline beside the run, both threads summed
    /// over a window equal to the run's (`None`: not measured, or lockstep).
    #[serde(rename = "host_misses_expected")]
    pub misses: Option<u64>,
    /// The deadlines those late wake-ups passed: what a loop that runs every period
    /// misses from the same stalls (a long stall is one late wake-up, many misses).
    #[serde(rename = "host_deadlines_passed")]
    pub deadlines_passed: Option<u64>,
    /// The clock-gap probe's gaps over the deadline, both cores, scaled to the run's
    /// window: an upper bound (a spinning thread is preempted more than a sleeping one).
    #[serde(rename = "host_probe_gaps")]
    pub probe_gaps: Option<f64>,
    /// What the host's pauses alone add to the round trip's p99 and p99.9.
    #[serde(rename = "host_pause_floor_us")]
    pub pause_floor: Option<PauseFloor>,
    /// The period and phase the run's own streaks of misses keep to, if any.
    #[serde(rename = "miss_streaks_periodic")]
    pub periodic_misses: Option<Phase>,
    /// The host's steal time from the loop's cores during the run and beside it.
    #[serde(rename = "host_steal_ms")]
    pub steal: Option<StealTime>,
    /// The deadlines cyclictest's late wake-ups passed, scaled to the run's own steal:
    /// the floor of the misses measured across the run itself, not only beside it.
    #[serde(rename = "host_deadlines_at_run_steal")]
    pub deadlines_at_run_steal: Option<f64>,
}

impl HostFloor {
    /// A row's fields before the host's floor is known: the period its own miss streaks
    /// keep to (`streaks_ns`: when each began).
    pub fn from_miss_streaks(streaks_ns: &[u64]) -> HostFloor {
        HostFloor {
            periodic_misses: crate::periodic::strongest(streaks_ns),
            ..HostFloor::default()
        }
    }

    /// The same with the host's floor measured around the run.
    pub fn with_window(self, window: &HostWindow, run_s: f64) -> HostFloor {
        HostFloor {
            misses: window.misses_expected(),
            deadlines_passed: window.deadlines_passed(),
            probe_gaps: Some(window.probe_gaps_expected(run_s)),
            pause_floor: window.pause_floor(),
            periodic_misses: self.periodic_misses,
            steal: window.steal,
            deadlines_at_run_steal: window
                .steal
                .zip(window.deadlines_passed())
                .and_then(|(steal, passed)| steal.scale(passed)),
        }
    }
}
