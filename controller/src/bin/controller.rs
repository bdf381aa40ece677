//! `controller`: the tracking controller as a process. The controller node serves the
//! plant's states over the run's transport (iceoryx2 or a Unix socket); between states
//! it watches the plant (run end, death, silence: `runtime::deploy::PlantWatch`). It
//! never sees the plant's ground truth.

use anyhow::{Result, bail};
use clap::Parser;
use controller::{Controller, ControllerNode, registry};
use runtime::cli::{ControllerArgs, run_main};
use runtime::deploy::{ControllerSetup, PlantWatch, serve_controller};
use runtime::link;
use runtime::schedule::serve::ServeEnd;
use std::process::ExitCode;

fn main() -> ExitCode {
    run_main("controller", || run(ControllerArgs::parse()))
}

fn run(args: ControllerArgs) -> Result<()> {
    let scenario = scenario::Scenario::load(&args.run.scenario)?;
    let control = Controller::from_scenario(&scenario, &args.controller)?;
    for warning in registry::warnings(&scenario, &args.controller) {
        runtime::say!("controller: {warning}");
    }
    let instance_id = link::instance_id();
    let setup = ControllerSetup::from_args(&args, scenario.run.rate_hz, instance_id);
    let mut node = ControllerNode::new(control, instance_id);
    let mut watch = PlantWatch::new(&args, scenario.run.rate_hz, instance_id);
    let served = serve_controller(&setup, &mut node, &mut watch)?;
    if let Some(dir) = &args.run.out {
        served.stats(&args, &args.controller).write(dir)?;
    }
    if served.end == ServeEnd::Interrupted {
        bail!("interrupted after {} cycles", served.answered);
    }
    Ok(())
}
