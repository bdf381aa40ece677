//! Command-line arguments shared by the three process binaries, and their exit path.

use crate::realtime::RealtimeRequest;
use crate::wait::WaitStrategy;
use clap::{Args, ValueEnum};
use std::path::PathBuf;
use std::process::ExitCode;

/// How the plant paces the loop.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Mode {
    /// Deterministic, as fast as the IPC allows: the plant waits for each torque.
    Lockstep,
    /// Paced by the clock at the scenario rate, with a deadline on every cycle.
    Realtime,
}

impl Mode {
    pub fn as_str(self) -> &'static str {
        match self {
            Mode::Lockstep => "lockstep",
            Mode::Realtime => "realtime",
        }
    }

    /// How the monitoring streams behave in this mode.
    pub fn delivery(self) -> crate::link::Delivery {
        match self {
            Mode::Lockstep => crate::link::Delivery::Lossless,
            Mode::Realtime => crate::link::Delivery::DropWhenFull,
        }
    }
}

/// Which run to join and how it is paced.
#[derive(Debug, Clone, Args)]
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
}

/// Wait strategy and real-time knobs of a loop process.
#[derive(Debug, Clone, Args)]
pub struct LoopArgs {
    /// How to wait for the next sample: event (sleep), spin (busy-poll) or hybrid.
    #[arg(long, default_value = "hybrid", value_parser = parse_wait)]
    pub wait: WaitStrategy,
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

fn parse_wait(s: &str) -> Result<WaitStrategy, String> {
    s.parse()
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

/// New files of this process are its owner's alone (0600, directories 0700): a run's
/// recordings and reports are nobody else's business.
pub fn owner_only_files() {
    // SAFETY: umask(2) only changes this process's file-creation mask.
    unsafe { libc::umask(0o077) };
}

/// Runs a process's main and turns an error into one line on stderr and exit code 1
/// (never a panic backtrace for a user's mistake).
pub fn run_main(process: &str, main: impl FnOnce() -> anyhow::Result<()>) -> ExitCode {
    owner_only_files();
    crate::link::termination::install();
    match main() {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("{process}: error: {}", format!("{e:#}").replace('\n', " "));
            ExitCode::FAILURE
        }
    }
}
