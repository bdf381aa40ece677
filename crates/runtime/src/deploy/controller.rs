//! The controller's side of a run's loop, set up and run in one place: real-time knobs,
//! the run's link, the ports of the spec's transport, serving, and the end (the last
//! telemetry, then goodbye).

use super::{LoopSpec, PlantWatch, Transport, socket};
use crate::cli::ControllerArgs;
use crate::clock::{now_ns, process_cpu_ns};
use crate::link::Link;
use crate::mode::Mode;
use crate::namespace::PeerState;
use crate::node::{ControllerCycle, ControllerReply};
use crate::realtime::RealtimeRequest;
use crate::reports::{ControllerStats, WakeUps};
use crate::schedule::serve::{Serve, ServeEnd, Supervision};
use crate::transport::ControllerPort;
use crate::transport::iceoryx::{IoxControllerPort, WaitConfig};
use crate::transport::uds::UdsControllerPort;
use crate::wait::{WaitOutcome, WaitStrategy};
use anyhow::{Context, Result, bail};
use ipc_types::messages::{AnnounceKind, Process, State};
use std::time::Duration;

/// Everything the controller's process needs to set its loop up.
#[derive(Debug, Clone)]
pub struct ControllerSetup {
    pub spec: LoopSpec,
    pub run_id: String,
    pub realtime: RealtimeRequest,
    pub wait: WaitConfig,
    /// This controller's instance id (in its hello and every torque).
    pub instance_id: u64,
    pub startup_timeout: Duration,
    pub serve: Serve,
}

impl ControllerSetup {
    /// The setup of a run's controller process: its command line `args`, the scenario's
    /// `rate_hz` (in real time the next state is expected one period after the last),
    /// and this incarnation's `instance_id`.
    pub fn from_args(args: &ControllerArgs, rate_hz: f64, instance_id: u64) -> ControllerSetup {
        ControllerSetup {
            spec: LoopSpec::of_run(args.run.mode, args.looping.transport),
            run_id: args.run.run_id.clone(),
            realtime: args.looping.realtime_request(),
            wait: args.wait_config(),
            instance_id,
            startup_timeout: Duration::from_secs_f64(args.run.startup_timeout),
            serve: Serve {
                check_every_ns: PlantWatch::CHECK_EVERY_NS,
                period_ns: (args.run.mode == Mode::Realtime)
                    .then(|| (1e9 / rate_hz).round() as u64),
            },
        }
    }
}

/// How serving went.
#[derive(Debug, Clone)]
pub struct ControllerRun {
    pub end: ServeEnd,
    pub answered: u64,
    /// The plant's wake-ups owed after each torque (iceoryx2 only).
    pub wake_ups: WakeUps,
    /// The hybrid wait's early wake-up margin at the end (ns).
    pub wake_early_ns: u64,
    /// CPU and wall time of the process over the serving (ns).
    pub cpu_ns: u64,
    pub wall_ns: u64,
}

impl ControllerRun {
    /// The `controller_stats_<pid>.json` of this serving by `controller`, run as `args` say.
    pub fn stats(&self, args: &ControllerArgs, controller: &str) -> ControllerStats {
        let wall = self.wall_ns as f64;
        ControllerStats {
            controller: controller.to_string(),
            answered: self.answered,
            end: match &self.end {
                ServeEnd::Stopped(reason) => reason.clone(),
                ServeEnd::PeerClosed => "the plant closed the stream".to_string(),
                ServeEnd::Interrupted => "interrupted".to_string(),
            },
            cpu_share: self.cpu_ns as f64 / wall.max(1.0),
            wall_s: wall / 1e9,
            wake_ups: self.wake_ups,
            wake_early_us: (args.looping.wait == WaitStrategy::Hybrid
                && args.run.mode == Mode::Realtime)
                .then(|| self.wake_early_ns as f64 / 1e3),
        }
    }
}

/// The controller's port in a run: iceoryx2 for telemetry, events and announcements,
/// and the spec's transport for the cycle's state and torque.
pub struct ControllerEnd {
    pub link: Link,
    pub iox: IoxControllerPort,
    socket: Option<UdsControllerPort>,
}

impl ControllerEnd {
    /// Sets the controller's side up as `setup` says: real-time knobs, the run's link
    /// (refused when the run already has a live controller), the ports of the spec's
    /// transport, and hello.
    pub fn open(setup: &ControllerSetup) -> Result<ControllerEnd> {
        if setup.spec.transport == Transport::Local {
            bail!(
                "a local loop's controller is called in the plant's process; start no controller"
            );
        }
        crate::realtime::apply(&setup.realtime, "controller");
        let link = Link::open(
            &setup.run_id,
            Process::Controller,
            setup.spec.mode.delivery(),
        )?;
        if let PeerState::Alive(pid) = link.peer(Process::Controller)? {
            bail!(
                "run `{}` already has a live controller (pid {pid}); refusing to join it",
                setup.run_id
            );
        }
        let iox = IoxControllerPort::open(&link, setup.wait, setup.instance_id)?;
        let socket = match setup.spec.transport {
            Transport::Uds => Some(UdsControllerPort {
                stream: socket::connect(&setup.run_id, setup.startup_timeout)?,
            }),
            Transport::Iceoryx2 | Transport::Local => None,
        };
        Ok(ControllerEnd { link, iox, socket })
    }

    /// The end of serving, after `answered` states: the last telemetry, then goodbye.
    pub fn finish(&mut self, answered: u64) -> Result<()> {
        // Telemetry first: the monitor takes the goodbye to mean every cycle's has come.
        let flushed = self.iox.flush();
        let _ = self.iox.control.say(AnnounceKind::Goodbye, answered);
        flushed.context("sending the last telemetry")
    }
}

impl ControllerPort for ControllerEnd {
    fn prepare(&mut self) -> Result<()> {
        match &mut self.socket {
            None => self.iox.prepare(),
            Some(_) => Ok(()),
        }
    }

    fn wait_state_warming(
        &mut self,
        expected_ns: Option<u64>,
        until_ns: u64,
        warm: &mut dyn FnMut(),
    ) -> Result<WaitOutcome<(State, u64)>> {
        match &mut self.socket {
            None => self.iox.wait_state_warming(expected_ns, until_ns, warm),
            Some(socket) => socket.wait_state_warming(expected_ns, until_ns, warm),
        }
    }

    fn send_answer(&mut self, reply: &mut ControllerReply) -> Result<()> {
        match &mut self.socket {
            None => self.iox.send_answer(reply),
            Some(socket) => {
                socket.send_answer(reply)?;
                self.iox.send_telemetry(&reply.telemetry)
            }
        }
    }
}

/// Sets the controller's loop up as `setup` says and serves `node` until the run ends
/// (`supervision` watches the plant between states); sends the last telemetry and says
/// goodbye.
pub fn serve_controller<C: ControllerCycle>(
    setup: &ControllerSetup,
    node: &mut C,
    supervision: &mut impl Supervision<ControllerEnd>,
) -> Result<ControllerRun> {
    let mut port = ControllerEnd::open(setup)?;
    let (cpu0, wall0) = (process_cpu_ns(), now_ns());
    let (end, answered) = setup.serve.run(node, &mut port, supervision)?;
    port.finish(answered)?;
    Ok(ControllerRun {
        end,
        answered,
        wake_ups: port.iox.wake_ups(),
        wake_early_ns: port.iox.wake_early_ns(),
        cpu_ns: process_cpu_ns() - cpu0,
        wall_ns: now_ns() - wall0,
    })
}
