//! `hil`: the command behind `./launch.sh`. One file per command under `commands/`.

mod commands;

use clap::{Parser, Subcommand};
use std::process::ExitCode;

/// Hardware-in-the-loop robot control over shared memory: run a controller process
/// against a simulated robot process, exactly as against the real robot.
#[derive(Debug, Parser)]
#[command(version, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Run one experiment across plant, controller and monitor (or in-process: --mode offline).
    Run(commands::run::RunCommand),
    /// Compare the controllers on the paper scenarios and sweep the SMDOB's control rate.
    Compare(commands::compare::CompareCommand),
    /// Measure latency and throughput on pinned cores against the raw baselines.
    Bench(commands::bench::BenchCommand),
    /// Remove what killed runs left in shared memory (never touches a live run).
    Clean(commands::clean::CleanCommand),
    /// Print what a recording holds (header, counts, every cycle or event as text).
    Inspect(commands::inspect::InspectCommand),
    /// Repeat short real-time runs with random kill/stop faults and report detection and leftovers.
    Soak(commands::soak::SoakCommand),
    /// The second process of a benchmark baseline (started by `hil::bench`, not by hand).
    #[command(hide = true)]
    BenchPeer(hil::bench::PeerCommand),
}

fn main() -> ExitCode {
    ipc_types::cli::owner_only_files();
    ipc_types::link::termination::install();
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Run(c) => c.execute(),
        Command::Compare(c) => c.execute(),
        Command::Bench(c) => c.execute(),
        Command::Clean(c) => c.execute(),
        Command::Inspect(c) => c.execute(),
        Command::Soak(c) => c.execute(),
        Command::BenchPeer(c) => c.execute(),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("hil: error: {}", format!("{e:#}").replace('\n', " "));
            ExitCode::FAILURE
        }
    }
}
