//! The second process of a measurement: how the parent starts it and waits for it, and
//! what it does (the `bench-peer` binary dispatches [`PeerCommand`]).

use crate::{
    PARENT_CPU, PEER_CPU, PEER_TIMEOUT, PEER_TIMEOUT_NS, floor, hog, iceoryx_raw, loops, uds,
};
use anyhow::{Context, Result, anyhow, bail};
use runtime::clock::now_ns;
use runtime::realtime;
use serde::Serialize;
use std::io::{Read, Write};
use std::os::fd::AsRawFd;
use std::path::PathBuf;
use std::process::{Child, ChildStdin, ChildStdout, Command, Stdio};
use std::sync::OnceLock;
use std::time::Duration;

// ---------------------------------------------------------------------------------------
// Conditions of a measurement: pinning, PM QoS, timer slack.

/// The executable started as the peer: `bench-peer` beside the current executable unless
/// [`set_peer_executable`] said otherwise (an integration test lives elsewhere; it passes
/// `env!("CARGO_BIN_EXE_bench-peer")`).
static PEER_EXE: OnceLock<PathBuf> = OnceLock::new();

/// Starts peers from `path` instead of the current executable (first call wins).
pub fn set_peer_executable(path: impl Into<PathBuf>) {
    let _ = PEER_EXE.set(path.into());
}

fn peer_executable() -> Result<PathBuf> {
    match PEER_EXE.get() {
        Some(path) => Ok(path.clone()),
        None => Ok(std::env::current_exe()
            .context("cannot locate this executable to find bench-peer beside it")?
            .with_file_name("bench-peer")),
    }
}

fn describe(result: Result<(), String>, granted: String) -> String {
    match result {
        Ok(()) => granted,
        Err(e) => format!("refused ({e})"),
    }
}

/// Switches the calling thread to SCHED_FIFO at `priority`; says what the OS granted.
pub(crate) fn set_fifo(priority: i32) -> String {
    describe(
        realtime::set_fifo(priority),
        format!("SCHED_FIFO {priority}"),
    )
}

/// Pins the calling thread to [`PARENT_CPU`] and sets up the other conditions; restores
/// the thread's affinity, timer slack and scheduling policy when dropped (the PM QoS request stays: it is
/// held for the life of the process).
pub struct Conditions {
    affinity: Option<libc::cpu_set_t>,
    timer_slack: Option<libc::c_ulong>,
    /// The thread's scheduling policy before [`Conditions::fifo`], restored on drop.
    scheduler: Option<(i32, libc::sched_param)>,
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
            scheduler: None,
        }
    }

    /// Runs the calling thread as SCHED_FIFO at `priority` until these conditions are
    /// dropped, as `hil run` runs its loop in real time; what the OS granted is added to
    /// `pinned`.
    pub fn fifo(&mut self, priority: i32) {
        if self.scheduler.is_none() {
            // SAFETY: reads the calling thread's policy into a plain struct.
            self.scheduler = unsafe {
                let mut param: libc::sched_param = std::mem::zeroed();
                let policy = libc::sched_getscheduler(0);
                (policy >= 0 && libc::sched_getparam(0, &mut param) == 0).then_some((policy, param))
            };
        }
        self.pinned = format!("{}, {}", self.pinned, set_fifo(priority));
    }

    /// The `pinned` field of a result: both sides.
    pub fn pinned_with(&self, peer: &PeerReport) -> String {
        format!("parent: {}; peer: {}", self.pinned, peer.pinned)
    }

    /// The result of a ping-pong of `n` timed rounds under these conditions; `method`
    /// says what the timed interval holds.
    pub fn ping_pong(
        &self,
        name: &str,
        timing: &runtime::timing::CycleTiming,
        peer: &PeerReport,
        n: usize,
        method: &str,
    ) -> crate::LatencyResult {
        let notes = format!(
            "{method}; {}; {} warm-up rounds",
            self.pm_qos_with(peer),
            crate::warmup_rounds(n)
        );
        crate::LatencyResult::from_timing(name, timing, self.pinned_with(peer), notes)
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
            if let Some((policy, param)) = &self.scheduler {
                libc::sched_setscheduler(0, *policy, param);
            }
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
pub struct PeerReport {
    pub pinned: String,
    pub pm_qos: String,
}

// ---------------------------------------------------------------------------------------
// The peer process, seen from the parent.

/// A running peer: killed and reaped on drop unless [`Peer::finish`] ran.
pub struct Peer {
    child: Option<Child>,
    stdin: Option<ChildStdin>,
    stdout: ChildStdout,
    what: String,
}

impl Peer {
    /// Starts `bench-peer <role>` with stdin and stdout piped (stdout carries the ready
    /// line; closing stdin tells the peer to exit), stderr inherited.
    pub fn spawn(role: &PeerRole) -> Result<Peer> {
        let exe = peer_executable()?;
        let args = role.argv();
        let what = format!("bench peer `{}`", args[0]);
        let mut child = Command::new(&exe)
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
pub(crate) fn die_with_parent() {
    // SAFETY: prctl with PR_SET_PDEATHSIG takes a signal number.
    unsafe { libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGKILL as libc::c_ulong) };
}

/// Sets up a peer: dies with its parent, pinned to `cpu`, PM QoS and timer slack held.
pub(crate) fn peer_setup(cpu: usize) -> PeerReport {
    die_with_parent();
    let pinned = describe(realtime::pin_to_cpu(cpu), format!("cpu {cpu}"));
    let pm_qos = describe(realtime::hold_cpu_dma_latency(0), "held at 0 us".into());
    let _ = realtime::minimise_timer_slack();
    PeerReport { pinned, pm_qos }
}

/// Tells the parent the peer is ready (one line on stdout).
pub(crate) fn signal_ready(report: &PeerReport) -> Result<()> {
    let mut out = std::io::stdout().lock();
    writeln!(out, "ready\t{}\t{}", report.pinned, report.pm_qos)?;
    out.flush()?;
    Ok(())
}

/// Waits until the parent closes our stdin (or dies): the peer's signal to leave, so
/// its ports and mappings outlive every message the parent still has to read.
pub(crate) fn wait_for_parent_to_finish() {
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
#[derive(Default)]
pub struct SpinBudget {
    polls: u32,
    deadline_ns: u64,
}

impl SpinBudget {
    pub fn new() -> SpinBudget {
        SpinBudget::default()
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

/// The `bench-peer` command line: the second process of a measurement.
#[derive(Debug, clap::Parser)]
#[command(
    name = "bench-peer",
    about = "The second process of a `hil bench` measurement (started by the bench, not by hand)"
)]
pub struct PeerCommand {
    #[command(subcommand)]
    pub role: PeerRole,
}

/// Wait strategy of the raw iceoryx2 baseline.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum, Serialize)]
#[serde(rename_all = "kebab-case")]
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

/// A measurement's rounds: how many (after the warm-up) and the peer's core.
#[derive(Debug, Clone, PartialEq, clap::Args, Serialize)]
pub struct Rounds {
    #[arg(long)]
    pub n: usize,
    #[arg(long, default_value_t = PEER_CPU)]
    pub cpu: usize,
}

impl Rounds {
    /// `n` rounds with the peer on [`PEER_CPU`].
    pub fn on_peer_cpu(n: usize) -> Rounds {
        Rounds { n, cpu: PEER_CPU }
    }
}

/// The peer's side of a ping-pong through the file or socket at `path`.
#[derive(Debug, Clone, PartialEq, clap::Args, Serialize)]
pub struct PathPeerArgs {
    #[arg(long)]
    pub path: PathBuf,
    #[command(flatten)]
    pub rounds: Rounds,
}

/// The raw iceoryx2 peer of run `run_id`.
#[derive(Debug, Clone, PartialEq, clap::Args, Serialize)]
pub struct RunPeerArgs {
    #[arg(long)]
    pub run_id: String,
    #[arg(long, value_enum)]
    pub wait: RawWait,
    #[command(flatten)]
    pub rounds: Rounds,
}

/// The controller node over the Unix socket `path`.
#[derive(Debug, Clone, PartialEq, clap::Args, Serialize)]
pub struct SocketController {
    #[arg(long)]
    pub path: PathBuf,
    #[arg(long)]
    pub scenario: PathBuf,
    #[arg(long)]
    pub controller: String,
    /// The control rate the plant runs at (overrides the scenario's).
    #[arg(long)]
    pub rate_hz: Option<f64>,
    #[arg(long, default_value_t = PEER_CPU)]
    pub cpu: usize,
    /// Run as SCHED_FIFO at this priority (real time).
    #[arg(long)]
    pub fifo: Option<i32>,
}

/// What the peer does; the parent builds one and [`Peer::spawn`] turns it into the
/// peer's command line, so both sides share one definition of every argument.
#[derive(Debug, Clone, PartialEq, clap::Subcommand, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum PeerRole {
    /// Answer pings on a shared cache line in the file `--path`.
    Floor(PathPeerArgs),
    /// Answer states with torques over iceoryx2 in run `--run-id`.
    IceoryxRaw(RunPeerArgs),
    /// Answer states with torques over the Unix socket `--path`.
    Uds(PathPeerArgs),
    /// Run the controller node answering the plant over the Unix socket `--path`.
    UdsController(SocketController),
    /// Burn CPU until killed (see [`hog`]).
    Hog,
}

impl PeerRole {
    /// The peer's command line: the role, then its arguments.
    fn argv(&self) -> Vec<String> {
        match serde_json::to_value(self).expect("peer roles serialise") {
            serde_json::Value::String(role) => vec![role],
            serde_json::Value::Object(map) => {
                let (role, args) = map.into_iter().next().expect("one role");
                std::iter::once(role)
                    .chain(runtime::cli::to_argv(&args))
                    .collect()
            }
            other => panic!("unexpected peer role {other}"),
        }
    }
}

impl PeerCommand {
    pub fn execute(self) -> Result<()> {
        match self.role {
            PeerRole::Floor(a) => floor::peer(&a.path, a.rounds.n, a.rounds.cpu),
            PeerRole::IceoryxRaw(r) => {
                iceoryx_raw::peer(&r.run_id, r.rounds.n, r.wait, r.rounds.cpu)
            }
            PeerRole::Uds(a) => uds::peer(&a.path, a.rounds.n, a.rounds.cpu),
            PeerRole::UdsController(c) => loops::uds_controller_peer(&c),
            PeerRole::Hog => hog::peer(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    /// Every role the parent builds comes back unchanged through its command line.
    #[test]
    fn roles_survive_their_command_line() {
        for role in [
            PeerRole::Floor(PathPeerArgs {
                path: "/dev/shm/x".into(),
                rounds: Rounds::on_peer_cpu(20),
            }),
            PeerRole::IceoryxRaw(RunPeerArgs {
                run_id: "r".into(),
                wait: RawWait::Event,
                rounds: Rounds { n: 5, cpu: 0 },
            }),
            PeerRole::UdsController(SocketController {
                path: "/tmp/s".into(),
                scenario: "a.toml".into(),
                controller: "pd".into(),
                rate_hz: Some(2000.0),
                cpu: 1,
                fifo: Some(79),
            }),
            PeerRole::Hog,
        ] {
            let argv = std::iter::once("bench-peer".to_string()).chain(role.argv());
            assert_eq!(PeerCommand::try_parse_from(argv).unwrap().role, role);
        }
    }
}
