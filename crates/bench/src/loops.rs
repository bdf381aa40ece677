//! The framework's control loop over each transport, under the very same plant node,
//! controller node and schedules as a run: only the transport differs between rows.
//!
//! - [`over_uds`]: the plant in this process (core 0), the controller in a peer process
//!   (core 1), over a Unix socket.
//! - [`over_local`]: plant and controller as two threads of this process (cores 0 and 1)
//!   over iceoryx2's `local` service.
//! - [`in_process`]: direct calls in one thread (lockstep only): the loop without IPC.
//!
//! No monitor streams are carried (the socket cannot, and the thread variant leaves them
//! out to match), so compare these rows with `hil run --no-monitor`.

use crate::host::{HostFloor, HostWindow};
use crate::peer::{PeerRole, SocketController, set_fifo};
use crate::uds::{SocketDir, accept_peer};
use crate::{Conditions, LatencyResult, Peer, peer_setup, signal_ready, wait_for_parent_to_finish};
use anyhow::{Context, Result, anyhow, bail};
use controller::{Controller, ControllerNode};
use ipc_types::MAX_DOF;
use ipc_types::messages::{Process, Torque};
use plant::PlantNode;
use runner::experiment::DEFAULT_FIFO_PRIORITY;
use runtime::clock::{process_cpu_ns, thread_cpu_ns};
use runtime::deploy::{Placement, ScheduleTiming, Transport};
use runtime::link::{Link, Local};
use runtime::mode::Mode;
use runtime::realtime;
use runtime::schedule::serve::{Serve, ServeEnd, Supervision};
use runtime::schedule::{Clocked, RunEnd};
use runtime::timing::MissCauses;
use runtime::transport::ControllerPort;
use runtime::transport::direct::Direct;
use runtime::transport::iceoryx::{IoxControllerPort, IoxPlantPort, WaitConfig};
use runtime::transport::uds::{UdsControllerPort, UdsPlantPort, read_frame, write_frame};
use runtime::wait::WaitStrategy;
use scenario::Scenario;
use serde::Serialize;
use std::os::unix::net::{UnixListener, UnixStream};
use std::path::Path;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

/// The controller's SCHED_FIFO priority in real time, one below the plant's, as in a run.
const CONTROLLER_FIFO_PRIORITY: i32 = DEFAULT_FIFO_PRIORITY - 1;

/// `Torque::answers` of the socket peer's last frame, which carries its CPU time instead.
const END_OF_RUN: u64 = u64::MAX;
/// A lockstep torque that takes longer than this means the controller is gone or stuck.
const LOCKSTEP_TIMEOUT: Duration = Duration::from_secs(5);

/// One control loop over one transport: timing and CPU of both sides.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LoopResult {
    pub transport: String,
    pub controller: String,
    /// Paced by the clock (true) or lockstep (false).
    pub realtime: bool,
    pub rate_hz: f64,
    pub duration_s: f64,
    pub cycles: u64,
    pub on_time: u64,
    pub misses: u64,
    pub max_consecutive_misses: u64,
    pub stale_torques: u64,
    /// Ticks the plant itself reached more than a period late.
    pub overruns: u64,
    pub safe_stop: bool,
    pub wall_s: f64,
    /// Cycles per second of wall time (the figure of merit in lockstep).
    pub cycles_per_s: f64,
    pub plant_cpu_share: f64,
    pub controller_cpu_share: f64,
    /// State sent -> matching torque received, per on-time cycle.
    pub latency: LatencyResult,
    pub misses_by_cause: MissCauses,
    /// The round trip's parts (state hop, the controller's answer, torque hop).
    pub hops_us: Option<runtime::timing::HopsUs>,
    /// The host's floor beside the run (real time only).
    #[serde(flatten)]
    pub host: HostFloor,
}

impl LoopResult {
    /// Sets the host's floor measured around this run.
    pub fn with_host_floor(mut self, host: &HostWindow) -> LoopResult {
        self.host = self.host.with_window(host, self.wall_s);
        self
    }
}

/// Runs the plant node under the lockstep or the clocked schedule, over `transport`
/// with the two sides placed as `placement` says.
fn run_plant(
    node: &mut PlantNode,
    port: &mut impl runtime::transport::PlantPort,
    realtime: bool,
    (transport, placement): (Transport, Placement),
) -> Result<RunEnd> {
    let spec = runtime::deploy::LoopSpec {
        mode: if realtime {
            Mode::Realtime
        } else {
            Mode::Lockstep
        },
        transport,
        placement,
    };
    let timing = ScheduleTiming {
        lockstep_timeout: LOCKSTEP_TIMEOUT,
        clocked: Clocked::default(),
    };
    spec.run_schedule(&timing, node, port)
}

/// How the loop is run: its rate and duration, paced by the clock or in lockstep.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LoopSpec {
    pub rate_hz: f64,
    pub duration_s: f64,
    pub realtime: bool,
}

/// What a loop measurement is of: the transport, the controller, the scenario as run
/// and the schedule.
struct Setup<'a> {
    transport: &'a str,
    controller: &'a str,
    scenario: Scenario,
    realtime: bool,
}

impl<'a> Setup<'a> {
    /// The scenario at `rate_hz` for `duration_s`, validated, with a controller that
    /// builds (failing here, with the controller's own message, rather than in a peer).
    fn new(transport: &'a str, controller: &'a str, path: &Path, spec: LoopSpec) -> Result<Self> {
        let mut scenario = Scenario::load(path)?;
        scenario.run.rate_hz = spec.rate_hz;
        scenario.run.duration_s = spec.duration_s;
        scenario.validate()?;
        Controller::from_scenario(&scenario, controller)?;
        Ok(Setup {
            transport,
            controller,
            scenario,
            realtime: spec.realtime,
        })
    }

    /// The result of the loop whose plant node is `node`, with both sides' CPU time (ns).
    fn result(
        &self,
        node: &PlantNode,
        end: &RunEnd,
        (plant_cpu_ns, controller_cpu_ns): (u64, u64),
        pinned: String,
        notes: String,
    ) -> LoopResult {
        let counters = node.timing().counters();
        let wall_ns = end.ended_ns.saturating_sub(end.started_ns).max(1) as f64;
        let wall_s = wall_ns * 1e-9;
        let schedule = if self.realtime {
            "realtime"
        } else {
            "lockstep"
        };
        LoopResult {
            transport: self.transport.to_string(),
            controller: self.controller.to_string(),
            realtime: self.realtime,
            rate_hz: self.scenario.run.rate_hz,
            duration_s: self.scenario.run.duration_s,
            cycles: counters.cycles,
            on_time: counters.on_time,
            misses: counters.deadline_misses,
            max_consecutive_misses: counters.max_consecutive_misses,
            stale_torques: counters.stale_torques,
            overruns: node.overruns(),
            safe_stop: counters.safe_stop,
            wall_s,
            cycles_per_s: counters.cycles as f64 / wall_s,
            plant_cpu_share: plant_cpu_ns as f64 / wall_ns,
            controller_cpu_share: controller_cpu_ns as f64 / wall_ns,
            latency: LatencyResult::from_timing(
                format!("{}-loop-{schedule}", self.transport),
                node.timing(),
                pinned,
                notes,
            ),
            misses_by_cause: counters.misses_by_cause,
            hops_us: counters.hops_us,
            host: HostFloor::from_miss_streaks(&crate::periodic::miss_streaks_ns(node.events())),
        }
    }
}

/// The loop over a Unix socket: this process is the plant (core 0), a peer process the
/// controller (core 1).
pub fn over_uds(scenario_path: &Path, controller: &str, spec: LoopSpec) -> Result<LoopResult> {
    let setup = Setup::new("uds", controller, scenario_path, spec)?;
    let (rate_hz, realtime) = (spec.rate_hz, spec.realtime);
    let dir = SocketDir::create()?;
    let listener = UnixListener::bind(dir.socket())?;
    let mut conditions = Conditions::apply();
    if realtime {
        conditions.fifo(DEFAULT_FIFO_PRIORITY);
    }
    let mut peer = Peer::spawn(&PeerRole::UdsController(SocketController {
        path: dir.socket(),
        scenario: scenario_path.to_path_buf(),
        controller: controller.to_string(),
        rate_hz: Some(rate_hz),
        cpu: crate::PEER_CPU,
        fifo: realtime.then_some(CONTROLLER_FIFO_PRIORITY),
    }))?;
    let report = peer.wait_ready()?;
    let mut port = UdsPlantPort {
        stream: accept_peer(&listener)?,
    };
    let mut node = PlantNode::from_scenario(&setup.scenario);
    let cpu0 = process_cpu_ns();
    let end = run_plant(
        &mut node,
        &mut port,
        realtime,
        (Transport::Uds, Placement::Processes),
    )?;
    let plant_cpu_ns = process_cpu_ns() - cpu0;

    // End of run: the peer sees end of file and answers with its CPU time.
    port.stream.shutdown(std::net::Shutdown::Write)?;
    port.stream.set_read_timeout(Some(crate::PEER_TIMEOUT))?;
    let controller_cpu_ns = loop {
        let frame: Torque =
            read_frame(&mut port.stream).context("the controller did not report")?;
        if frame.answers == END_OF_RUN {
            break frame.stamp_ns;
        }
    };
    drop(port);
    peer.finish()?;
    let notes = format!(
        "plant node (this process) and controller `{controller}` over AF_UNIX SOCK_STREAM \
         frames of State/Torque, the framework's schedules and nodes; {}; no monitor \
         streams (compare with `hil run --no-monitor`); {}",
        if realtime {
            "plant ticks with clock_nanosleep(TIMER_ABSTIME) + 60 us spin, waits for the \
             torque with ppoll until the deadline, controller waits in ppoll"
        } else {
            "both sides wait in ppoll"
        },
        conditions.pm_qos_with(&report)
    );
    Ok(setup.result(
        &node,
        &end,
        (plant_cpu_ns, controller_cpu_ns),
        conditions.pinned_with(&report),
        notes,
    ))
}

/// The socket peer: the controller node serving states until the plant closes its
/// side, then its CPU time in a last frame.
pub fn uds_controller_peer(args: &SocketController) -> Result<()> {
    let SocketController {
        path,
        scenario,
        controller: name,
        rate_hz,
        cpu,
        fifo,
    } = args;
    let mut report = peer_setup(*cpu);
    if let Some(priority) = fifo {
        report.pinned = format!("{}, {}", report.pinned, set_fifo(*priority));
    }
    let mut scenario = Scenario::load(scenario)?;
    if let Some(rate) = *rate_hz {
        scenario.run.rate_hz = rate;
    }
    let mut node = ControllerNode::new(
        Controller::from_scenario(&scenario, name)?,
        runtime::link::instance_id(),
    );
    let stream = UnixStream::connect(path)
        .with_context(|| format!("cannot connect to {}", path.display()))?;
    let mut port = UdsControllerPort { stream };
    signal_ready(&report)?;
    let cpu0 = process_cpu_ns();
    let serve = Serve {
        check_every_ns: 1_000_000_000,
        period_ns: None,
    };
    let (end, answered) = serve.run(&mut node, &mut port, &mut ())?;
    if end != ServeEnd::PeerClosed {
        bail!("the controller stopped serving: {end:?}");
    }
    write_frame(
        &mut port.stream,
        &Torque {
            answers: END_OF_RUN,
            stamp_ns: process_cpu_ns() - cpu0,
            received_ns: 0,
            controller_id: answered,
            dof: 0,
            flags: 0,
            u: [0.0; MAX_DOF],
        },
    )?;
    wait_for_parent_to_finish();
    Ok(())
}

/// Ends a controller thread's serving when the plant thread is done.
struct UntilDone(Arc<AtomicBool>);

impl<P> Supervision<P> for UntilDone {
    fn idle(&mut self, _port: &mut P) -> Result<Option<String>> {
        Ok(self
            .0
            .load(Ordering::Relaxed)
            .then(|| "the plant thread is done".to_string()))
    }
}

/// The loop over iceoryx2's `local` service: plant and controller as two threads of this
/// process, pinned to cores 0 and 1, waiting as `wait` says.
pub fn over_local(
    scenario_path: &Path,
    controller: &str,
    spec: LoopSpec,
    wait: WaitStrategy,
) -> Result<LoopResult> {
    let setup = Setup::new("iceoryx2-local", controller, scenario_path, spec)?;
    let (rate_hz, realtime) = (spec.rate_hz, spec.realtime);
    let scenario = &setup.scenario;
    let run_id = crate::unique_name("bench-local-");
    let delivery = runtime::link::Delivery::DropWhenFull;
    let mut conditions = Conditions::apply();
    // In real time the same scheduling as `hil run`: plant at the default priority,
    // the controller one below.
    if realtime {
        conditions.fifo(DEFAULT_FIFO_PRIORITY);
    }
    let done = Arc::new(AtomicBool::new(false));
    let period_ns = realtime.then(|| (1e9 / rate_hz).round() as u64);

    let controller_thread = {
        let (run_id, done, scenario, name) = (
            run_id.clone(),
            done.clone(),
            scenario.clone(),
            controller.to_string(),
        );
        std::thread::Builder::new()
            .name("bench-local-controller".into())
            .spawn(move || -> Result<(u64, String)> {
                let mut pinned = describe(realtime::pin_to_cpu(crate::PEER_CPU), crate::PEER_CPU);
                if period_ns.is_some() {
                    pinned = format!("{pinned}, {}", set_fifo(CONTROLLER_FIFO_PRIORITY));
                }
                let link = Link::<Local>::open_as(&run_id, Process::Controller, delivery)?;
                let wait = WaitConfig {
                    strategy: wait,
                    spin_ns: 150_000,
                    wake_early_ns: 100_000,
                    margin: runtime::margin::MarginMode::Adaptive,
                };
                let instance_id = runtime::link::instance_id();
                let mut port = IoxControllerPort::<Local>::open(&link, wait, instance_id)?;
                let mut node =
                    ControllerNode::new(Controller::from_scenario(&scenario, &name)?, instance_id);
                let cpu0 = thread_cpu_ns();
                port.prepare()?;
                Serve {
                    check_every_ns: 20_000_000,
                    period_ns,
                }
                .run(&mut node, &mut port, &mut UntilDone(done))?;
                Ok((thread_cpu_ns() - cpu0, pinned))
            })
            .context("cannot start the controller thread")?
    };

    let plant_side = || -> Result<(PlantNode, RunEnd, u64)> {
        let link = Link::<Local>::open_as(&run_id, Process::Plant, delivery)?;
        let wait = WaitConfig {
            strategy: wait,
            spin_ns: 50_000,
            wake_early_ns: 0,
            margin: runtime::margin::MarginMode::Adaptive,
        };
        let mut port = IoxPlantPort::<Local>::open(&link, wait)?;
        port.handshake(&link, 0, Duration::from_secs(10))?;
        let mut node = PlantNode::from_scenario(scenario);
        let cpu0 = thread_cpu_ns();
        let end = run_plant(
            &mut node,
            &mut port,
            realtime,
            (Transport::Iceoryx2, Placement::Threads),
        )?;
        Ok((node, end, thread_cpu_ns() - cpu0))
    };
    let plant = plant_side();
    done.store(true, Ordering::Relaxed);
    let served = controller_thread
        .join()
        .map_err(|_| anyhow!("the controller thread panicked"))?;
    let (node, end, plant_cpu_ns) = plant?;
    let (controller_cpu_ns, peer_pinned) = served?;
    let notes = format!(
        "plant node and controller `{controller}` as two threads over iceoryx2 local::Service \
         ({wait} wait), the framework's schedules and nodes; no monitor streams; {}",
        conditions.pm_qos
    );
    Ok(setup.result(
        &node,
        &end,
        (plant_cpu_ns, controller_cpu_ns),
        format!(
            "plant thread: {}; controller thread: {peer_pinned}",
            conditions.pinned
        ),
        notes,
    ))
}

/// The loop in one thread over direct calls (lockstep): cycles per second without IPC.
pub fn in_process(scenario_path: &Path, controller: &str) -> Result<f64> {
    let scenario = Scenario::load(scenario_path)?;
    let node = ControllerNode::new(Controller::from_scenario(&scenario, controller)?, 1);
    let mut port = Direct::new(node, ());
    let mut plant = PlantNode::from_scenario(&scenario);
    let spec = runtime::deploy::LoopSpec {
        mode: Mode::Lockstep,
        transport: Transport::Local,
        placement: Placement::InProcess,
    };
    let end = spec.run_schedule(&ScheduleTiming::unbounded(), &mut plant, &mut port)?;
    Ok(end.cycles_run as f64 / (end.ended_ns.saturating_sub(end.started_ns).max(1) as f64 * 1e-9))
}

fn describe(result: Result<(), String>, cpu: usize) -> String {
    match result {
        Ok(()) => format!("cpu {cpu}"),
        Err(e) => format!("refused ({e})"),
    }
}
