//! `controller`: the tracking controller as a process. It wakes on each state, answers it
//! with a torque (and telemetry for the monitor), and never sees the plant's ground truth.

mod delay;

use anyhow::{Context, Result, bail};
use clap::{Parser, ValueEnum};
use controller::Controller;
use delay::{DelayInjector, DelaySpec};
use ipc_types::cli::{LoopArgs, Mode, RunArgs, run_main};
use ipc_types::clock::{now_ns, process_cpu_ns};
use ipc_types::link::{self, Link, PeerState, publish, receive};
use ipc_types::messages::{
    Announce, AnnounceKind, Event, EventKind, Process, State, Telemetry, Torque,
};
use ipc_types::services::{CONTROL_HISTORY, CONTROLLER_STATE_BUFFER, Wake};
use ipc_types::wait::{Waited, Waiter};
use std::path::PathBuf;
use std::process::ExitCode;

/// What to do when the plant is gone (killed) or silent (stopped).
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum OnPlantLoss {
    /// Report it and exit (status 0: the loss was detected and handled).
    Exit,
    /// Report it and keep waiting for a plant, up to --plant-timeout.
    Wait,
}

/// The tracking controller of a HIL run.
#[derive(Debug, Parser)]
#[command(version, about)]
struct Args {
    #[command(flatten)]
    run: RunArgs,
    #[command(flatten)]
    looping: LoopArgs,
    /// Controller to run: pd, smdob, smdob-implicit, leso, sto or ndob.
    #[arg(long, default_value = "smdob")]
    controller: String,
    /// Delay every answer, e.g. `fixed:200us` or `uniform:50us..300us` (latency studies).
    #[arg(long)]
    inject_delay: Option<DelaySpec>,
    #[arg(long, value_enum, default_value = "exit")]
    on_plant_loss: OnPlantLoss,
    /// Seconds without a state after which a stalled (e.g. SIGSTOPped) plant is reported.
    #[arg(long, default_value_t = 0.05)]
    plant_silence: f64,
    /// Seconds without a state after which the controller stops waiting: it exits
    /// (`--on-plant-loss exit`) or fails (`wait`).
    #[arg(long, default_value_t = 10.0)]
    plant_timeout: f64,
    /// Hybrid wait: wake this long before the next state is due and spin (us).
    #[arg(long, default_value_t = 100)]
    wake_early_us: u64,
    /// Hybrid wait: spin this long past the due time before sleeping on the event (us).
    #[arg(long, default_value_t = 150)]
    state_spin_us: u64,
    /// Directory for `controller_stats.json` (cycles answered, CPU share).
    #[arg(long)]
    out: Option<PathBuf>,
}

fn main() -> ExitCode {
    run_main("controller", || run(Args::parse()))
}

fn run(args: Args) -> Result<()> {
    let scenario = scenario::Scenario::load(&args.run.scenario)?;
    let mut control = Controller::from_scenario(&scenario, &args.controller)?;
    for warning in controller::warnings(&scenario, &args.controller) {
        eprintln!("controller: {warning}");
    }
    ipc_types::realtime::apply(&args.looping.realtime_request(), "controller");
    let delivery = args.run.mode.delivery();
    let link = Link::open(&args.run.run_id, Process::Controller, delivery)?;
    if let PeerState::Alive(pid) = link.peer(Process::Controller)? {
        bail!(
            "run `{}` already has a live controller (pid {pid}); refusing to join it",
            args.run.run_id
        );
    }

    let states = link.subscriber::<State>(CONTROLLER_STATE_BUFFER)?;
    let control_in = link.subscriber::<Announce>(CONTROL_HISTORY)?;
    let torque = link.publisher::<Torque>()?;
    let telemetry = link.publisher::<Telemetry>()?;
    let events = link.publisher::<Event>()?;
    let announce = link.publisher::<Announce>()?;
    let torque_ready = link.notifier(Wake::TorqueReady)?;
    let waiter = Waiter::new(
        args.looping.wait,
        link.listener(Wake::StateReady)?,
        args.state_spin_us * 1000,
        args.wake_early_us * 1000,
    );
    let instance_id = link::instance_id();
    publish(
        &announce,
        link::announce(Process::Controller, AnnounceKind::Hello, instance_id, 0),
    )?;

    let period_ns = (1e9 / scenario.run.rate_hz).round() as u64;
    let dof = control.dof() as u32;
    let mut injector = args
        .inject_delay
        .map(|spec| DelayInjector::new(spec, instance_id));
    let mut answered: u64 = 0;
    let mut last_seq: Option<u64> = None;
    let mut expected_ns: Option<u64> = None;
    let mut last_heard = std::time::Instant::now();
    let mut stall_reported = false;
    let mut loss_reported = false;
    let (cpu0, wall0) = (process_cpu_ns(), now_ns());
    // The end of the run and the plant's liveness are checked whenever no state came
    // for this long (the plant waits for our goodbye, so this bounds its exit time).
    let check_every_ns = 20_000_000;

    // The torque sample is loaned before waiting, so answering costs only the write and
    // the send (the loan touches the publisher's memory while we would idle anyway).
    let mut loaned = None;
    let end = loop {
        if loaned.is_none() {
            loaned = Some(
                torque
                    .loan_uninit()
                    .map_err(|e| anyhow::anyhow!("cannot loan a torque sample: {e:?}"))?,
            );
        }
        let deadline = now_ns() + check_every_ns;
        match waiter.wait(expected_ns, Some(deadline), || receive(&states))? {
            Waited::Ready(state) => {
                last_heard = std::time::Instant::now();
                stall_reported = false;
                if last_seq.is_none() && state.seq > 0 {
                    // Joining a running plant (a restart): start the observer from the
                    // measurement so the torque does not jump (bumpless transfer).
                    control.reset_observer(&state.dq);
                }
                last_seq = Some(state.seq);
                let out = control.step(state.t, &state.q, &state.dq);
                if let Some(injector) = injector.as_mut() {
                    injector.delay();
                }
                let stamp_ns = now_ns();
                let sample = loaned
                    .take()
                    .expect("a torque sample is loaned before every wait");
                sample
                    .write_payload(Torque {
                        answers: state.seq,
                        stamp_ns,
                        controller_id: instance_id,
                        dof,
                        _reserved: 0,
                        u: out.u,
                    })
                    .send()
                    .map_err(|e| anyhow::anyhow!("cannot send torque: {e:?}"))?;
                let _ = torque_ready.notify();
                publish(
                    &telemetry,
                    Telemetry {
                        seq: state.seq,
                        stamp_ns,
                        t: state.t,
                        count: answered,
                        controller_id: instance_id,
                        dof,
                        _reserved: 0,
                        qd: out.qd,
                        e1: out.e1,
                        dhat: out.dhat,
                        xhat: out.xhat,
                        nominal_acc: out.nominal_acc,
                        u: out.u,
                    },
                )?;
                answered += 1;
                if args.run.mode == Mode::Realtime {
                    expected_ns = Some(state.stamp_ns + period_ns);
                }
            }
            Waited::Interrupted => break "interrupted".to_string(),
            Waited::TimedOut => {
                let k = last_seq.unwrap_or(0);
                let t = scenario.time_of_cycle(k);
                match plant_gone(&link, &control_in)? {
                    Some(PlantGone::RunEnded) => break "run ended".to_string(),
                    Some(PlantGone::Died(pid)) => {
                        if !loss_reported {
                            loss_reported = true;
                            publish(
                                &events,
                                link::event(Process::Controller, EventKind::PlantLost, k, t, 0),
                            )?;
                            eprintln!("controller: plant lost: process {pid} died after cycle {k}");
                        }
                        if args.on_plant_loss == OnPlantLoss::Exit {
                            break format!("plant lost (pid {pid})");
                        }
                    }
                    None => {}
                }
                let silent = last_heard.elapsed().as_secs_f64();
                if last_seq.is_none() && silent > args.run.startup_timeout {
                    bail!(
                        "no state from a plant within {:.1} s (run id `{}`): is the plant running?",
                        args.run.startup_timeout,
                        args.run.run_id
                    );
                }
                if last_seq.is_some() && silent > args.plant_silence && !stall_reported {
                    // A stopped plant is still "alive" to iceoryx2: only the silence shows it.
                    stall_reported = true;
                    publish(
                        &events,
                        link::event(Process::Controller, EventKind::PlantLost, k, t, 1),
                    )?;
                    eprintln!(
                        "controller: plant silent for {:.0} ms after cycle {k} (stalled?)",
                        silent * 1e3
                    );
                }
                if last_seq.is_some() && silent > args.plant_timeout {
                    if args.on_plant_loss == OnPlantLoss::Exit {
                        break format!("plant silent for {silent:.1} s");
                    }
                    bail!(
                        "no state from the plant for {silent:.1} s (run id `{}`): giving up",
                        args.run.run_id
                    );
                }
            }
        }
    };

    let _ = publish(
        &announce,
        link::announce(
            Process::Controller,
            AnnounceKind::Goodbye,
            instance_id,
            answered,
        ),
    );
    if let Some(dir) = &args.out {
        let wall = (now_ns() - wall0) as f64;
        let stats = serde_json::json!({
            "controller": args.controller,
            "answered": answered,
            "end": end,
            "cpu_share": (process_cpu_ns() - cpu0) as f64 / wall.max(1.0),
            "wall_s": wall / 1e9,
        });
        std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
        let path = dir.join(format!("controller_stats_{}.json", std::process::id()));
        std::fs::write(&path, serde_json::to_string_pretty(&stats)? + "\n")
            .with_context(|| format!("cannot write {}", path.display()))?;
    }
    if end == "interrupted" {
        bail!("interrupted after {answered} cycles");
    }
    Ok(())
}

enum PlantGone {
    RunEnded,
    Died(u32),
}

/// Whether the plant ended the run or died: `None` while it is alive (or not yet there).
fn plant_gone(link: &Link, control_in: &link::Sub<Announce>) -> Result<Option<PlantGone>> {
    while let Some(a) = receive(control_in)? {
        if a.process == Process::Plant as u32 && a.kind == AnnounceKind::RunEnd as u32 {
            return Ok(Some(PlantGone::RunEnded));
        }
    }
    Ok(match link.peer(Process::Plant)? {
        PeerState::Dead(pid) => Some(PlantGone::Died(pid)),
        PeerState::Alive(_) | PeerState::Absent => None,
    })
}
