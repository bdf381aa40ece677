//! `plant`: the simulated robot as a process. It owns the clock of the run: the plant
//! node under the lockstep or the clocked schedule, its state and torque over the run's
//! transport (iceoryx2, a Unix socket, or the controller called in place).

use anyhow::{Result, bail};
use clap::Parser;
use controller::{Controller, ControllerNode};
use plant::PlantNode;
use runtime::cli::{ExitWith, PlantArgs, run_main};
use runtime::deploy::{PlantSetup, Transport, run_plant};
use runtime::mode::Mode;
use std::process::ExitCode;

fn main() -> ExitCode {
    run_main("plant", || run(PlantArgs::parse()))
}

fn run(args: PlantArgs) -> Result<()> {
    let scenario = scenario::Scenario::load(&args.run.scenario)?;
    if let Some(dir) = &args.run.out {
        runtime::out_file::check_writable_dir(dir)?;
    }
    if args.latency.is_some() && args.run.mode != Mode::Lockstep {
        bail!("--latency is a lockstep latency model; in real time the latency is measured");
    }
    // Over `local` the plant calls the controller in place, in its own thread.
    let in_place = match (args.looping.transport, &args.controller) {
        (Transport::Local, Some(name)) => {
            let instance_id = runtime::link::instance_id();
            let control = Controller::from_scenario(&scenario, name)?;
            for warning in controller::warnings(&scenario, name) {
                runtime::say!("plant: {warning}");
            }
            Some((ControllerNode::new(control, instance_id), instance_id))
        }
        (Transport::Local, None) => {
            bail!("--transport local needs --controller (the controller the plant calls in place)")
        }
        (_, Some(_)) => bail!(
            "--controller is for --transport local; otherwise the controller is a process of its own"
        ),
        (_, None) => None,
    };
    let setup = PlantSetup::from_args(&args);
    let mut node = PlantNode::from_scenario(&scenario)
        .with_lockstep_latency(args.latency.unwrap_or_default().0);
    let run = run_plant(&setup, &mut node, in_place, |node, run| {
        run.write_timing(args.run.out.as_deref(), |realtime, cpu_share, wall_s| {
            node.report(args.run.mode, realtime, cpu_share, wall_s)
        })
    })?;
    let end = run.end;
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
