//! The benchmark suite behind `hil bench`: every comparison inside one run, because the
//! host's speed drifts between minutes.
//!
//! - Baselines: what one round trip of the framework's messages (`State` out, `Torque`
//!   back) costs between two processes pinned to cores 0 and 1, by transport: [`floor`]
//!   (two processes spinning on one shared cache line, no library at all),
//!   [`iceoryx_raw`] (raw iceoryx2 ping-pong, busy-polled or woken by events), [`uds`]
//!   (a Unix-domain socket ping-pong with blocking reads).
//! - [`loops`]: the framework's control loop, the very same nodes and schedules, over
//!   each transport: a Unix socket, iceoryx2 between threads, direct calls.
//! - [`suite`]: the whole benchmark, with the three-process real-time runs, and
//!   [`report`]: `bench.json`, `bench.md`, `latency.png` and the targets' verdicts.
//! - [`hog`]: a CPU hog for the "under load" variants (and `stress-ng`, when installed).
//! - [`host`]: the host's own floor beside every real-time run: cyclictest and a
//!   clock-gap probe on the same cores, right before and right after it.
//! - [`languages`]: the loop with its controller in C or Python on the client library.
//! - [`viewer`]: what a live view (`hil top`) attached to a run costs its loop.
//!
//! The measuring side is the calling process (pinned to core 0 while it measures, its
//! previous affinity restored afterwards). The peer is the `bench-peer` executable built
//! beside `hil` ([`peer`]), pinned to core 1. Every peer is killed if the measurement
//! fails (a drop guard), and dies with its parent (`PR_SET_PDEATHSIG`).
//!
//! Both sides of every measurement hold the PM QoS request `/dev/cpu_dma_latency = 0`
//! (shallow idle states make sleeping wake-ups faster: docs/REALTIME.md) and a 1 ns
//! timer slack, whether
//! or not the measurement sleeps, so all baselines run under the same conditions. The
//! PM QoS request is system-wide and lasts for the life of the process that holds it.

pub mod floor;
pub mod hog;
pub mod host;
pub mod iceoryx_raw;
pub mod languages;
pub mod loops;
pub mod peer;
pub mod periodic;
pub mod report;
pub mod settings;
pub mod steal;
pub mod suite;
pub mod uds;
pub mod viewer;

/// Where the suite's progress lines go: standard error, or a hook (`hil bench` shows
/// them above a spinner on a terminal).
type ProgressHook = Box<dyn Fn(&str) + Send + Sync>;
static PROGRESS: std::sync::OnceLock<ProgressHook> = std::sync::OnceLock::new();

/// Sends the suite's progress lines to `hook` instead of standard error (once).
pub fn on_progress(hook: impl Fn(&str) + Send + Sync + 'static) {
    let _ = PROGRESS.set(Box::new(hook));
}

pub(crate) fn progress(line: &str) {
    match PROGRESS.get() {
        Some(hook) => hook(line),
        None => eprintln!("{line}"),
    }
}

pub use peer::{Conditions, Peer, PeerReport, RawWait, SpinBudget};
pub(crate) use peer::{die_with_parent, peer_setup, signal_ready, wait_for_parent_to_finish};

use anyhow::{Result, bail};
use ipc_types::messages::{State, Torque};
use runtime::clock::now_ns;
use runtime::timing::CycleTiming;
use serde::Serialize;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Duration;

/// Round trips of a full measurement.
pub const ROUND_TRIPS: usize = 200_000;
/// Round trips of a quick measurement.
pub const QUICK_ROUND_TRIPS: usize = 20_000;
/// Core of the measuring process.
pub const PARENT_CPU: usize = 0;
/// Core of the peer process.
pub const PEER_CPU: usize = 1;

/// How long a peer may take to come up, and either side may wait for the other before
/// the measurement is abandoned as broken (a dead or stopped peer is an error, never a hang).
pub(crate) const PEER_TIMEOUT: Duration = Duration::from_secs(15);
pub(crate) const PEER_TIMEOUT_NS: u64 = 15_000_000_000;

/// Round trips run before recording, so caches, TLBs, page tables and the peer's
/// branch predictors are warm: 10% of `n`, at least 1000, at most 20 000. Both sides
/// compute it from `n`, so the peer knows the total without being told.
pub fn warmup_rounds(n: usize) -> usize {
    (n / 10).clamp(1_000, 20_000)
}

/// Times `n` round trips after [`warmup_rounds`]`(n)` unrecorded ones: `round(i)`
/// sends state `i` and returns the torque that answered it, which must answer `i`.
pub(crate) fn time_round_trips(
    n: usize,
    mut round: impl FnMut(u64) -> Result<Torque>,
) -> Result<CycleTiming> {
    let warmup = warmup_rounds(n);
    let mut timing = CycleTiming::new();
    for i in 1..=(warmup + n) as u64 {
        let start = now_ns();
        let torque = round(i)?;
        let end = now_ns();
        if torque.answers != i {
            bail!("round {i} was answered with {}", torque.answers);
        }
        if i > warmup as u64 {
            timing.on_time(end - start);
            timing.round_trip(end - start);
        }
        check_interrupted()?;
    }
    Ok(timing)
}

/// Latency distribution of one baseline (microseconds).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LatencyResult {
    pub name: String,
    pub p50_us: f64,
    pub p99_us: f64,
    pub p999_us: f64,
    pub p9999_us: f64,
    pub max_us: f64,
    /// Recorded round trips (warm-up excluded).
    pub samples: u64,
    /// Where each side ran, or why pinning was refused.
    pub pinned: String,
    /// Conditions and method: PM QoS, what is inside the timed interval, etc.
    pub notes: String,
    /// (percentile, us) pairs for figures.
    pub curve: Vec<(f64, f64)>,
}

impl LatencyResult {
    /// Percentiles of the round trips recorded in `timing` (state sent -> answering
    /// torque back where the state came from; empty timing: all zero).
    pub fn from_timing(
        name: impl Into<String>,
        timing: &CycleTiming,
        pinned: impl Into<String>,
        notes: impl Into<String>,
    ) -> LatencyResult {
        let counters = timing.counters();
        let l = counters.round_trip_us;
        LatencyResult {
            name: name.into(),
            p50_us: l.map_or(0.0, |l| l.p50),
            p99_us: l.map_or(0.0, |l| l.p99),
            p999_us: l.map_or(0.0, |l| l.p999),
            p9999_us: l.map_or(0.0, |l| l.p9999),
            max_us: l.map_or(0.0, |l| l.max),
            samples: counters.on_time,
            pinned: pinned.into(),
            notes: notes.into(),
            curve: timing.round_trip_curve(),
        }
    }

    /// One line for terminals: `name: p50 .. p99 .. p99.9 .. max (n samples)`.
    pub fn summary_line(&self) -> String {
        format!(
            "{}: p50 {:.2} us, p99 {:.2} us, p99.9 {:.2} us, p99.99 {:.2} us, max {:.1} us ({} samples)",
            self.name,
            self.p50_us,
            self.p99_us,
            self.p999_us,
            self.p9999_us,
            self.max_us,
            self.samples
        )
    }
}

// ---------------------------------------------------------------------------------------
// The messages of a round trip.

/// The state sent in round `seq`: a two-joint sample with every field set, so the bytes
/// moved are those of a real cycle (the struct has a fixed size whatever `dof` says).
pub(crate) fn bench_state(seq: u64) -> State {
    let x = seq as f64 * 1e-3;
    let mut q = [0.0; ipc_types::MAX_DOF];
    let mut dq = [0.0; ipc_types::MAX_DOF];
    q[0] = x.sin();
    q[1] = 0.5 * x;
    dq[0] = x.cos();
    dq[1] = 0.5;
    State {
        seq,
        stamp_ns: now_ns(),
        t: x,
        dof: 2,
        flags: 0,
        q,
        dq,
    }
}

/// The peer's answer to `state`: a torque answering its seq (the measuring side checks
/// it, so a lost or reordered message is an error, not a fast sample).
pub(crate) fn bench_torque(state: &State) -> Torque {
    let mut u = [0.0; ipc_types::MAX_DOF];
    u[0] = -3.0 * state.q[0] - state.dq[0];
    u[1] = -3.0 * state.q[1] - state.dq[1];
    Torque {
        answers: state.seq,
        stamp_ns: now_ns(),
        received_ns: 0,
        controller_id: u64::from(std::process::id()),
        dof: state.dof,
        flags: 0,
        u,
    }
}

/// SIGINT/SIGTERM (the `hil` command's handler sets the flag) ends a measurement as an
/// error, so its peers are killed and its files removed by their drop guards.
pub(crate) fn check_interrupted() -> Result<()> {
    if runtime::termination::requested() {
        bail!("interrupted");
    }
    Ok(())
}

/// A name unique within this process: `<prefix><pid>-<counter>`, so two measurements,
/// two test binaries or a leftover of a killed run never share a file or a service.
pub(crate) fn unique_name(prefix: &str) -> String {
    static COUNTER: AtomicU64 = AtomicU64::new(0);
    let k = COUNTER.fetch_add(1, Ordering::Relaxed);
    format!("{prefix}{}-{k}", std::process::id())
}

/// A fake filesystem root holding `files` (path under the root, text), for the tests of
/// what the bench reads from `/proc` and `/sys`.
#[cfg(test)]
pub(crate) fn fake_root(files: &[(&str, &str)]) -> std::path::PathBuf {
    use std::sync::atomic::{AtomicU32, Ordering};
    static N: AtomicU32 = AtomicU32::new(0);
    let root = std::env::temp_dir().join(format!(
        "hil-bench-root-{}-{}",
        std::process::id(),
        N.fetch_add(1, Ordering::Relaxed)
    ));
    for (path, text) in files {
        let file = root.join(path);
        std::fs::create_dir_all(file.parent().unwrap()).unwrap();
        std::fs::write(file, text).unwrap();
    }
    root
}
