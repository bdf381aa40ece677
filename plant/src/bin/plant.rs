//! `plant`: the simulated robot as a process. It owns the clock of the run: the plant
//! node under the lockstep or the clocked schedule, over iceoryx2.

use anyhow::{Context, Result, bail};
use clap::Parser;
use ipc_types::messages::Process;
use plant::PlantNode;
use runtime::cli::{ExitWith, Mode, PlantArgs, run_main};
use runtime::clock::{now_ns, process_cpu_ns};
use runtime::link::Link;
use runtime::namespace::PeerState;
use runtime::schedule::{Clocked, Lockstep, Schedule};
use runtime::transport::iceoryx::{self, IoxPlantPort, WaitConfig};
use std::path::Path;
use std::process::ExitCode;
use std::time::Duration;

fn main() -> ExitCode {
    run_main("plant", || run(PlantArgs::parse()))
}

fn run(args: PlantArgs) -> Result<()> {
    let scenario = scenario::Scenario::load(&args.run.scenario)?;
    if let Some(dir) = &args.run.out {
        check_writable(dir)?;
    }
    let realtime = runtime::realtime::apply(&args.looping.realtime_request(), "plant");
    let link = Link::open(&args.run.run_id, Process::Plant, args.run.mode.delivery())?;
    if let PeerState::Alive(pid) = link.peer(Process::Plant)? {
        bail!(
            "run `{}` already has a live plant (pid {pid}); refusing to join it",
            args.run.run_id
        );
    }
    let wait = WaitConfig {
        strategy: args.looping.wait,
        spin_ns: args.run.mode.hybrid_spin_ns(args.torque_spin_us * 1000),
        wake_early_ns: 0,
        margin: args.looping.margin,
    };
    let mut port = IoxPlantPort::open(&link, wait)?;
    let monitors = usize::from(args.expect_monitor);
    port.handshake(
        &link,
        monitors,
        Duration::from_secs_f64(args.run.startup_timeout),
    )?;

    if args.latency.is_some() && args.run.mode != Mode::Lockstep {
        bail!("--latency is a lockstep latency model; in real time the latency is measured");
    }
    let mut node = PlantNode::from_scenario(&scenario)
        .with_lockstep_latency(args.latency.unwrap_or_default().0);
    let cpu0 = process_cpu_ns();
    let end = match args.run.mode {
        Mode::Lockstep => Lockstep {
            timeout: Duration::from_secs_f64(args.lockstep_timeout),
        }
        .run(&mut node, &mut port)?,
        Mode::Realtime => Clocked {
            tick_spin_ns: args.tick_spin_us * 1000,
            margin: args.looping.margin,
            ..Clocked::default()
        }
        .run(&mut node, &mut port)?,
    };
    let wall_ns = now_ns().saturating_sub(end.started_ns).max(1);
    // The report is on disk before the run's end is announced, so the monitor can merge it.
    if let Some(dir) = &args.run.out {
        let cpu_share = (process_cpu_ns() - cpu0) as f64 / wall_ns as f64;
        let mut report = node.report(args.run.mode, realtime, cpu_share, wall_ns as f64 * 1e-9);
        report.wake_ups = port.wake_ups();
        report.write(dir)?;
    }
    let mut peers = vec![Process::Controller];
    if args.expect_monitor {
        peers.push(Process::Monitor);
    }
    port.finish(end.cycles_run, &peers, |p| iceoryx::alive(&link, p))?;
    if end.interrupted {
        bail!("interrupted at cycle {}", end.cycles_run);
    }
    if let Some(reason) = end.stopped {
        return Err(ExitWith {
            code: ExitWith::SAFE_STOP,
            message: format!("stopped the run at cycle {}: {reason}", end.cycles_run),
        }
        .into());
    }
    Ok(())
}

fn check_writable(dir: &Path) -> Result<()> {
    std::fs::create_dir_all(dir)
        .with_context(|| format!("cannot create output directory {}", dir.display()))?;
    let probe = dir.join(".plant-write-test");
    runtime::out_file::create_new(&probe)
        .with_context(|| format!("output directory {} is not writable", dir.display()))?;
    let _ = std::fs::remove_file(probe);
    Ok(())
}
