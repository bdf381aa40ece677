//! The plant's side of a run's loop, set up and run in one place: real-time knobs, the
//! run's link, the ports of the spec's transport, the start-up handshake, the schedule,
//! and the end of the run (report, run end, waiting for the peers' goodbyes).

use super::{LoopSpec, ScheduleTiming, Transport, socket};
use crate::cli::PlantArgs;
use crate::clock::process_cpu_ns;
use crate::link::{self, Link};
use crate::namespace::PeerState;
use crate::node::{Answer, AnswerWait, ControllerCycle, PlantCycle};
use crate::realtime::{RealtimeReport, RealtimeRequest};
use crate::reports::{PlantTiming, WakeUps};
use crate::schedule::{Clocked, RunEnd};
use crate::transport::direct::Direct;
use crate::transport::iceoryx::{self, Control, IoxPlantPort, WaitConfig};
use crate::transport::monitoring::Outgoing;
use crate::transport::uds::UdsPlantPort;
use crate::transport::{PlantPort, Tap};
use crate::wait::WaitOutcome;
use anyhow::{Result, bail};
use ipc_types::messages::{AnnounceKind, Event, Process, State, Telemetry, Truth};
use std::time::Duration;

/// Everything the plant's process needs to set its loop up.
#[derive(Debug, Clone)]
pub struct PlantSetup {
    pub spec: LoopSpec,
    pub run_id: String,
    pub realtime: RealtimeRequest,
    /// How the plant waits for each torque.
    pub wait: WaitConfig,
    /// Wait for a monitor's ports before cycle 0 (and its goodbye at the end).
    pub expect_monitor: bool,
    pub startup_timeout: Duration,
    pub timing: ScheduleTiming,
}

impl PlantSetup {
    /// The loop a plant's command line asks for (the built-in plant's and an external
    /// one's, which reads the same parameters from its environment).
    pub fn from_args(args: &PlantArgs) -> PlantSetup {
        PlantSetup {
            spec: LoopSpec::of_run(args.run.mode, args.looping.transport),
            run_id: args.run.run_id.clone(),
            realtime: args.looping.realtime_request(),
            wait: WaitConfig {
                strategy: args.looping.wait,
                spin_ns: args.run.mode.hybrid_spin_ns(args.torque_spin_us * 1000),
                wake_early_ns: 0,
                margin: args.looping.margin,
            },
            expect_monitor: args.expect_monitor,
            startup_timeout: Duration::from_secs_f64(args.run.startup_timeout),
            timing: ScheduleTiming {
                lockstep_timeout: Duration::from_secs_f64(args.lockstep_timeout),
                clocked: Clocked {
                    tick_spin_ns: args.tick_spin_us * 1000,
                    margin: args.looping.margin,
                    ..Clocked::default()
                },
            },
        }
    }
}

/// How the plant's loop went.
#[derive(Debug, Clone)]
pub struct PlantRun {
    pub end: RunEnd,
    pub realtime: RealtimeReport,
    /// The controller's wake-ups owed after each state (iceoryx2 only).
    pub wake_ups: WakeUps,
    /// The process's CPU time over the schedule (ns).
    pub cpu_ns: u64,
}

impl PlantRun {
    /// Writes the plant's report (`plant_timing.json`) into `out`, if the run has one:
    /// `report(realtime, cpu_share, wall_s)` of the plant's node, with the run's
    /// wake-ups. Called before the run's end is announced, so the monitor can merge it.
    pub fn write_timing(
        &self,
        out: Option<&std::path::Path>,
        report: impl FnOnce(RealtimeReport, f64, f64) -> PlantTiming,
    ) -> Result<()> {
        let Some(dir) = out else {
            return Ok(());
        };
        let wall_ns = crate::clock::now_ns()
            .saturating_sub(self.end.started_ns)
            .max(1);
        let cpu_share = self.cpu_ns as f64 / wall_ns as f64;
        let mut timing = report(self.realtime.clone(), cpu_share, wall_ns as f64 * 1e-9);
        timing.wake_ups = self.wake_ups;
        timing.write(dir)
    }
}

/// A tap that publishes the telemetry of the controller called in place
/// ([`Transport::Local`]) to the monitor; a failed send is kept and reported after the
/// cycle.
struct TelemetryOut {
    out: Outgoing<Telemetry, link::Ipc>,
    error: Option<anyhow::Error>,
}

impl Tap for TelemetryOut {
    fn telemetry(&mut self, telemetry: &Telemetry) {
        if self.error.is_none()
            && let Err(e) = self.out.send(telemetry)
        {
            self.error = Some(e);
        }
    }
}

/// What carries the cycle besides iceoryx2's monitoring streams.
enum Cycle<C> {
    Iceoryx,
    Socket(UdsPlantPort),
    InPlace(Direct<C, TelemetryOut>),
}

/// The plant's port in a run: iceoryx2 for the monitoring streams and announcements,
/// and the spec's transport for the cycle's state and torque.
pub struct PlantEnd<C> {
    pub iox: IoxPlantPort,
    cycle: Cycle<C>,
}

impl<C: ControllerCycle> PlantPort for PlantEnd<C> {
    fn prepare(&mut self) -> Result<()> {
        match &mut self.cycle {
            Cycle::Iceoryx => self.iox.prepare(),
            Cycle::Socket(_) | Cycle::InPlace(_) => Ok(()),
        }
    }

    fn send_state(&mut self, state: State) -> Result<()> {
        match &mut self.cycle {
            Cycle::Iceoryx => self.iox.send_state(state),
            Cycle::Socket(socket) => socket.send_state(state),
            Cycle::InPlace(direct) => {
                direct.send_state(state)?;
                match direct.tap.error.take() {
                    Some(e) => Err(e),
                    None => Ok(()),
                }
            }
        }
    }

    fn wait_answer(&mut self, wait: AnswerWait<'_>) -> Result<WaitOutcome<Answer>> {
        match &mut self.cycle {
            Cycle::Iceoryx => self.iox.wait_answer(wait),
            Cycle::Socket(socket) => socket.wait_answer(wait),
            Cycle::InPlace(direct) => direct.wait_answer(wait),
        }
    }

    fn take_stall_ns(&mut self) -> u64 {
        match &mut self.cycle {
            Cycle::Iceoryx => self.iox.take_stall_ns(),
            Cycle::Socket(_) | Cycle::InPlace(_) => 0,
        }
    }

    fn send_truth(&mut self, truth: &Truth) -> Result<()> {
        self.iox.send_truth(truth)
    }

    fn send_event(&mut self, event: &Event) -> Result<()> {
        self.iox.send_event(event)
    }

    fn poll_announced(&mut self, hello: &mut dyn FnMut(u64)) -> Result<()> {
        self.iox.poll_announced(hello)
    }

    fn started(&mut self, t0_ns: u64) -> Result<()> {
        self.iox.started(t0_ns)
    }
}

/// Sets the plant's loop up as `setup` says and runs `node` to the end of the run.
/// `in_place` is the controller a [`Transport::Local`] loop calls (required there,
/// unused otherwise). `report` runs once the loop is over and before the run's end is
/// announced, so the monitor can merge what it writes.
pub fn run_plant<N: PlantCycle, C: ControllerCycle>(
    setup: &PlantSetup,
    node: &mut N,
    in_place: Option<(C, u64)>,
    report: impl FnOnce(&N, &PlantRun) -> Result<()>,
) -> Result<PlantRun> {
    let realtime = crate::realtime::apply(&setup.realtime, "plant");
    let delivery = setup.spec.mode.delivery();
    let link = Link::open(&setup.run_id, Process::Plant, delivery)?;
    if let PeerState::Alive(pid) = link.peer(Process::Plant)? {
        bail!(
            "run `{}` already has a live plant (pid {pid}); refusing to join it",
            setup.run_id
        );
    }
    let mut iox = IoxPlantPort::open(&link, setup.wait)?;
    let monitors = usize::from(setup.expect_monitor);
    let timeout = setup.startup_timeout;
    let mut controller = None;
    let cycle = match setup.spec.transport {
        Transport::Iceoryx2 => {
            iox.handshake(&link, monitors, timeout)?;
            Cycle::Iceoryx
        }
        Transport::Uds => {
            let listener = socket::listen(&setup.run_id)?;
            iox.handshake(&link, monitors, timeout)?;
            Cycle::Socket(UdsPlantPort {
                stream: socket::accept(&setup.run_id, &listener, timeout)?,
            })
        }
        Transport::Local => {
            let Some((node, instance_id)) = in_place else {
                bail!("a local loop needs the controller the plant calls in place");
            };
            if let PeerState::Alive(pid) = link.peer(Process::Controller)? {
                bail!(
                    "run `{}` already has a live controller (pid {pid}); refusing to join it",
                    setup.run_id
                );
            }
            // The controller called in place announces itself as the run's controller
            // (hello, goodbye) from this process, on a node of its own.
            let controller_link = Link::open_as(&setup.run_id, Process::Controller, delivery)?;
            let control = Control::open(&controller_link, Process::Controller, instance_id)?;
            let telemetry = TelemetryOut {
                out: Outgoing::open(&controller_link)?,
                error: None,
            };
            control.say(AnnounceKind::Hello, 0)?;
            iox.handshake_monitors(&link, monitors, timeout)?;
            controller = Some((control, controller_link));
            Cycle::InPlace(Direct::new(node, telemetry))
        }
    };
    let mut port = PlantEnd { iox, cycle };
    let cpu0 = process_cpu_ns();
    let end = setup.spec.run_schedule(&setup.timing, node, &mut port)?;
    let run = PlantRun {
        end,
        realtime,
        wake_ups: port.iox.wake_ups(),
        cpu_ns: process_cpu_ns() - cpu0,
    };
    report(node, &run)?;
    let mut peers = Vec::new();
    if let Cycle::InPlace(direct) = &mut port.cycle {
        // Telemetry first: the monitor takes the goodbye to mean every cycle's has come.
        direct.tap.out.flush()?;
        if let Some((control, _link)) = &controller {
            control.say(AnnounceKind::Goodbye, run.end.cycles_run)?;
        }
    } else {
        peers.push(Process::Controller);
    }
    if setup.expect_monitor {
        peers.push(Process::Monitor);
    }
    port.iox
        .finish(run.end.cycles_run, &peers, |p| iceoryx::alive(&link, p))?;
    Ok(run)
}
