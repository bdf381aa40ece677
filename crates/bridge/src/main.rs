//! `hil-bridge`: one host's half of a two-host run. It forwards the run's services
//! between this host's iceoryx2 services and zenoh keys named after the run
//! (`hil/<run-id>/<topic>`): on the plant's host the states, the plant's announcements
//! and events go out and the torques, telemetry, the controller's announcements and
//! events come in; on the controller's host the other way round. Zero-copy stays
//! local; on the wire each message is the compact encoding of `wire`.

mod controller_side;
mod delay;
mod inbound;
mod link;
mod local;
mod plant_side;
mod side;
mod wire;

use anyhow::{Result, bail};
use clap::Parser;
use runtime::cli::{Mode, run_main};
use runtime::clock::{now_ns, process_cpu_ns};
use runtime::two_host::{BridgeArgs, BridgeReport, Role, check_endpoint};
use std::process::ExitCode;
use std::sync::atomic::Ordering;

fn main() -> ExitCode {
    // zenoh's own warnings and errors (a closed transport, a refused link) go to the
    // bridge's log; RUST_LOG=zenoh=debug shows more.
    zenoh::init_log_from_env_or("warn");
    run_main("hil-bridge", || run(BridgeArgs::parse()))
}

fn run(args: BridgeArgs) -> Result<()> {
    let endpoint = match (&args.link.listen, &args.link.connect) {
        (Some(e), None) | (None, Some(e)) => e.clone(),
        (Some(_), Some(_)) => bail!("give --listen or --connect, not both"),
        (None, None) => bail!("a bridge needs --listen ENDPOINT or --connect ENDPOINT"),
    };
    check_endpoint(&endpoint).map_err(anyhow::Error::msg)?;
    if args.run.mode == Mode::Lockstep && endpoint.starts_with("udp/") {
        bail!(
            "lockstep needs lossless delivery: use a tcp/ endpoint (udp/ is for real time, where a lost message is a miss)"
        );
    }
    let delays = args
        .emulate_delay
        .iter()
        .map(|s| s.parse::<delay::Window>())
        .collect::<Result<Vec<_>, String>>()
        .map_err(anyhow::Error::msg)?;
    let scenario = scenario::Scenario::load(&args.run.scenario)?;
    if let Some(cpu) = args.cpu {
        // Before the session starts its threads, so they inherit it.
        runtime::realtime::apply(
            &runtime::realtime::RealtimeRequest {
                cpu: Some(cpu),
                fifo_priority: None,
                mlockall: false,
                cpu_dma_latency_us: None,
            },
            "hil-bridge",
        );
    }
    let me = wire::Identity {
        run_id: args.run.run_id.clone(),
        contract: link::contract(),
        instance_id: runtime::link::instance_id(),
        mode: u8::from(args.run.mode == Mode::Realtime),
        dof: scenario.dof() as u32,
        rate_hz: scenario.run.rate_hz,
        cycles: scenario.cycles(),
    };
    let (cpu0, wall0) = (process_cpu_ns(), now_ns());
    let outcome = match args.role {
        Role::Plant => side::run(plant_side::PlantSide::new(), &args, &endpoint, me, delays)?,
        Role::Controller => side::run(
            controller_side::ControllerSide::default(),
            &args,
            &endpoint,
            me,
            delays,
        )?,
    };
    let wall_ns = now_ns().saturating_sub(wall0).max(1);
    let report = BridgeReport {
        role: args.role,
        endpoint,
        sent: outcome.wire.sent(),
        received: outcome.watch.received.get(),
        send_errors: outcome.wire.send_errors.load(Ordering::Relaxed),
        decode_errors: outcome.watch.decode_errors.into_inner(),
        network: outcome.network,
        events: outcome.events,
        cpu_share: (process_cpu_ns() - cpu0) as f64 / wall_ns as f64,
        wall_s: wall_ns as f64 * 1e-9,
    };
    if let Some(dir) = &args.run.out {
        report.write(dir)?;
    }
    runtime::say!(
        "hil-bridge: {} side done: sent {} states / {} torques, received {} states / {} torques",
        args.role.as_str(),
        report.sent.state,
        report.sent.torque,
        report.received.state,
        report.received.torque
    );
    Ok(())
}
