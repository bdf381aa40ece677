//! `controller`: the tracking controller as a process. The controller node serves the
//! plant's states over the run's transport (iceoryx2 or a Unix socket); between states
//! it watches the plant (run end, death, silence). It never sees the plant's ground truth.

use anyhow::{Result, bail};
use clap::Parser;
use controller::{Controller, ControllerNode, registry};
use ipc_types::messages::{EventKind, Process, State};
use runtime::cli::{ControllerArgs, OnPlantLoss, run_main};
use runtime::delay::DelayInjector;
use runtime::deploy::{ControllerEnd, ControllerSetup, LoopSpec, serve_controller};
use runtime::link;
use runtime::mode::Mode;
use runtime::peer_liveness::{PeerLiveness, PeerLoss};
use runtime::reports::ControllerStats;
use runtime::schedule::serve::{Serve, ServeEnd, Supervision};
use runtime::wait::WaitStrategy;
use std::process::ExitCode;
use std::time::{Duration, Instant};

/// The end of the run and the plant's liveness are checked whenever no state came for
/// this long (the plant waits for our goodbye, so this bounds its exit time).
const CHECK_EVERY_NS: u64 = 20_000_000;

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
    let setup = ControllerSetup {
        spec: LoopSpec::of_run(args.run.mode, args.looping.transport),
        run_id: args.run.run_id.clone(),
        realtime: args.looping.realtime_request(),
        wait: args.wait_config(),
        instance_id,
        startup_timeout: Duration::from_secs_f64(args.run.startup_timeout),
        serve: Serve {
            check_every_ns: CHECK_EVERY_NS,
            period_ns: (args.run.mode == Mode::Realtime)
                .then(|| (1e9 / scenario.run.rate_hz).round() as u64),
        },
    };
    let mut node = ControllerNode::new(control, instance_id);
    let mut watch = PlantWatch {
        args: &args,
        rate_hz: scenario.run.rate_hz,
        injector: args
            .inject_delay
            .map(|spec| DelayInjector::new(spec, instance_id)),
        last_seq: None,
        last_heard: Instant::now(),
        plant: PeerLiveness::default(),
        stall_reported: false,
        loss_reported: false,
    };
    let served = serve_controller(&setup, &mut node, &mut watch)?;
    let end = match served.end {
        ServeEnd::Stopped(reason) => reason,
        ServeEnd::PeerClosed => "the plant closed the stream".to_string(),
        ServeEnd::Interrupted => "interrupted".to_string(),
    };
    let answered = served.answered;
    if let Some(dir) = &args.run.out {
        let wall = served.wall_ns as f64;
        ControllerStats {
            controller: args.controller.clone(),
            answered,
            end: end.clone(),
            cpu_share: served.cpu_ns as f64 / wall.max(1.0),
            wall_s: wall / 1e9,
            wake_ups: served.wake_ups,
            wake_early_us: (args.looping.wait == WaitStrategy::Hybrid
                && args.run.mode == Mode::Realtime)
                .then(|| served.wake_early_ns as f64 / 1e3),
        }
        .write(dir)?;
    }
    if end == "interrupted" {
        bail!("interrupted after {answered} cycles");
    }
    Ok(())
}

/// What the controller process knows of its plant between states: it ends serving when
/// the plant ends the run, dies, or stays silent too long, and reports a stall once.
struct PlantWatch<'a> {
    args: &'a ControllerArgs,
    rate_hz: f64,
    injector: Option<DelayInjector>,
    last_seq: Option<u64>,
    last_heard: Instant,
    /// The looks at the plant's node (absent on a two-host run's controller host).
    plant: PeerLiveness,
    stall_reported: bool,
    loss_reported: bool,
}

impl PlantWatch<'_> {
    fn report(&self, port: &ControllerEnd, stalled: bool) -> Result<()> {
        let k = self.last_seq.unwrap_or(0);
        port.iox.send_event(link::event(
            Process::Controller,
            EventKind::PlantLost,
            k,
            k as f64 / self.rate_hz,
            u64::from(stalled),
        ))
    }
}

impl Supervision<ControllerEnd> for PlantWatch<'_> {
    fn before_send(&mut self) {
        if let Some(injector) = self.injector.as_mut() {
            injector.delay();
        }
    }

    fn answered(&mut self, port: &mut ControllerEnd, state: &State) {
        if self.last_seq.is_none() {
            // One look after the first answer: whether the plant's node is on this host
            // at all, so its absence can later mean a death rather than another host.
            if let Ok(look) = port.link.peer(Process::Plant) {
                let _ = self.plant.observe(look);
            }
        }
        self.last_heard = Instant::now();
        self.stall_reported = false;
        self.last_seq = Some(state.seq);
    }

    fn idle(&mut self, port: &mut ControllerEnd) -> Result<Option<String>> {
        if port.iox.run_ended()? {
            return Ok(Some("run ended".to_string()));
        }
        let k = self.last_seq.unwrap_or(0);
        let lost = match self.plant.observe(port.link.peer(Process::Plant)?) {
            Some(PeerLoss::Died { pid }) => {
                Some((format!("process {pid} died"), format!("pid {pid}")))
            }
            Some(PeerLoss::Vanished) => {
                // A plant that ended the run between the looks is not lost.
                if port.iox.run_ended()? {
                    return Ok(Some("run ended".to_string()));
                }
                Some((
                    "its process ended without ending the run".to_string(),
                    "gone".to_string(),
                ))
            }
            None => None,
        };
        if let Some((how, short)) = lost {
            if !self.loss_reported {
                self.loss_reported = true;
                self.report(port, false)?;
                runtime::say!("controller: plant lost: {how} after cycle {k}");
            }
            if self.args.on_plant_loss == OnPlantLoss::Exit {
                return Ok(Some(format!("plant lost ({short})")));
            }
        }
        let silent = self.last_heard.elapsed().as_secs_f64();
        let run = &self.args.run;
        match self.last_seq {
            None if silent > run.startup_timeout => bail!(
                "no state from a plant within {:.1} s (run id `{}`): is the plant running?",
                run.startup_timeout,
                run.run_id
            ),
            None => {}
            Some(_) if silent > self.args.plant_timeout => {
                if self.args.on_plant_loss == OnPlantLoss::Exit {
                    return Ok(Some(format!("plant silent for {silent:.1} s")));
                }
                bail!(
                    "no state from the plant for {silent:.1} s (run id `{}`): giving up",
                    run.run_id
                );
            }
            Some(_) if silent > self.args.plant_silence && !self.stall_reported => {
                // A stopped plant is still "alive" to iceoryx2: only the silence shows it.
                self.stall_reported = true;
                self.report(port, true)?;
                runtime::say!(
                    "controller: plant silent for {:.0} ms after cycle {k} (stalled?)",
                    silent * 1e3
                );
            }
            Some(_) => {}
        }
        Ok(None)
    }
}
