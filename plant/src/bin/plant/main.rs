//! `plant`: the simulated robot as a process. It owns the clock of the run: it publishes
//! state k, waits for the torque answering k (until the cycle deadline in real time, or
//! as long as it takes in lockstep), applies it, and publishes the ground truth.

mod lockstep;
mod ports;
mod realtime;
mod report;

use anyhow::{Result, bail};
use clap::Parser;
use ipc_types::cli::{LoopArgs, Mode, RunArgs, run_main};
use ipc_types::link::{Link, PeerState};
use ipc_types::messages::Process;
use std::path::PathBuf;
use std::process::ExitCode;

/// The simulated robot manipulator of a HIL run.
#[derive(Debug, Parser)]
#[command(version, about)]
struct Args {
    #[command(flatten)]
    run: RunArgs,
    #[command(flatten)]
    looping: LoopArgs,
    /// Wait for a monitor to subscribe before cycle 0, and for it to finish recording at the end.
    #[arg(long)]
    expect_monitor: bool,
    /// Directory for `plant_timing.json` (timing counters and safety events).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Lockstep: seconds without a torque after which the controller is declared lost.
    #[arg(long, default_value_t = 5.0)]
    lockstep_timeout: f64,
    /// Real time: how long before each tick to stop sleeping and spin (us).
    #[arg(long, default_value_t = 60)]
    tick_spin_us: u64,
    /// How long to spin for the torque after publishing a state before sleeping (us).
    #[arg(long, default_value_t = 50)]
    torque_spin_us: u64,
}

fn main() -> ExitCode {
    run_main("plant", || run(Args::parse()))
}

fn run(args: Args) -> Result<()> {
    let scenario = scenario::Scenario::load(&args.run.scenario)?;
    if let Some(dir) = &args.out {
        report::check_writable(dir)?;
    }
    let realtime = ipc_types::realtime::apply(&args.looping.realtime_request(), "plant");
    let delivery = args.run.mode.delivery();
    let link = Link::open(&args.run.run_id, Process::Plant, delivery)?;
    if let PeerState::Alive(pid) = link.peer(Process::Plant)? {
        bail!(
            "run `{}` already has a live plant (pid {pid}); refusing to join it",
            args.run.run_id
        );
    }
    let mut ports = ports::Ports::open(&link, &args)?;
    ports.handshake(&link, &args)?;

    let plant = plant::Plant::from_scenario(&scenario);
    let outcome = match args.run.mode {
        Mode::Lockstep => lockstep::run(&scenario, plant, &mut ports, &args)?,
        Mode::Realtime => realtime::run(&scenario, plant, &mut ports, &args)?,
    };
    // The report is on disk before the run's end is announced, so the monitor can merge it.
    if let Some(dir) = &args.out {
        report::write(dir, &outcome, &realtime, args.run.mode)?;
    }
    ports.finish(&link, &args, outcome.cycles_run)?;
    if let Some(reason) = outcome.aborted {
        bail!("{reason}");
    }
    Ok(())
}
