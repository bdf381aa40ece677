//! The clock-gap probe: a pinned SCHED_FIFO thread per core that only reads the clock,
//! counting the gaps between reads (time it did not run) and how long the core was
//! paused at a random instant.

use super::{CORES, STALL_US};
use crate::periodic::Phase;
use anyhow::{Context, Result};
use runtime::clock::now_ns;
use serde::Serialize;
use std::time::Duration;

/// The probe spins this long, then rests [`PROBE_REST_NS`]: a SCHED_FIFO thread that
/// never sleeps is parked by the kernel's real-time throttling (50 ms of every second by
/// default), a gap that a loop sleeping between its cycles never suffers.
const PROBE_SPIN_NS: u64 = 900_000;
const PROBE_REST_NS: u64 = 100_000;
/// Pause lengths (us) at which the probe measures each core's [`CoreGaps::pause_share`].
pub(super) const PAUSE_GRID_US: [f64; 21] = [
    1.0, 2.0, 3.0, 5.0, 7.0, 10.0, 15.0, 20.0, 30.0, 50.0, 70.0, 100.0, 150.0, 200.0, 300.0, 500.0,
    700.0, 1_000.0, 2_000.0, 5_000.0, 10_000.0,
];
/// Stall stamps a probe keeps per core.
const MAX_STALLS: usize = 100_000;
/// One core's clock-gap probe.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CoreGaps {
    pub cpu: usize,
    /// What the thread was granted (pinning, SCHED_FIFO), or why not.
    pub granted: String,
    pub reads: u64,
    /// Gaps over [`STALL_US`].
    pub gaps_over_stall: u64,
    /// Gaps over the loop's deadline.
    pub gaps_over_deadline: u64,
    pub gaps_over_1ms: u64,
    pub longest_gap_us: f64,
    /// Time the probe spun (its rests excluded), in seconds.
    pub spun_s: f64,
    /// `(x us, share)`: the share of the spinning time at which the core was paused with
    /// more than `x` of the pause still to come, i.e. how often a message arriving at a
    /// random instant waits more than `x` for this core.
    pub pause_share: Vec<(f64, f64)>,
    /// When each stall began (`CLOCK_MONOTONIC` ns; at most [`MAX_STALLS`]), for the
    /// periodicity check (not written out: the check's result is).
    #[serde(skip)]
    pub stalls_ns: Vec<u64>,
}

/// A clock-gap probe window on every core of [`CORES`].
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct GapProbe {
    pub duration_s: f64,
    pub priority: i32,
    pub deadline_us: u64,
    pub stall_us: f64,
    pub cores: Vec<CoreGaps>,
    /// The period and phase the stalls of both cores keep to, if they keep to one (a
    /// host's periodic work stalls every vCPU at once). Each probe window on its own:
    /// the phase drifts against the guest's clock between windows a minute apart.
    pub periodic_stalls: Option<Phase>,
}

impl GapProbe {
    /// Gaps over the deadline on all cores, scaled to a window of `window_s`.
    pub fn gaps_over_deadline_per(&self, window_s: f64) -> f64 {
        self.cores
            .iter()
            .map(|c| c.gaps_over_deadline as f64 * window_s / c.spun_s.max(1e-9))
            .sum()
    }

    pub fn longest_gap_us(&self) -> f64 {
        self.cores
            .iter()
            .map(|c| c.longest_gap_us)
            .fold(0.0, f64::max)
    }
}

/// Spins a pinned SCHED_FIFO thread on each core of [`CORES`] for `duration_s`, reading
/// the clock, and counts the gaps between reads. It holds `/dev/cpu_dma_latency` at 0,
/// as the loop's processes do, so its cores idle as theirs do.
pub fn probe_gaps(duration_s: f64, deadline_us: u64, priority: i32) -> Result<GapProbe> {
    // Refused without root: the probe then measures the host as an unprivileged loop sees it.
    let _ = runtime::realtime::hold_cpu_dma_latency(0);
    let deadline_ns = deadline_us * 1_000;
    let length_ns = (duration_s * 1e9) as u64;
    let threads: Vec<_> = CORES
        .iter()
        .map(|&cpu| {
            std::thread::Builder::new()
                .name(format!("gap-probe-{cpu}"))
                .spawn(move || spin_and_count(cpu, priority, length_ns, deadline_ns))
        })
        .collect::<std::io::Result<_>>()
        .context("cannot start the clock-gap probe")?;
    let cores = threads
        .into_iter()
        .map(|t| {
            t.join()
                .map_err(|_| anyhow::anyhow!("a probe thread panicked"))
        })
        .collect::<Result<Vec<_>>>()?;
    let stalls: Vec<u64> = cores
        .iter()
        .flat_map(|c| c.stalls_ns.iter().copied())
        .collect();
    Ok(GapProbe {
        duration_s,
        priority,
        deadline_us,
        stall_us: STALL_US,
        periodic_stalls: crate::periodic::strongest(&stalls),
        cores,
    })
}

fn spin_and_count(cpu: usize, priority: i32, length_ns: u64, deadline_ns: u64) -> CoreGaps {
    let granted = [
        runtime::realtime::pin_to_cpu(cpu).map(|()| format!("pinned to cpu {cpu}")),
        runtime::realtime::set_fifo(priority).map(|()| format!("SCHED_FIFO {priority}")),
    ]
    .map(|r| r.unwrap_or_else(|e| format!("refused: {e}")))
    .join(", ");
    let rest = || std::thread::sleep(Duration::from_nanos(PROBE_REST_NS));
    count_gaps(now_ns, rest, length_ns, deadline_ns, cpu, granted)
}

/// Reads `clock` for `length_ns` of its own time, resting after every
/// [`PROBE_SPIN_NS`] of spinning, and counts the gaps between reads (a rest is not a gap).
pub(super) fn count_gaps(
    mut clock: impl FnMut() -> u64,
    mut rest: impl FnMut(),
    length_ns: u64,
    deadline_ns: u64,
    cpu: usize,
    granted: String,
) -> CoreGaps {
    let stall_ns = runtime::wait::STALL_NS;
    let grid_ns = PAUSE_GRID_US.map(|x| (x * 1e3) as u64);
    // Per grid point: the pause time beyond it, summed over the gaps.
    let mut beyond_ns = [0u64; PAUSE_GRID_US.len()];
    let mut gaps = CoreGaps {
        cpu,
        granted,
        reads: 0,
        gaps_over_stall: 0,
        gaps_over_deadline: 0,
        gaps_over_1ms: 0,
        longest_gap_us: 0.0,
        spun_s: 0.0,
        pause_share: Vec::new(),
        stalls_ns: Vec::new(),
    };
    let (start, mut longest, mut spun_ns) = (clock(), 0, 0);
    let mut now = start;
    while now - start < length_ns {
        let window_start = now;
        let mut last = now;
        while last - window_start < PROBE_SPIN_NS {
            now = clock();
            let gap = now - last;
            if gap > grid_ns[0] {
                for (beyond, x) in beyond_ns.iter_mut().zip(grid_ns) {
                    *beyond += gap.saturating_sub(x);
                }
            }
            if gap > stall_ns {
                gaps.gaps_over_stall += 1;
                gaps.gaps_over_deadline += u64::from(gap > deadline_ns);
                gaps.gaps_over_1ms += u64::from(gap > 1_000_000);
                longest = longest.max(gap);
                if gaps.stalls_ns.len() < MAX_STALLS {
                    gaps.stalls_ns.push(last);
                }
            }
            gaps.reads += 1;
            last = now;
        }
        spun_ns += last - window_start;
        rest();
        now = clock();
    }
    gaps.longest_gap_us = longest as f64 / 1e3;
    gaps.spun_s = spun_ns as f64 / 1e9;
    gaps.pause_share = PAUSE_GRID_US
        .iter()
        .zip(beyond_ns)
        .map(|(&x, beyond)| (x, beyond as f64 / spun_ns.max(1) as f64))
        .collect();
    gaps
}
