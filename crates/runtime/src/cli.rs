//! The command lines of the three process binaries, as typed structs: each binary
//! parses its own with clap, and the supervisor builds the same struct and turns it
//! into arguments with [`to_argv`], so there is one definition of every option and no
//! hand-assembled argument strings anywhere. Also the processes' common exit path.

use crate::delay::{DelaySpec, Nanos};
use crate::deploy::Transport;
use crate::margin::MarginMode;
pub use crate::mode::Mode;
use crate::realtime::RealtimeRequest;
use crate::wait::WaitStrategy;
use clap::{Args, Parser, ValueEnum};
use serde::Serialize;
use std::path::PathBuf;
use std::process::ExitCode;

/// Which run to join and how it is paced.
#[derive(Debug, Clone, PartialEq, Args, Serialize)]
pub struct RunArgs {
    /// Scenario file (TOML).
    #[arg(long)]
    pub scenario: PathBuf,
    /// Run id: the namespace of this run's services (letters, digits, `_`, `-`).
    #[arg(long)]
    pub run_id: String,
    #[arg(long, value_enum, default_value = "realtime")]
    pub mode: Mode,
    /// Seconds to wait for peers at start-up before giving up with an error.
    #[arg(long, default_value_t = 10.0)]
    pub startup_timeout: f64,
    /// Output directory of the run (reports, recording, logs).
    #[arg(long)]
    pub out: Option<PathBuf>,
}

/// Transport, wait strategy and real-time knobs of a loop process.
#[derive(Debug, Clone, PartialEq, Args, Serialize)]
pub struct LoopArgs {
    /// What carries the state and the torque: iceoryx2, uds (a Unix socket) or local
    /// (the plant calls the controller in place; no controller process).
    #[arg(long, value_enum, default_value = "iceoryx2")]
    pub transport: Transport,
    /// How to wait for the next sample: event (sleep), spin (busy-poll) or hybrid.
    #[arg(long, default_value = "hybrid")]
    pub wait: WaitStrategy,
    /// The controller's early wake-up before a state is due (`--wake-early-us`) and the
    /// plant's spin before a tick (`--tick-spin-us`): adaptive below those values, from
    /// the wake-ups this host shows, or fixed at them.
    #[arg(long, value_enum, default_value = "adaptive")]
    pub margin: MarginMode,
    /// Pin to this CPU.
    #[arg(long)]
    pub cpu: Option<usize>,
    /// Run with SCHED_FIFO at this priority (1-99).
    #[arg(long, value_parser = clap::value_parser!(i32).range(1..=99))]
    pub fifo: Option<i32>,
    /// Lock all memory (mlockall) to keep page faults off the hot path.
    #[arg(long)]
    pub mlockall: bool,
    /// Hold a PM QoS CPU wake-up latency request (us) for the process's life; 0 keeps
    /// idle CPUs polling, which makes sleeping waits wake 3-4x faster on a VM.
    #[arg(long)]
    pub cpu_dma_latency: Option<i32>,
}

impl LoopArgs {
    pub fn realtime_request(&self) -> RealtimeRequest {
        RealtimeRequest {
            cpu: self.cpu,
            fifo_priority: self.fifo,
            mlockall: self.mlockall,
            cpu_dma_latency_us: self.cpu_dma_latency,
        }
    }
}

/// The simulated robot manipulator of a HIL run.
#[derive(Debug, Clone, PartialEq, Parser, Serialize)]
#[command(name = "plant", version, about)]
pub struct PlantArgs {
    #[command(flatten)]
    pub run: RunArgs,
    #[command(flatten)]
    pub looping: LoopArgs,
    /// Wait for a monitor to subscribe before cycle 0, and for it to finish recording at the end.
    #[arg(long)]
    pub expect_monitor: bool,
    /// Lockstep: seconds without a torque after which the controller is declared lost.
    #[arg(long, default_value_t = 5.0)]
    pub lockstep_timeout: f64,
    /// Real time: how long before each tick to stop sleeping and spin (us; with
    /// `--margin adaptive`, the most it spins).
    #[arg(long, default_value_t = 60)]
    pub tick_spin_us: u64,
    /// How long to spin for the torque after publishing a state before sleeping (us; in
    /// lockstep at least 2000).
    #[arg(long, default_value_t = 50)]
    pub torque_spin_us: u64,
    /// Lockstep: every torque acts this far into its period (a deterministic latency
    /// model, e.g. `300us`; default: the whole period).
    #[arg(long)]
    pub latency: Option<Nanos>,
    /// With `--transport local`: the controller the plant calls in place.
    #[arg(long)]
    pub controller: Option<String>,
}

/// What the controller does when the plant is gone (killed) or silent (stopped).
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum OnPlantLoss {
    /// Report it and exit (status 0: the loss was detected and handled).
    Exit,
    /// Report it and keep waiting for a plant, up to --plant-timeout.
    Wait,
}

/// The tracking controller of a HIL run.
#[derive(Debug, Clone, PartialEq, Parser, Serialize)]
#[command(name = "controller", version, about)]
pub struct ControllerArgs {
    #[command(flatten)]
    pub run: RunArgs,
    #[command(flatten)]
    pub looping: LoopArgs,
    /// Controller to run (see `controller --list`).
    #[arg(long, default_value = "smdob")]
    pub controller: String,
    /// Delay every answer, e.g. `fixed:200us` or `uniform:50us..300us` (latency studies).
    #[arg(long)]
    pub inject_delay: Option<DelaySpec>,
    #[arg(long, value_enum, default_value = "exit")]
    pub on_plant_loss: OnPlantLoss,
    /// Seconds without a state after which a stalled (e.g. SIGSTOPped) plant is reported.
    #[arg(long, default_value_t = 0.05)]
    pub plant_silence: f64,
    /// Seconds without a state after which the controller stops waiting: it exits
    /// (`--on-plant-loss exit`) or fails (`wait`).
    #[arg(long, default_value_t = 10.0)]
    pub plant_timeout: f64,
    /// Hybrid wait: wake this long before the next state is due and spin (us; with
    /// `--margin adaptive`, the most it wakes early).
    #[arg(long, default_value_t = 100)]
    pub wake_early_us: u64,
    /// Hybrid wait: spin this long past the due time before sleeping on the event (us; in
    /// lockstep at least 2000).
    #[arg(long, default_value_t = 150)]
    pub state_spin_us: u64,
}

impl ControllerArgs {
    /// How the controller waits for each state, from its command line.
    pub fn wait_config(&self) -> crate::transport::iceoryx::WaitConfig {
        crate::transport::iceoryx::WaitConfig {
            strategy: self.looping.wait,
            spin_ns: self.run.mode.hybrid_spin_ns(self.state_spin_us * 1000),
            wake_early_ns: self.wake_early_us * 1000,
            margin: self.looping.margin,
        }
    }
}

/// The recorder and live view of a HIL run.
#[derive(Debug, Clone, PartialEq, Parser, Serialize)]
#[command(name = "monitor", version, about)]
pub struct MonitorArgs {
    #[command(flatten)]
    pub run: RunArgs,
    /// Controller name, for the summary and figure titles.
    #[arg(long, default_value = "smdob")]
    pub controller: String,
    /// Seconds without plant data after which a stalled plant is reported.
    #[arg(long, default_value_t = 0.05)]
    pub plant_silence: f64,
    /// Seconds without plant data after which the recording is closed.
    #[arg(long, default_value_t = 10.0)]
    pub plant_timeout: f64,
    /// Skip the PNG figures.
    #[arg(long)]
    pub no_figures: bool,
}

/// The set fields of `args` by option name (`field_name` as `field-name`): a value, or
/// `None` for a `true` flag (unset options and `false` flags omitted); a nested struct
/// (clap's `flatten`) contributes its own fields, a repeatable option one entry a value.
pub fn to_fields<T: Serialize>(args: &T) -> Vec<(String, Option<String>)> {
    fn push(
        fields: serde_json::Map<String, serde_json::Value>,
        out: &mut Vec<(String, Option<String>)>,
    ) {
        for (name, value) in fields {
            let name = name.replace('_', "-");
            match value {
                serde_json::Value::Null | serde_json::Value::Bool(false) => {}
                serde_json::Value::Bool(true) => out.push((name, None)),
                serde_json::Value::String(s) => out.push((name, Some(s))),
                serde_json::Value::Object(nested) => push(nested, out),
                serde_json::Value::Array(values) => {
                    for value in values {
                        let text = match value {
                            serde_json::Value::String(s) => s,
                            other => other.to_string(),
                        };
                        out.push((name.clone(), Some(text)));
                    }
                }
                other => out.push((name, Some(other.to_string()))),
            }
        }
    }
    let value = serde_json::to_value(args).expect("command-line structs serialise");
    let serde_json::Value::Object(fields) = value else {
        panic!("command-line arguments must be a struct");
    };
    let mut out = Vec::new();
    push(fields, &mut out);
    out
}

/// The command-line arguments that parse back into `args`: `--field-name value` for
/// every set field (`true` flags alone, unset options and `false` flags omitted); a
/// nested struct (clap's `flatten`) contributes its own fields.
pub fn to_argv<T: Serialize>(args: &T) -> Vec<String> {
    let mut argv = Vec::new();
    for (name, value) in to_fields(args) {
        argv.push(format!("--{name}"));
        argv.extend(value);
    }
    argv
}

/// New files of this process are its owner's alone (0600, directories 0700): a run's
/// recordings and reports are nobody else's business.
pub fn owner_only_files() {
    // SAFETY: umask(2) only changes this process's file-creation mask.
    unsafe { libc::umask(0o077) };
}

/// An error that ends a process with its own exit status (a run that completed but
/// ended in a safe stop is not a crash: it exits [`ExitWith::SAFE_STOP`]).
#[derive(Debug)]
pub struct ExitWith {
    pub code: u8,
    pub message: String,
}

impl ExitWith {
    /// The run ended braked, or the plant stopped it.
    pub const SAFE_STOP: u8 = 3;
}

impl std::fmt::Display for ExitWith {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.message)
    }
}

impl std::error::Error for ExitWith {}

/// The supervisor's pid, in the environment of the processes it starts.
pub const SUPERVISOR_PID_ENV: &str = "HIL_SUPERVISOR_PID";

/// A process started by a supervisor ends with it: when the supervisor dies (even
/// SIGKILLed) this process gets SIGTERM, and it leaves through its normal exit path,
/// writing what it has. A supervisor already gone counts as that SIGTERM. Started
/// directly, the kernel sends it (`PR_SET_PDEATHSIG`); started through a wrapper that
/// stays (a shell without `exec`), the parent is the wrapper, so the supervisor is
/// recognised among the ancestors and watched through a pidfd.
fn die_with_supervisor() {
    let Some(supervisor) = std::env::var(SUPERVISOR_PID_ENV)
        .ok()
        .and_then(|v| v.parse::<i32>().ok())
    else {
        return;
    };
    let terminate = || {
        // SAFETY: kill(2) of this process with a signal number.
        unsafe { libc::kill(libc::getpid(), libc::SIGTERM) };
    };
    // SAFETY: prctl with PR_SET_PDEATHSIG takes a signal number; getppid cannot fail.
    unsafe {
        libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGTERM as libc::c_ulong);
        if libc::getppid() == supervisor {
            return;
        }
    }
    // Opened before the ancestry is checked: a supervisor found among the ancestors
    // afterwards is the process the pidfd refers to, not a later one with its pid.
    // SAFETY: pidfd_open(2) takes a pid and flags, and returns a descriptor or -1.
    let pidfd = unsafe { libc::syscall(libc::SYS_pidfd_open, supervisor, 0) } as i32;
    if pidfd < 0 || !ancestors(std::process::id()).contains(&(supervisor as u32)) {
        return terminate();
    }
    let watcher = std::thread::Builder::new()
        .name("supervisor-watch".to_string())
        .spawn(move || {
            let mut poll = libc::pollfd {
                fd: pidfd,
                events: libc::POLLIN,
                revents: 0,
            };
            // SAFETY: poll(2) on one pollfd we own; a pidfd is readable once its process
            // has ended.
            while unsafe { libc::poll(&mut poll, 1, -1) } < 0
                && std::io::Error::last_os_error().kind() == std::io::ErrorKind::Interrupted
            {
            }
            terminate();
        });
    if watcher.is_err() {
        terminate();
    }
}

/// The pids above process `pid`, its parent first, up to (not including) pid 1.
pub fn ancestors(pid: u32) -> Vec<u32> {
    let parent_of = |pid: u32| -> Option<u32> {
        let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
        // `pid (comm) state ppid ...`: the command may hold spaces and parentheses.
        let after = &stat[stat.rfind(')')? + 1..];
        after.split_whitespace().nth(1)?.parse().ok()
    };
    let mut found = Vec::new();
    let mut next = parent_of(pid).unwrap_or(0);
    while next > 1 && !found.contains(&next) {
        found.push(next);
        next = parent_of(next).unwrap_or(0);
    }
    found
}

/// What every process of a run does first, whatever its language (the C client calls
/// it too): owner-only files, SIGINT/SIGTERM/SIGHUP as the termination flag, and dying
/// with the supervisor that started it.
pub fn join_as_run_process() {
    owner_only_files();
    crate::termination::install();
    die_with_supervisor();
}

/// Runs a process's main and turns an error into one line on stderr and exit code 1
/// (or the [`ExitWith`] code), never a panic backtrace for a user's mistake.
pub fn run_main(process: &str, main: impl FnOnce() -> anyhow::Result<()>) -> ExitCode {
    join_as_run_process();
    match main() {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            let line = format!("{e:#}").replace('\n', " ");
            match e.downcast_ref::<ExitWith>() {
                Some(exit) => {
                    crate::say!("{process}: {line}");
                    ExitCode::from(exit.code)
                }
                None => {
                    crate::say!("{process}: error: {line}");
                    ExitCode::FAILURE
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn run(mode: Mode) -> RunArgs {
        RunArgs {
            scenario: "scenarios/two_link.toml".into(),
            run_id: "r-1".into(),
            mode,
            startup_timeout: 12.5,
            out: Some("/tmp/x y".into()),
        }
    }

    fn looping() -> LoopArgs {
        LoopArgs {
            transport: Transport::Uds,
            wait: WaitStrategy::Spin,
            margin: MarginMode::Fixed,
            cpu: Some(1),
            fifo: Some(79),
            mlockall: true,
            cpu_dma_latency: None,
        }
    }

    /// Every struct the supervisor builds comes back unchanged through its command line.
    #[test]
    fn typed_arguments_survive_their_command_line() {
        let plant = PlantArgs {
            run: run(Mode::Lockstep),
            looping: looping(),
            expect_monitor: true,
            lockstep_timeout: 2.0,
            tick_spin_us: 7,
            torque_spin_us: 9,
            latency: Some(Nanos(300_000)),
            controller: Some("pd".into()),
        };
        let argv = to_argv(&plant);
        assert_eq!(
            PlantArgs::try_parse_from(std::iter::once("plant".to_string()).chain(argv)).unwrap(),
            plant
        );
        let controller = ControllerArgs {
            run: run(Mode::Realtime),
            looping: looping(),
            controller: "smdob-implicit".into(),
            inject_delay: Some("uniform:50us..300us".parse().unwrap()),
            on_plant_loss: OnPlantLoss::Wait,
            plant_silence: 0.1,
            plant_timeout: 3.0,
            wake_early_us: 10,
            state_spin_us: 20,
        };
        let argv = to_argv(&controller);
        assert_eq!(
            ControllerArgs::try_parse_from(std::iter::once("controller".to_string()).chain(argv))
                .unwrap(),
            controller
        );
        let monitor = MonitorArgs {
            run: run(Mode::Realtime),
            controller: "pd".into(),
            plant_silence: 0.05,
            plant_timeout: 10.0,
            no_figures: false,
        };
        let argv = to_argv(&monitor);
        assert!(!argv.contains(&"--no-figures".to_string()));
        assert_eq!(
            MonitorArgs::try_parse_from(std::iter::once("monitor".to_string()).chain(argv))
                .unwrap(),
            monitor
        );
    }
}
