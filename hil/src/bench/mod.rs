//! Latency baselines for the benchmark (issue "Latency benchmarks on 2 cores"): what one
//! round trip of the framework's messages (`State` out, `Torque` back) costs between two
//! processes pinned to cores 0 and 1, by transport.
//!
//! - [`floor`]: two processes spinning on one shared cache line, no library at all.
//! - [`iceoryx_raw`]: raw iceoryx2 pub-sub ping-pong, busy-polled or woken by events.
//! - [`uds`]: a Unix-domain socket ping-pong with blocking reads, and the framework's
//!   control loop (plant -> controller -> plant) over that socket.
//! - [`hog`]: a CPU hog for the "under load" variants.
//!
//! The measuring side is the calling process (pinned to core 0 while it measures, its
//! previous affinity restored afterwards). The peer is the same `hil` executable started
//! with the hidden subcommand `hil bench-peer ...` (see [`PeerCommand`]), pinned to
//! core 1, so nothing else needs building. Every peer is killed if the measurement fails
//! (a drop guard), and dies with its parent (`PR_SET_PDEATHSIG`).
//!
//! Both sides of every measurement hold the PM QoS request `/dev/cpu_dma_latency = 0`
//! (on this VM it makes sleeping wake-ups 3-4x faster) and a 1 ns timer slack, whether
//! or not the measurement sleeps, so all baselines run under the same conditions. The
//! PM QoS request is system-wide and lasts for the life of the process that holds it.

pub mod floor;
pub mod hog;
pub mod iceoryx_raw;
pub mod uds;

use anyhow::{Context, Result, anyhow, bail};
use ipc_types::clock::now_ns;
use ipc_types::messages::{State, Torque};
use ipc_types::realtime;
use ipc_types::timing::CycleTiming;
use serde::Serialize;
use std::io::{Read, Write};
use std::os::fd::AsRawFd;
use std::path::PathBuf;
use std::process::{Child, ChildStdin, ChildStdout, Command, Stdio};
use std::sync::OnceLock;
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
const PEER_TIMEOUT: Duration = Duration::from_secs(15);
const PEER_TIMEOUT_NS: u64 = 15_000_000_000;

/// Round trips run before recording, so caches, TLBs, page tables and the peer's
/// branch predictors are warm: 10% of `n`, at least 1000, at most 20 000. Both sides
/// compute it from `n`, so the peer knows the total without being told.
pub fn warmup_rounds(n: usize) -> usize {
    (n / 10).clamp(1_000, 20_000)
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
    /// Percentiles of the latencies recorded in `timing` (empty timing: all zero).
    pub fn from_timing(
        name: impl Into<String>,
        timing: &CycleTiming,
        pinned: impl Into<String>,
        notes: impl Into<String>,
    ) -> LatencyResult {
        let counters = timing.counters();
        let l = counters.latency_us;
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
            curve: timing.percentile_curve(),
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
        controller_id: u64::from(std::process::id()),
        dof: state.dof,
        _reserved: 0,
        u,
    }
}

/// SIGINT/SIGTERM (the `hil` command's handler sets the flag) ends a measurement as an
/// error, so its peers are killed and its files removed by their drop guards.
pub(crate) fn check_interrupted() -> Result<()> {
    if ipc_types::link::termination::requested() {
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

// ---------------------------------------------------------------------------------------
// Conditions of a measurement: pinning, PM QoS, timer slack.

/// The executable started as the peer: `hil` itself unless [`set_peer_executable`] said
/// otherwise (an integration test is not `hil`; it passes `env!("CARGO_BIN_EXE_hil")`).
static PEER_EXE: OnceLock<PathBuf> = OnceLock::new();

/// Starts peers from `path` instead of the current executable (first call wins).
pub fn set_peer_executable(path: impl Into<PathBuf>) {
    let _ = PEER_EXE.set(path.into());
}

fn peer_executable() -> Result<PathBuf> {
    match PEER_EXE.get() {
        Some(path) => Ok(path.clone()),
        None => std::env::current_exe().context("cannot find the hil executable to start a peer"),
    }
}

fn describe(result: Result<(), String>, granted: String) -> String {
    match result {
        Ok(()) => granted,
        Err(e) => format!("refused ({e})"),
    }
}

/// Pins the calling thread to [`PARENT_CPU`] and sets up the other conditions; restores
/// the thread's affinity and timer slack when dropped (the PM QoS request stays: it is
/// held for the life of the process).
pub(crate) struct Conditions {
    affinity: Option<libc::cpu_set_t>,
    timer_slack: Option<libc::c_ulong>,
    pub pinned: String,
    pub pm_qos: String,
}

impl Conditions {
    pub fn apply() -> Conditions {
        // SAFETY: cpu_set_t is plain data; sched_getaffinity writes at most its size.
        let affinity = unsafe {
            let mut set: libc::cpu_set_t = std::mem::zeroed();
            (libc::sched_getaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &mut set) == 0)
                .then_some(set)
        };
        // SAFETY: PR_GET_TIMERSLACK takes no argument and returns the slack.
        let slack = unsafe { libc::prctl(libc::PR_GET_TIMERSLACK) };
        let pinned = describe(
            realtime::pin_to_cpu(PARENT_CPU),
            format!("cpu {PARENT_CPU}"),
        );
        let pm_qos = describe(realtime::hold_cpu_dma_latency(0), "held at 0 us".into());
        let _ = realtime::minimise_timer_slack();
        Conditions {
            affinity,
            timer_slack: (slack >= 0).then_some(slack as libc::c_ulong),
            pinned,
            pm_qos,
        }
    }

    /// The `pinned` field of a result: both sides.
    pub fn pinned_with(&self, peer: &PeerReport) -> String {
        format!("parent: {}; peer: {}", self.pinned, peer.pinned)
    }

    /// The PM QoS part of a result's notes: both sides.
    pub fn pm_qos_with(&self, peer: &PeerReport) -> String {
        format!(
            "cpu_dma_latency: parent {}, peer {}; timer slack 1 ns on both sides",
            self.pm_qos, peer.pm_qos
        )
    }
}

impl Drop for Conditions {
    fn drop(&mut self) {
        // SAFETY: restores values read from the kernel for this same thread.
        unsafe {
            if let Some(set) = &self.affinity {
                libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), set);
            }
            if let Some(slack) = self.timer_slack {
                libc::prctl(libc::PR_SET_TIMERSLACK, slack);
            }
        }
    }
}

/// What a peer reported when it became ready.
#[derive(Debug, Clone, Default)]
pub(crate) struct PeerReport {
    pub pinned: String,
    pub pm_qos: String,
}

// ---------------------------------------------------------------------------------------
// The peer process, seen from the parent.

/// A running peer: killed and reaped on drop unless [`Peer::finish`] ran.
pub(crate) struct Peer {
    child: Option<Child>,
    stdin: Option<ChildStdin>,
    stdout: ChildStdout,
    what: String,
}

impl Peer {
    /// Starts `hil bench-peer <args>` with stdin and stdout piped (stdout carries the
    /// ready line; closing stdin tells the peer to exit), stderr inherited.
    pub fn spawn(args: &[String]) -> Result<Peer> {
        let exe = peer_executable()?;
        let what = format!("bench peer `{}`", args.first().map_or("", |s| s.as_str()));
        let mut child = Command::new(&exe)
            .arg("bench-peer")
            .args(args)
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit())
            .spawn()
            .with_context(|| format!("cannot start {what} ({})", exe.display()))?;
        let stdin = child.stdin.take();
        let stdout = child.stdout.take().expect("piped stdout");
        Ok(Peer {
            child: Some(child),
            stdin,
            stdout,
            what,
        })
    }

    /// Waits for the peer's ready line (`ready\t<pinned>\t<pm qos>`).
    pub fn wait_ready(&mut self) -> Result<PeerReport> {
        let line = read_line_within(&mut self.stdout, PEER_TIMEOUT)
            .with_context(|| format!("{} did not become ready", self.what))?;
        let mut fields = line.split('\t');
        if fields.next() != Some("ready") {
            bail!("{} sent `{line}` instead of its ready line", self.what);
        }
        Ok(PeerReport {
            pinned: fields.next().unwrap_or("unknown").to_string(),
            pm_qos: fields.next().unwrap_or("unknown").to_string(),
        })
    }

    /// Closes the peer's stdin (its signal to leave) and waits for a successful exit.
    pub fn finish(mut self) -> Result<()> {
        drop(self.stdin.take());
        let mut child = self.child.take().expect("child present until finish");
        let start = std::time::Instant::now();
        loop {
            if let Some(status) = child.try_wait()? {
                if status.success() {
                    return Ok(());
                }
                bail!("{} failed: {status}", self.what);
            }
            if start.elapsed() > PEER_TIMEOUT {
                let _ = child.kill();
                let _ = child.wait();
                bail!("{} did not exit; killed", self.what);
            }
            std::thread::sleep(Duration::from_millis(2));
        }
    }

    /// The peer's process id.
    pub fn pid(&self) -> u32 {
        self.child.as_ref().map_or(0, |c| c.id())
    }

    /// Whether the peer has exited (a cheap check for the parent's wait loops).
    pub fn exited(&mut self) -> bool {
        self.child
            .as_mut()
            .is_some_and(|c| matches!(c.try_wait(), Ok(Some(_))))
    }
}

impl Drop for Peer {
    fn drop(&mut self) {
        if let Some(mut child) = self.child.take() {
            let _ = child.kill();
            let _ = child.wait();
        }
    }
}

/// Reads one line from a pipe, giving up after `timeout` or at end of file.
fn read_line_within(pipe: &mut ChildStdout, timeout: Duration) -> Result<String> {
    let deadline = now_ns() + timeout.as_nanos() as u64;
    let mut line = Vec::new();
    loop {
        let left_ms = deadline.saturating_sub(now_ns()) / 1_000_000;
        if left_ms == 0 {
            bail!("timed out after {:.0} s", timeout.as_secs_f64());
        }
        let mut fd = libc::pollfd {
            fd: pipe.as_raw_fd(),
            events: libc::POLLIN,
            revents: 0,
        };
        // SAFETY: one valid pollfd.
        let rc = unsafe { libc::poll(&mut fd, 1, left_ms.min(100) as libc::c_int) };
        if rc < 0 {
            let e = std::io::Error::last_os_error();
            if e.kind() == std::io::ErrorKind::Interrupted {
                continue;
            }
            return Err(anyhow!("poll on the peer's pipe failed: {e}"));
        }
        if rc == 0 {
            continue;
        }
        let mut byte = [0u8; 1];
        match pipe.read(&mut byte)? {
            0 => bail!("the peer exited before it was ready (see its error above)"),
            _ if byte[0] == b'\n' => return Ok(String::from_utf8_lossy(&line).into_owned()),
            _ => line.push(byte[0]),
        }
    }
}

// ---------------------------------------------------------------------------------------
// The peer process, seen from inside.

/// Makes the kernel SIGKILL this process when its parent dies, so no peer outlives a
/// crashed or killed measurement.
fn die_with_parent() {
    // SAFETY: prctl with PR_SET_PDEATHSIG takes a signal number.
    unsafe { libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGKILL as libc::c_ulong) };
}

/// Sets up a peer: dies with its parent, pinned to `cpu`, PM QoS and timer slack held.
fn peer_setup(cpu: usize) -> PeerReport {
    die_with_parent();
    let pinned = describe(realtime::pin_to_cpu(cpu), format!("cpu {cpu}"));
    let pm_qos = describe(realtime::hold_cpu_dma_latency(0), "held at 0 us".into());
    let _ = realtime::minimise_timer_slack();
    PeerReport { pinned, pm_qos }
}

/// Tells the parent the peer is ready (one line on stdout).
fn signal_ready(report: &PeerReport) -> Result<()> {
    let mut out = std::io::stdout().lock();
    writeln!(out, "ready\t{}\t{}", report.pinned, report.pm_qos)?;
    out.flush()?;
    Ok(())
}

/// Waits until the parent closes our stdin (or dies): the peer's signal to leave, so
/// its ports and mappings outlive every message the parent still has to read.
fn wait_for_parent_to_finish() {
    let mut sink = [0u8; 64];
    let mut stdin = std::io::stdin().lock();
    while let Ok(n) = stdin.read(&mut sink) {
        if n == 0 {
            break;
        }
    }
}

/// A deadline for spin loops that costs no clock read on the fast path: the clock is
/// first read after 4096 polls (the deadline is set then) and then every 4096 polls, so a
/// dead or stopped peer turns into an error after about [`PEER_TIMEOUT`].
pub(crate) struct SpinBudget {
    polls: u32,
    deadline_ns: u64,
}

impl SpinBudget {
    pub fn new() -> SpinBudget {
        SpinBudget {
            polls: 0,
            deadline_ns: 0,
        }
    }

    /// Counts one poll; true when the wait has lasted too long.
    #[inline]
    pub fn exhausted(&mut self) -> bool {
        self.polls = self.polls.wrapping_add(1);
        if !self.polls.is_multiple_of(4096) {
            return false;
        }
        let now = now_ns();
        if self.deadline_ns == 0 {
            self.deadline_ns = now + PEER_TIMEOUT_NS;
        }
        now > self.deadline_ns
    }
}

/// The hidden `hil bench-peer` subcommand: the second process of a baseline.
#[derive(Debug, clap::Args)]
pub struct PeerCommand {
    #[command(subcommand)]
    pub role: PeerRole,
}

/// Wait strategy of the raw iceoryx2 baseline.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum, Serialize)]
pub enum RawWait {
    /// Both sides busy-poll their subscriber.
    Spin,
    /// Publish + notify; the other side blocks on its listener, then receives.
    Event,
}

impl RawWait {
    pub fn as_str(self) -> &'static str {
        match self {
            RawWait::Spin => "spin",
            RawWait::Event => "event",
        }
    }
}

#[derive(Debug, clap::Subcommand)]
pub enum PeerRole {
    /// Answer pings on a shared cache line in the file `--path`.
    Floor {
        #[arg(long)]
        path: PathBuf,
        #[arg(long)]
        n: usize,
        #[arg(long, default_value_t = PEER_CPU)]
        cpu: usize,
    },
    /// Answer states with torques over iceoryx2 in run `--run-id`.
    IceoryxRaw {
        #[arg(long)]
        run_id: String,
        #[arg(long)]
        n: usize,
        #[arg(long, value_enum)]
        wait: RawWait,
        #[arg(long, default_value_t = PEER_CPU)]
        cpu: usize,
    },
    /// Answer states with torques over the Unix socket `--path`.
    Uds {
        #[arg(long)]
        path: PathBuf,
        #[arg(long)]
        n: usize,
        #[arg(long, default_value_t = PEER_CPU)]
        cpu: usize,
    },
    /// Run a controller answering the plant over the Unix socket `--path`.
    UdsController {
        #[arg(long)]
        path: PathBuf,
        #[arg(long)]
        scenario: PathBuf,
        #[arg(long)]
        controller: String,
        /// The control rate the plant runs at (overrides the scenario's).
        #[arg(long)]
        rate_hz: Option<f64>,
        #[arg(long, default_value_t = PEER_CPU)]
        cpu: usize,
    },
    /// Burn CPU until killed (see [`hog`]).
    Hog,
}

impl PeerCommand {
    pub fn execute(self) -> Result<()> {
        match self.role {
            PeerRole::Floor { path, n, cpu } => floor::peer(&path, n, cpu),
            PeerRole::IceoryxRaw {
                run_id,
                n,
                wait,
                cpu,
            } => iceoryx_raw::peer(&run_id, n, wait, cpu),
            PeerRole::Uds { path, n, cpu } => uds::peer(&path, n, cpu),
            PeerRole::UdsController {
                path,
                scenario,
                controller,
                rate_hz,
                cpu,
            } => uds::controller_peer(&path, &scenario, &controller, rate_hz, cpu),
            PeerRole::Hog => hog::peer(),
        }
    }
}
