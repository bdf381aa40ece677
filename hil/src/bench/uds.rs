//! A Unix-domain-socket transport of the same messages (a baseline transport, used only
//! for this comparison): a `SOCK_STREAM` socket carrying fixed-size frames, each frame the
//! bytes of one `State` or `Torque` exactly as they lie in memory.
//!
//! - [`measure`]: ping-pong with blocking reads (one `write` and one `read` per hop).
//! - [`control_loop`]: the framework's control loop (plant -> controller -> plant) over
//!   this socket. The calling process is the plant, stepping the same [`Plant`] the same
//!   way as the plant process (`plant/src/bin/plant/{realtime,lockstep}.rs`): ticks on
//!   absolute deadlines, the deadline at the next tick, the hold-then-brake policy, the
//!   period split at the torque's arrival, and the ground-truth computations; the peer is
//!   the same [`Controller`] stepped once per state. Not carried: the monitor streams
//!   (truth, telemetry, events), so compare it with `hil run --no-monitor`.
//!
//! The socket lives in a private directory (`$TMPDIR/hil-bench-uds-<pid>-<k>`, mode 0700),
//! removed at the end, also on error.

use super::{
    Conditions, LatencyResult, Peer, bench_state, bench_torque, peer_setup, signal_ready,
    unique_name, wait_for_parent_to_finish, warmup_rounds,
};
use anyhow::{Context, Result, bail};
use controller::Controller;
use ipc_types::MAX_DOF;
use ipc_types::clock::{now_ns, process_cpu_ns, sleep_then_spin_until_ns};
use ipc_types::messages::{State, Torque, plant_flags};
use ipc_types::timing::CycleTiming;
use plant::safety::{Arrival, Decision, FaultPolicy, HoldThenBrake, check_torque};
use plant::{Plant, cycle};
use scenario::Scenario;
use serde::Serialize;
use std::hint::black_box;
use std::io::{ErrorKind, Read, Write};
use std::os::fd::{AsRawFd, RawFd};
use std::os::unix::fs::DirBuilderExt;
use std::os::unix::net::{UnixListener, UnixStream};
use std::path::{Path, PathBuf};
use std::time::Duration;

/// Socket directories of this baseline are `$TMPDIR/<DIR_PREFIX><pid>-<k>`.
pub const DIR_PREFIX: &str = "hil-bench-uds-";

/// Spin before each tick, as the plant's default `--tick-spin-us 60`.
const TICK_SPIN_NS: u64 = 60_000;
/// Cycle 0 starts this long after the peer is ready (as the plant's `START_DELAY_NS`).
const START_DELAY_NS: u64 = 5_000_000;
/// A lockstep torque that takes longer than this means the controller is gone or stuck.
const LOCKSTEP_TIMEOUT: Duration = Duration::from_secs(5);
/// `Torque::answers` of the peer's last frame, which carries its CPU time instead.
const END_OF_RUN: u64 = u64::MAX;

// ---------------------------------------------------------------------------------------
// Frames: the messages' own bytes.

/// Messages whose memory may be sent as bytes and overwritten with received bytes.
///
/// # Safety
/// Implement only for `#[repr(C)]` structs made of `u64`, `f64`, `u32` and arrays of
/// them, laid out without padding: then every byte is initialised (so viewing the value
/// as `&[u8]` is sound) and every bit pattern is a valid value (so writing any received
/// bytes into it is sound). The sizes are asserted below.
unsafe trait Plain: Copy {}
// SAFETY: State is repr(C): u64, u64, f64, u32, u32, [f64; 7], [f64; 7]; no padding.
unsafe impl Plain for State {}
// SAFETY: Torque is repr(C): u64, u64, u64, u32, u32, [f64; 7]; no padding.
unsafe impl Plain for Torque {}
// The field sizes add up to the struct sizes, so there is no padding byte anywhere.
const _: () = assert!(std::mem::size_of::<State>() == 3 * 8 + 2 * 4 + 2 * 8 * MAX_DOF);
const _: () = assert!(std::mem::size_of::<Torque>() == 3 * 8 + 2 * 4 + 8 * MAX_DOF);

fn bytes_of<T: Plain>(value: &T) -> &[u8] {
    // SAFETY: `Plain` guarantees every byte of `T` is initialised.
    unsafe { std::slice::from_raw_parts(value as *const T as *const u8, size_of::<T>()) }
}

fn write_frame<T: Plain>(stream: &mut UnixStream, value: &T) -> std::io::Result<()> {
    stream.write_all(bytes_of(value))
}

fn read_frame<T: Plain>(stream: &mut UnixStream) -> std::io::Result<T> {
    // SAFETY: `Plain` guarantees all-zero, and any bytes read, are valid values of `T`.
    let mut value: T = unsafe { std::mem::zeroed() };
    let bytes =
        unsafe { std::slice::from_raw_parts_mut(&mut value as *mut T as *mut u8, size_of::<T>()) };
    stream.read_exact(bytes)?;
    Ok(value)
}

/// Waits until `fd` is readable or `deadline_ns` passes (`ppoll`: nanosecond timeout, not
/// `poll`'s milliseconds, which would be the whole period at 1 kHz). True when readable
/// (or hung up: the read then reports it). Past the deadline it still looks once without
/// waiting, as the framework's `Waiter` polls before it checks the deadline: a torque
/// already in the socket when a stalled plant resumes is accepted by both.
fn readable_before(fd: RawFd, deadline_ns: u64) -> Result<bool> {
    loop {
        let left = deadline_ns.saturating_sub(now_ns());
        let timeout = libc::timespec {
            tv_sec: (left / 1_000_000_000) as libc::time_t,
            tv_nsec: (left % 1_000_000_000) as libc::c_long,
        };
        let mut pfd = libc::pollfd {
            fd,
            events: libc::POLLIN,
            revents: 0,
        };
        // SAFETY: one valid pollfd, a valid timespec, no signal mask.
        let rc = unsafe { libc::ppoll(&mut pfd, 1, &timeout, std::ptr::null()) };
        match rc {
            0 => return Ok(false),
            r if r > 0 => return Ok(true),
            _ => {
                let e = std::io::Error::last_os_error();
                if e.kind() != ErrorKind::Interrupted {
                    bail!("ppoll on the socket failed: {e}");
                }
            }
        }
    }
}

/// The private socket directory, removed with everything in it on drop.
struct SocketDir {
    dir: PathBuf,
}

impl SocketDir {
    fn create() -> Result<SocketDir> {
        let dir = std::env::temp_dir().join(unique_name(DIR_PREFIX));
        std::fs::DirBuilder::new()
            .mode(0o700)
            .create(&dir)
            .with_context(|| format!("cannot create {}", dir.display()))?;
        let socket_dir = SocketDir { dir };
        // sun_path holds 108 bytes with the terminating NUL.
        if socket_dir.socket().as_os_str().len() >= 108 {
            bail!(
                "socket path {} is too long for a Unix socket; set TMPDIR to a shorter directory",
                socket_dir.socket().display()
            );
        }
        Ok(socket_dir)
    }

    fn socket(&self) -> PathBuf {
        self.dir.join("s")
    }
}

impl Drop for SocketDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.dir);
    }
}

/// Accepts the peer's connection, which it made before saying ready (so this never waits).
fn accept_peer(listener: &UnixListener) -> Result<UnixStream> {
    listener.set_nonblocking(true)?;
    let (stream, _) = listener
        .accept()
        .context("the peer said ready but has not connected")?;
    stream.set_nonblocking(false)?;
    Ok(stream)
}

// ---------------------------------------------------------------------------------------
// Ping-pong.

/// Round-trip latency of `n` state/torque ping-pongs over a Unix socket with blocking
/// reads, after [`warmup_rounds`]`(n)` unrecorded ones.
pub fn measure(n: usize) -> Result<LatencyResult> {
    let dir = SocketDir::create()?;
    let listener = UnixListener::bind(dir.socket())?;
    let conditions = Conditions::apply();
    let mut peer = Peer::spawn(&[
        "uds".into(),
        "--path".into(),
        dir.socket().display().to_string(),
        "--n".into(),
        n.to_string(),
        "--cpu".into(),
        super::PEER_CPU.to_string(),
    ])?;
    let report = peer.wait_ready()?;
    let mut stream = accept_peer(&listener)?;
    stream.set_read_timeout(Some(super::PEER_TIMEOUT))?;

    let warmup = warmup_rounds(n);
    let mut timing = CycleTiming::new();
    for i in 1..=(warmup + n) as u64 {
        let start = now_ns();
        write_frame(&mut stream, &bench_state(i))?;
        let torque: Torque = read_frame(&mut stream)
            .with_context(|| format!("the socket peer did not answer round {i}"))?;
        let end = now_ns();
        if torque.answers != i {
            bail!("round {i} was answered with {}", torque.answers);
        }
        if i > warmup as u64 {
            timing.on_time(end - start);
        }
        super::check_interrupted()?;
    }
    drop(stream);
    peer.finish()?;
    let notes = format!(
        "AF_UNIX SOCK_STREAM, fixed frames of the State (144 B) and Torque (88 B) bytes, \
         one write and one blocking read per hop; {}; {warmup} warm-up rounds",
        conditions.pm_qos_with(&report)
    );
    Ok(LatencyResult::from_timing(
        "uds",
        &timing,
        conditions.pinned_with(&report),
        notes,
    ))
}

/// The ping-pong peer: answer every state with its torque.
pub(crate) fn peer(path: &Path, n: usize, cpu: usize) -> Result<()> {
    let report = peer_setup(cpu);
    let mut stream = UnixStream::connect(path)
        .with_context(|| format!("cannot connect to {}", path.display()))?;
    stream.set_read_timeout(Some(super::PEER_TIMEOUT))?;
    signal_ready(&report)?;
    for i in 1..=(warmup_rounds(n) + n) as u64 {
        let state: State =
            read_frame(&mut stream).with_context(|| format!("no state for round {i}"))?;
        write_frame(&mut stream, &bench_torque(&state))?;
    }
    wait_for_parent_to_finish();
    Ok(())
}

// ---------------------------------------------------------------------------------------
// The control loop.

/// The control loop over the socket: timing and CPU of both sides.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct UdsLoopResult {
    pub scenario: String,
    pub controller: String,
    /// Paced by the clock (true) or lockstep (false).
    pub realtime: bool,
    pub rate_hz: f64,
    pub duration_s: f64,
    /// Cycles the plant ran.
    pub cycles: u64,
    /// Cycles whose torque arrived (valid) before the deadline.
    pub on_time: u64,
    pub misses: u64,
    pub max_consecutive_misses: u64,
    /// Torques answering an earlier state, rejected.
    pub stale_torques: u64,
    /// Ticks the plant itself reached more than a period late.
    pub overruns: u64,
    /// The brake engaged (hold-then-brake after too many consecutive misses).
    pub safe_stop: bool,
    /// Wall time of the loop (s).
    pub wall_s: f64,
    /// Cycles per second of wall time (the figure of merit in lockstep).
    pub cycles_per_s: f64,
    /// Plant (this process) CPU time over the loop's wall time.
    pub plant_cpu_share: f64,
    /// Controller (peer) CPU time over the loop's wall time.
    pub controller_cpu_share: f64,
    /// State sent -> matching torque received, per on-time cycle.
    pub latency: LatencyResult,
}

/// What the plant side measured.
struct PlantRun {
    timing: CycleTiming,
    overruns: u64,
    wall_ns: u64,
    cpu_ns: u64,
}

/// Runs `scenario` (at `rate_hz` for `duration_s`, overriding its `[run]`) with
/// controller `controller_name` over the Unix socket: this process is the plant (core 0),
/// a peer process the controller (core 1). `realtime` paces cycles on the clock with a
/// deadline at the next tick; otherwise lockstep, as fast as the round trips allow.
pub fn control_loop(
    scenario: &Path,
    controller_name: &str,
    rate_hz: f64,
    duration_s: f64,
    realtime: bool,
) -> Result<UdsLoopResult> {
    let scenario_path = scenario;
    let mut scenario = Scenario::load(scenario_path)?;
    scenario.run.rate_hz = rate_hz;
    scenario.run.duration_s = duration_s;
    scenario.validate()?;
    // Fail here, with the controller's own message, rather than in the peer.
    Controller::from_scenario(&scenario, controller_name)?;
    let plant = Plant::from_scenario(&scenario);

    let dir = SocketDir::create()?;
    let listener = UnixListener::bind(dir.socket())?;
    let conditions = Conditions::apply();
    let mut peer = Peer::spawn(&[
        "uds-controller".into(),
        "--path".into(),
        dir.socket().display().to_string(),
        "--scenario".into(),
        scenario_path.display().to_string(),
        "--controller".into(),
        controller_name.into(),
        "--rate-hz".into(),
        rate_hz.to_string(),
        "--cpu".into(),
        super::PEER_CPU.to_string(),
    ])?;
    let report = peer.wait_ready()?;
    let mut stream = accept_peer(&listener)?;

    let run = if realtime {
        plant_realtime(&scenario, plant, &mut stream)?
    } else {
        plant_lockstep(&scenario, plant, &mut stream)?
    };

    // End of run: the peer sees end of file and answers with its CPU time.
    stream.shutdown(std::net::Shutdown::Write)?;
    stream.set_read_timeout(Some(super::PEER_TIMEOUT))?;
    let controller_cpu_ns = loop {
        let frame: Torque = read_frame(&mut stream).context("the controller did not report")?;
        if frame.answers == END_OF_RUN {
            break frame.stamp_ns;
        }
    };
    drop(stream);
    peer.finish()?;

    let counters = run.timing.counters();
    let wall_s = run.wall_ns as f64 * 1e-9;
    let mode = if realtime { "realtime" } else { "lockstep" };
    let notes = format!(
        "plant (this process) and controller `{controller_name}` over AF_UNIX SOCK_STREAM \
         frames of State/Torque; {}; plant: {}; no monitor streams (compare with \
         `hil run --no-monitor`); {}",
        if realtime {
            "plant ticks with clock_nanosleep(TIMER_ABSTIME) + 60 us spin, waits for the \
             torque with ppoll until the next tick, controller blocks in read"
        } else {
            "both sides block in read"
        },
        "hold-then-brake policy, period split at the torque's arrival, truth computed",
        conditions.pm_qos_with(&report)
    );
    let latency = LatencyResult::from_timing(
        format!("uds-loop-{mode}"),
        &run.timing,
        conditions.pinned_with(&report),
        notes,
    );
    let wall = (run.wall_ns as f64).max(1.0);
    Ok(UdsLoopResult {
        scenario: scenario.name.clone(),
        controller: controller_name.to_string(),
        realtime,
        rate_hz,
        duration_s,
        cycles: counters.cycles,
        on_time: counters.on_time,
        misses: counters.deadline_misses,
        max_consecutive_misses: counters.max_consecutive_misses,
        stale_torques: counters.stale_torques,
        overruns: run.overruns,
        safe_stop: counters.safe_stop,
        wall_s,
        cycles_per_s: counters.cycles as f64 / wall_s.max(1e-9),
        plant_cpu_share: run.cpu_ns as f64 / wall,
        controller_cpu_share: controller_cpu_ns as f64 / wall,
        latency,
    })
}

fn state_of(plant: &Plant, k: u64, t: f64, sent: u64) -> State {
    State {
        seq: k,
        stamp_ns: sent,
        t,
        dof: plant.dof() as u32,
        flags: if plant.braked() {
            plant_flags::BRAKED
        } else {
            0
        },
        q: *plant.q(),
        dq: *plant.dq(),
    }
}

/// The real-time plant of `plant/src/bin/plant/realtime.rs`, over the socket.
fn plant_realtime(
    scenario: &Scenario,
    mut plant: Plant,
    stream: &mut UnixStream,
) -> Result<PlantRun> {
    let mut timing = CycleTiming::new();
    let mut overruns = 0;
    let dof = plant.dof();
    let period_ns = (1e9 / scenario.run.rate_hz).round() as u64;
    let deadline_ns = ((scenario.plant.safety.deadline_fraction * period_ns as f64) as u64).max(1);
    let mut policy = HoldThenBrake::from_config(&scenario.plant.safety);
    let fd = stream.as_raw_fd();
    let mut applied = [0.0; MAX_DOF];
    let t0 = now_ns() + START_DELAY_NS;
    let cpu0 = process_cpu_ns();
    for k in 0..scenario.cycles() {
        super::check_interrupted()?;
        let tick = t0 + k * period_ns;
        if now_ns() > tick + period_ns {
            overruns += 1;
        }
        sleep_then_spin_until_ns(tick, TICK_SPIN_NS);
        let t = scenario.time_of_cycle(k);
        let sent = now_ns();
        write_frame(stream, &state_of(&plant, k, t, sent))?;

        let mut stale = 0;
        let mut received = None;
        while readable_before(fd, cycle::deadline(tick, sent, deadline_ns))? {
            let torque: Torque = read_frame(stream).context("the controller is gone")?;
            if torque.answers == k {
                received = Some(torque);
                break;
            }
            if torque.answers < k {
                stale += 1;
            }
        }
        let arrived_ns = now_ns();
        if stale > 0 {
            timing.stale(stale);
        }
        let torque = received.filter(|torque| match check_torque(torque.dof, &torque.u, dof) {
            Ok(()) => true,
            Err(plant::safety::Rejection::NonFinite { .. }) => {
                timing.nonfinite();
                false
            }
            Err(plant::safety::Rejection::WrongDof { .. }) => {
                timing.malformed();
                false
            }
        });
        let arrival = match torque {
            Some(torque) => Arrival::OnTime {
                controller_id: torque.controller_id,
            },
            None => Arrival::Missed,
        };
        let decision = policy.decide(arrival);
        match arrival {
            Arrival::OnTime { .. } => timing.on_time(arrived_ns - sent),
            Arrival::Missed => timing.missed(),
        }

        let previous = applied;
        let acting = cycle::apply(
            &mut plant,
            decision,
            torque.as_ref().map(|t| &t.u),
            (arrived_ns - sent) as f64 * 1e-9,
            &previous,
        );
        applied = acting.torque;
        if acting.saturated {
            timing.saturated();
        }
        if decision == Decision::EngageBrake {
            timing.set_safe_stop();
        }
        // The truth the plant process publishes to the monitor: same work, not sent.
        black_box(plant.acceleration(t, &applied));
        black_box(plant.disturbance(t));
        cycle::integrate(&mut plant, t, &previous, &acting);
    }
    Ok(PlantRun {
        timing,
        overruns,
        cpu_ns: process_cpu_ns() - cpu0,
        wall_ns: now_ns().saturating_sub(t0),
    })
}

/// The lockstep plant of `plant/src/bin/plant/lockstep.rs`, over the socket.
fn plant_lockstep(
    scenario: &Scenario,
    mut plant: Plant,
    stream: &mut UnixStream,
) -> Result<PlantRun> {
    let mut timing = CycleTiming::new();
    let dof = plant.dof();
    stream.set_read_timeout(Some(LOCKSTEP_TIMEOUT))?;
    let (cpu0, wall0) = (process_cpu_ns(), now_ns());
    for k in 0..scenario.cycles() {
        super::check_interrupted()?;
        let t = scenario.time_of_cycle(k);
        let sent = now_ns();
        write_frame(stream, &state_of(&plant, k, t, sent))?;
        let torque = loop {
            let torque: Torque = read_frame(stream).with_context(|| {
                format!("no torque for cycle {k}: the controller is stalled or gone")
            })?;
            if torque.answers == k {
                break torque;
            }
        };
        let received = now_ns();
        if let Err(why) = check_torque(torque.dof, &torque.u, dof) {
            bail!("controller sent an invalid torque at cycle {k}: {why}");
        }
        let (u, saturated) = plant.saturate(&torque.u);
        if saturated {
            timing.saturated();
        }
        timing.on_time(received - sent);
        black_box(plant.acceleration(t, &u));
        black_box(plant.disturbance(t));
        plant.step_period(t, &u);
    }
    Ok(PlantRun {
        timing,
        overruns: 0,
        cpu_ns: process_cpu_ns() - cpu0,
        wall_ns: now_ns() - wall0,
    })
}

/// The controller peer: answer each state with the controller's torque until the plant
/// closes its side, then report the CPU time used.
pub(crate) fn controller_peer(
    path: &Path,
    scenario: &Path,
    name: &str,
    rate_hz: Option<f64>,
    cpu: usize,
) -> Result<()> {
    let report = peer_setup(cpu);
    let mut scenario = Scenario::load(scenario)?;
    if let Some(rate) = rate_hz {
        scenario.run.rate_hz = rate;
    }
    let mut control = Controller::from_scenario(&scenario, name)?;
    let controller_id = ipc_types::link::instance_id();
    let dof = control.dof() as u32;
    let mut stream = UnixStream::connect(path)
        .with_context(|| format!("cannot connect to {}", path.display()))?;
    signal_ready(&report)?;
    let cpu0 = process_cpu_ns();
    let mut answered = 0u64;
    loop {
        let state: State = match read_frame(&mut stream) {
            Ok(state) => state,
            Err(e) if e.kind() == ErrorKind::UnexpectedEof => break,
            Err(e) => return Err(e).context("reading a state"),
        };
        let out = control.step(state.t, &state.q, &state.dq);
        write_frame(
            &mut stream,
            &Torque {
                answers: state.seq,
                stamp_ns: now_ns(),
                controller_id,
                dof,
                _reserved: 0,
                u: out.u,
            },
        )?;
        answered += 1;
    }
    write_frame(
        &mut stream,
        &Torque {
            answers: END_OF_RUN,
            stamp_ns: process_cpu_ns() - cpu0,
            controller_id: answered,
            dof: 0,
            _reserved: 0,
            u: [0.0; MAX_DOF],
        },
    )?;
    wait_for_parent_to_finish();
    Ok(())
}
