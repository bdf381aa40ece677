//! The host's own floor, measured beside every real-time run: what this machine gives a
//! perfect real-time thread on the same cores, right before and right after the loop.
//!
//! - [`cyclictest`] (rt-tests): two SCHED_FIFO threads, one per core, sleeping to an
//!   absolute timer at the loop's period, as the plant does. Its wake-ups later than the
//!   loop's deadline are the misses a sleeping loop must expect from the host alone.
//! - [`probe_gaps`]: a pinned SCHED_FIFO thread per core that only reads the clock. A
//!   gap between two reads is time the thread did not run. A hypervisor preempts busy
//!   vCPUs more than idle ones, so a spinning probe sees more stalls than a sleeping
//!   loop suffers: an upper bound beside cyclictest, not the floor of the misses.
//! - The same probe estimates the floor of the loop's tail ([`PauseFloor`]): a hop that
//!   lands on a core while the host has paused it waits out the rest of the pause.
//!
//! The bench installs nothing: without `cyclictest` on `PATH` its rows say how to get
//! it and are marked not measured.

use crate::check_interrupted;
use crate::periodic::Phase;
use crate::steal::{self, StealBeside};
use anyhow::{Context, Result, bail};
use runtime::clock::now_ns;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// Cores the loop runs on (plant, controller), and so the cores the floor is measured on.
pub const CORES: [usize; 2] = [crate::PARENT_CPU, crate::PEER_CPU];
/// Histogram range of cyclictest (us): longer wake-ups are counted as overflows.
const HISTOGRAM_US: u64 = 10_000;
/// A clock gap this long is a stall: the threshold the loop's own processes use.
pub const STALL_US: f64 = runtime::wait::STALL_NS as f64 / 1e3;
/// The probe spins this long, then rests [`PROBE_REST_NS`]: a SCHED_FIFO thread that
/// never sleeps is parked by the kernel's real-time throttling (50 ms of every second by
/// default), a gap that a loop sleeping between its cycles never suffers.
const PROBE_SPIN_NS: u64 = 900_000;
const PROBE_REST_NS: u64 = 100_000;
/// Pause lengths (us) at which the probe measures each core's [`CoreGaps::pause_share`].
const PAUSE_GRID_US: [f64; 21] = [
    1.0, 2.0, 3.0, 5.0, 7.0, 10.0, 15.0, 20.0, 30.0, 50.0, 70.0, 100.0, 150.0, 200.0, 300.0, 500.0,
    700.0, 1_000.0, 2_000.0, 5_000.0, 10_000.0,
];
/// Stall stamps a probe keeps per core.
const MAX_STALLS: usize = 100_000;
/// How to get cyclictest, for the "not measured" rows.
pub const INSTALL_HINT: &str =
    "cyclictest not found: install rt-tests (Debian/Ubuntu: apt-get install rt-tests)";

/// One cyclictest window: both threads' wake-up latencies.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CyclictestRun {
    pub interval_us: u64,
    pub duration_s: u64,
    pub priority: i32,
    /// Wake-ups, both threads.
    pub wakeups: u64,
    pub p50_us: f64,
    pub p99_us: f64,
    pub p999_us: f64,
    pub max_us: f64,
    /// The loop's deadline after its tick (us).
    pub deadline_us: u64,
    /// Wake-ups later than the deadline, both threads summed.
    pub later_than_deadline: u64,
    /// The same for each thread, in core order.
    pub later_than_deadline_per_core: Vec<u64>,
    /// The periods whose deadline those wake-ups passed, both threads summed: a wake-up
    /// 62 ms late at 1 kHz passed 62 deadlines, which a loop that runs every period
    /// (the plant does) misses one by one, while cyclictest skips the missed periods and
    /// counts one late wake-up. Wake-ups beyond the histogram count as at its end (a
    /// lower bound).
    pub deadlines_passed: u64,
    pub command: String,
}

/// A measurement that needs a tool which may be missing.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(untagged)]
pub enum Measured<T> {
    Measured(T),
    NotMeasured { not_measured: String },
}

impl<T> Measured<T> {
    pub fn get(&self) -> Option<&T> {
        match self {
            Measured::Measured(t) => Some(t),
            Measured::NotMeasured { .. } => None,
        }
    }
}

/// Whether cyclictest can be run, and its version line.
pub fn cyclictest_version() -> Result<String, String> {
    match Command::new("cyclictest")
        .arg("--help")
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .output()
    {
        Ok(out) => {
            let text = String::from_utf8_lossy(&out.stdout).to_string()
                + &String::from_utf8_lossy(&out.stderr);
            Ok(text
                .lines()
                .find(|l| l.contains("cyclictest V"))
                .unwrap_or("cyclictest")
                .trim()
                .to_string())
        }
        Err(_) => Err(INSTALL_HINT.to_string()),
    }
}

/// cyclictest's `--json` output, the parts read here.
#[derive(Debug, Deserialize)]
struct CyclictestJson {
    thread: BTreeMap<String, CyclictestThread>,
}

#[derive(Debug, Deserialize)]
struct CyclictestThread {
    cycles: u64,
    max: u64,
    /// Latency (us, as a string) -> wake-ups; empty bins left out.
    histogram: BTreeMap<String, u64>,
}

/// Runs cyclictest on [`CORES`] for `duration_s` at `interval_us`, writing its JSON to
/// `json_path`, and counts wake-ups later than `deadline_us`.
pub fn cyclictest(
    interval_us: u64,
    deadline_us: u64,
    duration_s: u64,
    priority: i32,
    json_path: &Path,
) -> Result<CyclictestRun> {
    let cores = CORES.map(|c| c.to_string()).join(",");
    let args = [
        "-m".to_string(),
        "-q".into(),
        format!("-p{priority}"),
        format!("-t{}", CORES.len()),
        format!("-a{cores}"),
        format!("-i{interval_us}"),
        format!("-D{}", duration_s.max(1)),
        format!("-h{HISTOGRAM_US}"),
        "--histfile=/dev/null".into(),
        format!("--json={}", json_path.display()),
    ];
    let command = format!("cyclictest {}", args.join(" "));
    let mut child = Command::new("cyclictest")
        .args(&args)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .with_context(|| INSTALL_HINT.to_string())?;
    // cyclictest ends itself after -D; a stopped or wedged one is killed, never waited on.
    let give_up = Instant::now() + Duration::from_secs(duration_s + 15);
    let status = loop {
        if let Some(status) = child.try_wait()? {
            break status;
        }
        if Instant::now() > give_up || check_interrupted().is_err() {
            let _ = child.kill();
            let _ = child.wait();
            bail!("`{command}` did not finish");
        }
        std::thread::sleep(Duration::from_millis(50));
    };
    if !status.success() {
        let mut err = String::new();
        if let Some(mut e) = child.stderr.take() {
            use std::io::Read;
            let _ = e.read_to_string(&mut err);
        }
        bail!("`{command}` failed ({status}): {}", err.trim());
    }
    let text = std::fs::read_to_string(json_path)
        .with_context(|| format!("cyclictest wrote no {}", json_path.display()))?;
    let json: CyclictestJson = serde_json::from_str(&text)
        .with_context(|| format!("unexpected cyclictest output in {}", json_path.display()))?;
    Ok(summarise(
        &json,
        interval_us,
        deadline_us,
        duration_s,
        priority,
        command,
    ))
}

fn summarise(
    json: &CyclictestJson,
    interval_us: u64,
    deadline_us: u64,
    duration_s: u64,
    priority: i32,
    command: String,
) -> CyclictestRun {
    // One histogram of both threads; overflows (past HISTOGRAM_US) at the thread's max.
    let mut bins: BTreeMap<u64, u64> = BTreeMap::new();
    let mut later_per_core = Vec::new();
    let mut deadlines_passed = 0;
    let mut max_us = 0;
    // Deadlines (one per period from the first) a wake-up `us` late passed.
    let passed = |us: u64| match us.checked_sub(deadline_us) {
        Some(beyond) => beyond.div_ceil(interval_us.max(1)).max(1),
        None => 0,
    };
    for thread in json.thread.values() {
        let mut counted = 0;
        let mut later = 0;
        for (us, &n) in &thread.histogram {
            let us: u64 = us.parse().unwrap_or(HISTOGRAM_US);
            *bins.entry(us).or_default() += n;
            counted += n;
            if us >= deadline_us {
                later += n;
                deadlines_passed += n * passed(us);
            }
        }
        let overflows = thread.cycles.saturating_sub(counted);
        *bins.entry(thread.max.max(HISTOGRAM_US)).or_default() += overflows;
        // An overflow is later than the histogram's end, and no later than the thread's
        // max: later than a deadline past the end only when the max is (then counted
        // as such, an upper bound).
        let overflows_late = if deadline_us <= HISTOGRAM_US || thread.max >= deadline_us {
            overflows
        } else {
            0
        };
        later_per_core.push(later + overflows_late);
        if overflows_late > 0 {
            deadlines_passed += overflows_late * passed(HISTOGRAM_US.max(deadline_us));
        }
        max_us = max_us.max(thread.max);
    }
    let wakeups: u64 = bins.values().sum();
    let quantile = |q: f64| -> f64 {
        let rank = (q * wakeups as f64).ceil().max(1.0) as u64;
        let mut seen = 0;
        for (&us, &n) in &bins {
            seen += n;
            if seen >= rank {
                return us as f64;
            }
        }
        max_us as f64
    };
    CyclictestRun {
        interval_us,
        duration_s,
        priority,
        wakeups,
        p50_us: quantile(0.5),
        p99_us: quantile(0.99),
        p999_us: quantile(0.999),
        max_us: max_us as f64,
        deadline_us,
        later_than_deadline: later_per_core.iter().sum(),
        later_than_deadline_per_core: later_per_core,
        deadlines_passed,
        command,
    }
}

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
fn count_gaps(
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

/// The latency the host's pauses alone add to a round trip of two hops, one landing on
/// each core at a random instant, at p99 and p99.9 (us). Each is a range: `together`
/// if the host pauses both cores at once (one pause delays the round trip once),
/// `independent` if it pauses each on its own (either hop may wait).
/// `None`: beyond the probe's longest pause length (10 ms), e.g. a stall of the whole
/// window.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct PauseFloor {
    pub p99_together_us: Option<f64>,
    pub p99_independent_us: Option<f64>,
    pub p999_together_us: Option<f64>,
    pub p999_independent_us: Option<f64>,
}

impl PauseFloor {
    /// The p99 range as the tables print it (`> 10000` beyond the probe's grid).
    pub fn p99_range(&self) -> String {
        let us = |x: Option<f64>| match x {
            Some(x) if x >= 100.0 => format!("{x:.0}"),
            Some(x) => format!("{x:.2}"),
            None => format!("> {:.0}", PAUSE_GRID_US[PAUSE_GRID_US.len() - 1]),
        };
        format!(
            "{}-{}",
            us(self.p99_together_us),
            us(self.p99_independent_us)
        )
    }

    /// From each core's pause share (the same grid on every core).
    pub fn from_shares(cores: &[Vec<(f64, f64)>]) -> Option<PauseFloor> {
        let first = cores.first()?;
        let combined = |combine: fn(f64, f64) -> f64| -> Vec<(f64, f64)> {
            first
                .iter()
                .enumerate()
                .map(|(i, &(x, _))| {
                    let share = cores.iter().map(|c| c.get(i).map_or(0.0, |p| p.1));
                    (x, share.fold(0.0, combine).min(1.0))
                })
                .collect()
        };
        let (together, independent) = (combined(f64::max), combined(|a, b| a + b));
        Some(PauseFloor {
            p99_together_us: exceeded_by(&together, 0.01),
            p99_independent_us: exceeded_by(&independent, 0.01),
            p999_together_us: exceeded_by(&together, 0.001),
            p999_independent_us: exceeded_by(&independent, 0.001),
        })
    }
}

/// The smallest pause `x` (us) that only a `tail` share of instants wait longer than, by
/// linear interpolation on `share` (non-increasing in `x`); 0 if even the first point is
/// within the tail, `None` if no point is.
fn exceeded_by(share: &[(f64, f64)], tail: f64) -> Option<f64> {
    let i = share.iter().position(|&(_, s)| s <= tail)?;
    if i == 0 {
        return Some(0.0);
    }
    let ((x0, s0), (x1, s1)) = (share[i - 1], share[i]);
    Some(x0 + (s0 - tail) / (s0 - s1) * (x1 - x0))
}

/// The floor around one real-time run: cyclictest and the probe, before and after.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct HostWindow {
    pub cyclictest_before: Measured<CyclictestRun>,
    pub cyclictest_after: Measured<CyclictestRun>,
    pub probe_before: GapProbe,
    pub probe_after: GapProbe,
    /// The host's steal time from the loop's cores during the run and during
    /// cyclictest's windows; `None` where `/proc/stat` has none.
    pub steal: Option<StealBeside>,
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
pub struct Expected {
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
    pub steal: Option<StealBeside>,
    /// The deadlines cyclictest's late wake-ups passed, scaled to the run's own steal:
    /// the floor of the misses measured across the run itself, not only beside it.
    #[serde(rename = "host_deadlines_at_run_steal")]
    pub deadlines_at_run_steal: Option<f64>,
}

impl Expected {
    /// A row's fields before the host's floor is known: the period its own miss streaks
    /// keep to (`streaks_ns`: when each began).
    pub fn of_streaks(streaks_ns: &[u64]) -> Expected {
        Expected {
            periodic_misses: crate::periodic::strongest(streaks_ns),
            ..Expected::default()
        }
    }

    /// The same with the host's floor measured around the run.
    pub fn beside(self, window: &HostWindow, run_s: f64) -> Expected {
        Expected {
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

/// How the floor is measured around each run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FloorPlan {
    /// The run's duration: cyclictest runs half of it before and half after.
    pub run_s: f64,
    /// The probe's window before and after.
    pub probe_s: f64,
    pub priority: i32,
}

impl FloorPlan {
    pub fn for_run(run_s: f64, priority: i32) -> FloorPlan {
        FloorPlan {
            run_s,
            probe_s: (run_s / 4.0).clamp(1.0, 5.0),
            priority,
        }
    }

    fn cyclictest(&self, period_us: u64, dir: &Path, which: &str) -> Measured<CyclictestRun> {
        let half = (self.run_s / 2.0).round().max(1.0) as u64;
        let json = dir.join(format!("cyclictest-{which}.json"));
        match cyclictest(period_us, period_us, half, self.priority, &json) {
            Ok(run) => Measured::Measured(run),
            Err(e) => {
                let reason = format!("{e:#}");
                crate::progress(&format!("bench: host floor not measured: {reason}"));
                Measured::NotMeasured {
                    not_measured: reason,
                }
            }
        }
    }

    /// Measures the floor around `run`, a real-time run of the loop at `rate_hz` whose
    /// files go to `dir` (created if missing).
    pub fn around<T>(
        &self,
        rate_hz: f64,
        dir: &Path,
        run: impl FnOnce() -> Result<T>,
    ) -> Result<(T, HostWindow)> {
        let period_us = (1e6 / rate_hz).round().max(1.0) as u64;
        let host_dir = dir.join("host");
        std::fs::create_dir_all(&host_dir)
            .with_context(|| format!("cannot create {}", host_dir.display()))?;
        let since = steal::Since::now();
        let cyclictest_before = self.cyclictest(period_us, &host_dir, "before");
        let steal_before = since.ms();
        let probe_before = probe_gaps(self.probe_s, period_us, self.priority)?;
        let since = steal::Since::now();
        let result = run()?;
        let steal_run = since.ms();
        let probe_after = probe_gaps(self.probe_s, period_us, self.priority)?;
        let since = steal::Since::now();
        let cyclictest_after = self.cyclictest(period_us, &host_dir, "after");
        let steal_after = since.ms();
        let window = HostWindow {
            cyclictest_before,
            cyclictest_after,
            probe_before,
            probe_after,
            steal: StealBeside::of(steal_run, steal_before, steal_after),
        };
        runtime::reports::write_json(&host_dir.join("host.json"), &window)?;
        Ok((result, window))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::cell::Cell;

    /// (cycles, max us, histogram bins as (us, count)) of one cyclictest thread.
    type Thread<'a> = (u64, u64, &'a [(u64, u64)]);

    fn json(threads: &[Thread]) -> CyclictestJson {
        CyclictestJson {
            thread: threads
                .iter()
                .enumerate()
                .map(|(i, &(cycles, max, bins))| {
                    (
                        i.to_string(),
                        CyclictestThread {
                            cycles,
                            max,
                            histogram: bins.iter().map(|&(us, n)| (us.to_string(), n)).collect(),
                        },
                    )
                })
                .collect(),
        }
    }

    #[test]
    fn wakeups_later_than_the_deadline_include_overflows_and_both_threads() {
        // Thread 0: 997 at 20 us, 2 at 1500 us, 1 overflow (max 12 ms).
        // Thread 1: 999 at 30 us, 1 at 999 us (not later than a 1000 us deadline).
        let j = json(&[
            (1000, 12_000, &[(20, 997), (1500, 2)]),
            (1000, 999, &[(30, 999), (999, 1)]),
        ]);
        // A deadline past the histogram's end (10 ms) and past thread 0's max: the
        // overflow was no later than 12 ms, so nothing is later than 20 ms.
        let past_the_end = summarise(&j, 1000, 20_000, 10, 80, String::new());
        assert_eq!(past_the_end.later_than_deadline_per_core, vec![0, 0]);
        assert_eq!(past_the_end.deadlines_passed, 0);
        let r = summarise(&j, 1000, 1000, 10, 80, String::new());
        // The two at 1500 us passed one deadline each; the overflow, counted at the
        // histogram's end (10 ms), nine.
        assert_eq!(r.deadlines_passed, 2 + 9);
        assert_eq!(r.wakeups, 2000);
        assert_eq!(r.later_than_deadline_per_core, vec![3, 0]);
        assert_eq!(r.later_than_deadline, 3);
        // Rank 1000 of 2000 is past thread 0's 997 wake-ups at 20 us.
        assert_eq!((r.p50_us, r.max_us), (30.0, 12_000.0));
        // Rank 1998 of 2000 is in the 1500 us bin; rank 2000 the overflow at max.
        assert_eq!(r.p999_us, 1500.0);
        assert_eq!(r.p99_us, 30.0);
    }

    #[test]
    fn the_window_expects_both_halves_and_nothing_when_one_is_missing() {
        let run = |later| {
            summarise(
                &json(&[(10, 5, &[(5, 10 - later), (2000, later)])]),
                1000,
                1000,
                5,
                80,
                String::new(),
            )
        };
        let probe = GapProbe {
            duration_s: 2.0,
            priority: 80,
            deadline_us: 1000,
            stall_us: STALL_US,
            cores: vec![],
            periodic_stalls: None,
        };
        let mut w = HostWindow {
            cyclictest_before: Measured::Measured(run(2)),
            cyclictest_after: Measured::Measured(run(3)),
            probe_before: probe.clone(),
            probe_after: probe,
            steal: StealBeside::of(Some(120.0), Some(40.0), Some(20.0)),
        };
        assert_eq!(w.misses_expected(), Some(5));
        // The host took twice as much during the run as beside it: twice the deadlines.
        let e = Expected::default().beside(&w, 10.0);
        let passed = w.deadlines_passed().unwrap();
        assert_eq!(e.deadlines_at_run_steal, Some(2.0 * passed as f64));
        w.steal = None;
        assert_eq!(
            Expected::default().beside(&w, 10.0).deadlines_at_run_steal,
            None
        );
        w.cyclictest_after = Measured::NotMeasured {
            not_measured: INSTALL_HINT.into(),
        };
        assert_eq!(w.misses_expected(), None);
    }

    #[test]
    fn the_probe_counts_gaps_by_threshold() {
        // A clock read every 20 ns for 10 ms, with a 60 us, a 150 us and a 3 ms jump, and
        // a rest of 2 ms after every spin window (not a gap).
        let jumps = [(1_000, 60_000), (2_000, 150_000), (3_000, 3_000_000)];
        let (t, mut i) = (Cell::new(0u64), 0u64);
        let clock = || {
            i += 1;
            t.set(t.get() + jumps.iter().find(|j| j.0 == i).map_or(20, |j| j.1));
            t.get()
        };
        let rest = || t.set(t.get() + 2_000_000);
        let g = count_gaps(clock, rest, 10_000_000, 100_000, 0, String::new());
        assert_eq!(
            (g.gaps_over_stall, g.gaps_over_deadline, g.gaps_over_1ms),
            (3, 2, 1)
        );
        assert_eq!(g.longest_gap_us, 3_000.0);
        assert!(g.reads > 50_000);
        // Spin windows of 0.9 ms (one of them 3 ms longer) and rests of 2 ms in 10 ms.
        assert!(g.spun_s > 0.0035 && g.spun_s < 0.006, "{}", g.spun_s);
    }

    #[test]
    fn the_pause_share_is_the_pause_left_at_a_random_instant() {
        // One 100 us pause among 20 ns reads.
        let (t, mut i) = (Cell::new(0u64), 0u64);
        let clock = || {
            i += 1;
            t.set(t.get() + if i == 5_000 { 100_000 } else { 20 });
            t.get()
        };
        let g = count_gaps(clock, || {}, 5_000_000, 1_000_000, 0, String::new());
        let spun_ns = g.spun_s * 1e9;
        let share = |x: f64| g.pause_share.iter().find(|p| p.0 == x).unwrap().1;
        assert!((share(1.0) - 99_000.0 / spun_ns).abs() < 1e-12);
        assert!((share(50.0) - 50_000.0 / spun_ns).abs() < 1e-12);
        assert_eq!(share(100.0), 0.0);
        assert_eq!(share(10_000.0), 0.0);
    }

    #[test]
    fn the_pause_floor_is_where_the_tail_share_is_left() {
        let core = vec![(10.0, 0.02), (20.0, 0.01), (30.0, 0.0)];
        let floor = PauseFloor::from_shares(&[core.clone(), core]).unwrap();
        // Together, the pauses are one core's; independent, either hop waits (twice the share).
        assert_eq!(floor.p99_together_us, Some(20.0));
        assert_eq!(floor.p99_independent_us, Some(25.0));
        assert!((floor.p999_together_us.unwrap() - 29.0).abs() < 1e-9);
        assert!((floor.p999_independent_us.unwrap() - 29.5).abs() < 1e-9);
        // A host that never pauses puts no floor; one paused beyond the grid, none known.
        let calm = PauseFloor::from_shares(&[vec![(1.0, 0.0), (2.0, 0.0)]]).unwrap();
        assert_eq!(calm.p99_independent_us, Some(0.0));
        let stuck = PauseFloor::from_shares(&[vec![(1.0, 0.5), (2.0, 0.5)]]).unwrap();
        assert_eq!(stuck.p999_together_us, None);
        assert_eq!(PauseFloor::from_shares(&[]), None);
    }

    #[test]
    fn the_probe_reports_every_core() {
        let p = probe_gaps(0.02, 1000, 1).unwrap();
        assert_eq!(p.cores.iter().map(|c| c.cpu).collect::<Vec<_>>(), CORES);
        assert!(p.cores.iter().all(|c| c.reads > 1000));
    }
}
