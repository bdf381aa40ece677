//! Starts the three processes of one run in order (monitor, controller, plant), each
//! after the previous one has announced itself; injects the scheduled faults; turns
//! any unexpected child failure into a failed run with that child's message; and makes
//! sure no child outlives the run, whatever happens (error, Ctrl-C, panic).

use crate::children::{Children, Running, describe};
use crate::faults::{Action, Fault};
use crate::logs::Log;
use crate::pause::Pause;
use anyhow::{Context, Result, anyhow, bail};
use ipc_types::CONTRACT_VERSION;
use ipc_types::messages::{Announce, AnnounceKind, Event, EventKind, Process};
use ipc_types::services::CONTROL_HISTORY;
use runtime::cli::{MonitorArgs, PlantArgs, to_argv};
use runtime::clock::now_ns;
use runtime::link::{self, Link, Pub, Sub, publish, receive};
use runtime::namespace;
use runtime::termination;
use runtime::two_host::Role;
use serde::Serialize;
use std::collections::VecDeque;
use std::path::PathBuf;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

pub use crate::processes_file::write_processes;

mod inject;
mod started;

pub use started::{ControllerPlan, PlantCommand};

/// Everything needed to start one run: each process's typed command line.
#[derive(Debug, Clone)]
pub struct Plan {
    /// Directory holding the `plant`, `controller` and `monitor` binaries.
    pub bin_dir: PathBuf,
    pub run_id: String,
    pub out_dir: PathBuf,
    pub plant: PlantArgs,
    /// The user's command started in place of the `plant` binary, given `plant`'s
    /// parameters in its environment.
    pub plant_cmd: Option<PlantCommand>,
    pub controller: ControllerPlan,
    /// `None`: run without a monitor (no recording, summary, figures).
    pub monitor: Option<MonitorArgs>,
    pub faults: Vec<Fault>,
    pub startup_timeout: Duration,
    /// Control rate, to stamp injected faults with their cycle.
    pub rate_hz: f64,
    /// Forward the children's stderr to ours (otherwise only to their log files).
    pub echo: bool,
    /// One host's side of a two-host run: its bridge, and the network faults it injects.
    pub two_host: Option<crate::two_host::Side>,
}

impl Plan {
    /// The CPUs plant and controller are pinned to (what the supervisor's own threads
    /// keep off).
    fn loop_cpus(&self) -> Vec<usize> {
        let controller = match &self.controller {
            ControllerPlan::Builtin(args) => args.looping.cpu,
            ControllerPlan::Command { realtime, .. } => realtime.cpu,
            ControllerPlan::ByHand { .. } | ControllerPlan::InPlant => None,
        };
        [self.plant.looping.cpu, controller]
            .into_iter()
            .flatten()
            .collect()
    }
}

/// A fault as it was carried out.
#[derive(Debug, Clone, Serialize)]
pub struct InjectedFault {
    #[serde(flatten)]
    pub fault: Fault,
    pub pid: u32,
    /// `CLOCK_MONOTONIC` ns when the signal was sent (or the process started).
    pub stamp_ns: u64,
    /// Run time (s since cycle 0) when it was carried out.
    pub run_time_s: f64,
    /// For `stop`: when SIGCONT was sent.
    pub resumed_ns: Option<u64>,
}

/// What happened to the processes of a run.
#[derive(Debug, Default)]
pub struct Outcome {
    /// Every process incarnation started: (process, pid).
    pub started: Vec<(Process, u32)>,
    /// How each incarnation ended.
    pub exits: Vec<(Process, u32, String)>,
    pub injected: Vec<InjectedFault>,
    pub injected_net: Vec<crate::netfaults::InjectedNetFault>,
    /// `CLOCK_MONOTONIC` ns of cycle 0.
    pub t0_ns: Option<u64>,
}

/// Refuses a run id that live processes are using (joining would command their robot),
/// and removes what killed processes of an earlier run with this id left behind. A
/// process killed a moment ago may still be exiting, or hold its node as a zombie: that
/// is waited out (1 s for a running process, 3 s for a dead one's node), not mistaken
/// for a live run.
pub fn claim_run_id(run_id: &str) -> Result<()> {
    namespace::check_owned(run_id)?;
    let start = Instant::now();
    loop {
        let alive: Vec<_> = namespace::list_nodes(run_id)?
            .into_iter()
            .filter(|n| n.alive)
            .collect();
        let live: Vec<String> = alive
            .iter()
            .filter(|n| namespace::process_running(n.pid))
            .map(|n| format!("{} (pid {})", n.name, n.pid))
            .collect();
        // A process SIGKILLed a moment ago may still be exiting: give it a second.
        if !live.is_empty() && start.elapsed() > Duration::from_secs(1) {
            bail!(
                "run id `{run_id}` is in use by live processes: {}; choose another --run-id",
                live.join(", ")
            );
        }
        if alive.is_empty() || start.elapsed() > Duration::from_secs(3) {
            break;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    namespace::remove_dead_nodes(run_id)?;
    Ok(())
}

struct Session<'a> {
    plan: &'a Plan,
    children: Children,
    outcome: Outcome,
    control: Sub<Announce>,
    events: Pub<Event>,
    /// Hellos seen: (process, pid, contract version).
    hellos: Vec<(Process, u32, u32)>,
    /// Stops under way: their fault's index in `outcome.injected`, and the pause.
    pauses: Vec<(usize, Pause)>,
}

impl Session<'_> {
    fn spawn(&mut self, process: Process) -> Result<u32> {
        let own = |name: &str| self.plan.bin_dir.join(name);
        let (binary, args, env, realtime) = match (process, &self.plan.monitor) {
            (Process::Plant, _) => match &self.plan.plant_cmd {
                Some(command) => (
                    command.argv[0].clone().into(),
                    command.argv[1..].to_vec(),
                    &command.env[..],
                    None,
                ),
                None => (own("plant"), to_argv(&self.plan.plant), &[][..], None),
            },
            (Process::Controller, _) => match &self.plan.controller {
                ControllerPlan::Builtin(args) => (own("controller"), to_argv(args), &[][..], None),
                ControllerPlan::Command {
                    argv,
                    env,
                    realtime,
                } => (
                    argv[0].clone().into(),
                    argv[1..].to_vec(),
                    &env[..],
                    Some(realtime),
                ),
                ControllerPlan::ByHand { .. } => {
                    bail!("a controller started by hand cannot be started by the supervisor")
                }
                ControllerPlan::InPlant => bail!("the plant runs this controller in place"),
            },
            (Process::Monitor, Some(monitor)) => (own("monitor"), to_argv(monitor), &[][..], None),
            (Process::Bridge, _) => match &self.plan.two_host {
                Some(side) => (
                    own(runtime::two_host::BRIDGE_BINARY),
                    to_argv(&side.bridge),
                    &[][..],
                    None,
                ),
                None => bail!("a single-host run has no bridge"),
            },
            _ => bail!("{process} is not a process a run starts"),
        };
        let (log, stderr) = Log::open(
            &self.plan.out_dir.join(format!("{process}.log")),
            self.plan.echo,
            &self.plan.loop_cpus(),
        )?;
        // A foreign controller's or plant's stdout goes to its log too (Python prints
        // there), and so does the bridge's (zenoh logs there).
        let foreign_plant = process == Process::Plant && self.plan.plant_cmd.is_some();
        let to_log = realtime.is_some() || foreign_plant || process == Process::Bridge;
        let stdout = match (to_log, self.plan.echo) {
            (true, _) => Stdio::from(stderr.try_clone()?),
            (false, true) => Stdio::inherit(),
            (false, false) => Stdio::null(),
        };
        let mut notes = realtime.map(|_| stderr.try_clone()).transpose()?;
        let mut command = Command::new(&binary);
        if foreign_plant {
            // Only the run's parameters: none inherited from the shell that ran `hil`.
            for name in crate::external::plant_variables() {
                command.env_remove(name);
            }
        }
        command
            .args(args)
            .envs(env.iter().map(|(k, v)| (k, v)))
            // The child dies with us (runtime::cli::run_main reads this).
            .env(
                runtime::cli::SUPERVISOR_PID_ENV,
                std::process::id().to_string(),
            )
            .stdin(Stdio::null())
            .stdout(stdout)
            .stderr(stderr);
        let child = command
            .spawn()
            .with_context(|| format!("cannot start {}", binary.display()))?;
        let pid = child.id();
        if let (Some(request), Some(log)) = (realtime, notes.as_mut()) {
            use std::io::Write;
            for line in crate::external::apply_realtime(pid, request) {
                let line = match line {
                    Ok(granted) => format!("hil: controller pid {pid}: {granted}"),
                    Err(refused) => format!("hil: warning: controller pid {pid}: {refused}"),
                };
                let _ = writeln!(log, "{line}");
            }
        }
        self.outcome.started.push((process, pid));
        self.children.0.push(Running {
            process,
            child,
            pid,
            killed_by_fault: false,
            log,
            exited: None,
        });
        Ok(pid)
    }

    /// Reads announcements; remembers hellos and the start of cycle 0.
    fn poll_control(&mut self) -> Result<()> {
        while let Some(a) = receive(&self.control)? {
            let Some(process) = Process::from_u32(a.process) else {
                continue;
            };
            match AnnounceKind::from_u32(a.kind) {
                Some(AnnounceKind::Hello) => self.hellos.push((process, a.pid, a.contract)),
                Some(AnnounceKind::Started) => self.outcome.t0_ns = Some(a.stamp_ns),
                _ => {}
            }
        }
        Ok(())
    }

    /// Fails the run if a child died unexpectedly.
    fn check_children(&mut self) -> Result<()> {
        for r in self.children.0.iter_mut() {
            if r.exited.is_some() {
                continue;
            }
            if let Some(status) = r.poll() {
                self.outcome
                    .exits
                    .push((r.process, r.pid, describe(&status)));
                // A plant that stopped the run in a safe stop ended as it should.
                let safe_stop = r.process == Process::Plant
                    && status.code() == Some(i32::from(runtime::cli::ExitWith::SAFE_STOP));
                if !status.success() && !r.killed_by_fault && !safe_stop {
                    bail!(
                        "{} (pid {}) failed with {}: {}",
                        r.process,
                        r.pid,
                        describe(&status),
                        r.log.last_message()
                    );
                }
            }
        }
        Ok(())
    }

    fn start(&mut self, process: Process) -> Result<()> {
        let since = std::time::SystemTime::now();
        let (pid, timeout) = match (process, &self.plan.controller) {
            (Process::Controller, ControllerPlan::InPlant) => return Ok(()),
            (Process::Controller, ControllerPlan::ByHand { env, timeout }) => {
                eprintln!(
                    "{}",
                    crate::external::by_hand_instructions(env, timeout.as_secs_f64())
                );
                (None, *timeout)
            }
            // A bridge waits for the other host, which may start later.
            (Process::Bridge, _) => (
                Some(self.spawn(process)?),
                self.plan.startup_timeout
                    + self.plan.two_host.as_ref().map_or(Duration::ZERO, |side| {
                        Duration::from_secs_f64(side.bridge.link.peer_timeout)
                    }),
            ),
            _ => (Some(self.spawn(process)?), self.plan.startup_timeout),
        };
        let who = pid.map_or(String::new(), |pid| format!(" (pid {pid})"));
        let deadline = Instant::now() + timeout;
        loop {
            self.poll_control()?;
            self.check_children()?;
            let hello = self
                .hellos
                .iter()
                .find(|&&(p, id, _)| p == process && pid.is_none_or(|pid| started_by(id, pid)))
                .copied();
            if let Some((_, id, contract)) = hello
                && contract != CONTRACT_VERSION
            {
                bail!(
                    "{process} (pid {id}) speaks contract version {contract}; this hil speaks \
                     {CONTRACT_VERSION}"
                );
            }
            let up = match process {
                Process::Plant => self.outcome.t0_ns.is_some(),
                _ => hello.is_some(),
            };
            if up {
                if let (None, Some((_, id, _))) = (pid, hello) {
                    self.outcome.started.push((process, id));
                }
                return Ok(());
            }
            if pid.is_some() && self.children.0.last().is_some_and(|r| r.exited.is_some()) {
                bail!("{process}{who} exited during start-up");
            }
            if termination::requested() {
                bail!("interrupted during start-up");
            }
            if Instant::now() > deadline {
                let clue = match process {
                    Process::Controller => format!(
                        ": {}",
                        runtime::startup_clue::startup_clue(&self.plan.run_id, since)
                    ),
                    _ => String::new(),
                };
                bail!(
                    "{process}{who} did not come up within {:.0} s{clue}",
                    timeout.as_secs_f64()
                );
            }
            std::thread::sleep(Duration::from_millis(2));
        }
    }
}

/// Whether the process `hello` that said hello is the one started as `started`, or runs
/// below it (a controller command behind a wrapper that stays, such as `sh -c`).
pub(crate) fn started_by(hello: u32, started: u32) -> bool {
    hello == started || runtime::cli::ancestors(hello).contains(&started)
}

/// Runs one experiment to its end.
pub fn run(plan: &Plan) -> Result<Outcome> {
    claim_run_id(&plan.run_id)?;
    let delivery = plan.plant.run.mode.delivery();
    let link = Link::open(&plan.run_id, Process::Supervisor, delivery)?;
    let mut session = Session {
        plan,
        children: Children(Vec::new()),
        outcome: Outcome::default(),
        control: link.subscriber(CONTROL_HISTORY)?,
        events: link.publisher()?,
        hellos: Vec::new(),
        pauses: Vec::new(),
    };
    let result = supervise(&mut session);
    if result.is_err() {
        session.children.stop_all(Duration::from_secs(2));
    }
    drop(session.control);
    drop(session.events);
    let outcome = std::mem::take(&mut session.outcome);
    drop(session.children);
    drop(link);
    namespace::remove_dead_nodes(&plan.run_id)?;
    namespace::remove_run_files(&plan.run_id)?;
    result.map(|()| outcome)
}

fn supervise(s: &mut Session) -> Result<()> {
    let role = s.plan.two_host.as_ref().map(|side| side.role);
    if s.plan.monitor.is_some() && role != Some(Role::Controller) {
        s.start(Process::Monitor)?;
    }
    for &process in crate::two_host::start_order(role) {
        s.start(process)?;
    }
    // The controller's host learns cycle 0's time from the plant's host.
    let mut net = crate::two_host::NetSchedule::new(s.plan.two_host.as_ref())?;
    let first_cycle_by = Instant::now()
        + s.plan.startup_timeout
        + s.plan.two_host.as_ref().map_or(Duration::ZERO, |side| {
            Duration::from_secs_f64(side.bridge.link.peer_timeout)
        });
    let t0 = loop {
        s.poll_control()?;
        if let Some(t0) = s.outcome.t0_ns {
            break t0;
        }
        s.check_children()?;
        // What check_children judged, not a fresh poll: a child that died since would be
        // taken as ended without its failure being reported.
        if s.children.0.iter().all(|r| r.exited.is_some()) {
            return Ok(());
        }
        if termination::requested() {
            s.children.stop_all(Duration::from_secs(3));
            bail!("interrupted");
        }
        if Instant::now() > first_cycle_by {
            bail!("the plant's first cycle was not announced within the start-up timeout");
        }
        std::thread::sleep(Duration::from_millis(1));
    };
    let ender = match role {
        Some(Role::Controller) => Process::Controller,
        _ => Process::Plant,
    };
    let mut end = crate::run_end::EndWatch::new(ender, s.plan.startup_timeout);

    let mut pending: Vec<Fault> = s.plan.faults.clone();
    pending.sort_by(|a, b| a.at_s.total_cmp(&b.at_s));
    let mut pending: VecDeque<Fault> = pending.into();
    loop {
        s.poll_control()?;
        let now = now_ns();
        let run_time_s = now.saturating_sub(t0) as f64 * 1e-9;
        while pending
            .front()
            .is_some_and(|f| f.at_s <= run_time_s && now >= t0)
        {
            let fault = pending.pop_front().expect("front exists");
            s.inject(fault, run_time_s)?;
            if let (Action::Restart, Some(done)) = (fault.action, s.outcome.injected.last()) {
                end.restarted(fault.process, done.pid, run_time_s);
            }
        }
        net.step(run_time_s, &mut s.outcome.injected_net, s.plan.echo)?;
        let Session {
            pauses, outcome, ..
        } = &mut *s;
        pauses.retain_mut(|(index, pause)| match pause.resumed() {
            Some(ns) => {
                outcome.injected[*index].resumed_ns = Some(ns);
                false
            }
            None => true,
        });
        s.check_children()?;
        end.step(
            &mut s.children,
            &s.hellos,
            pending.iter().copied(),
            run_time_s,
        )?;
        // (Judged exits only, as above.) A stopped child that ended cannot be resumed;
        // nothing is left to wait for.
        if s.children.0.iter().all(|r| r.exited.is_some()) {
            return Ok(());
        }
        if termination::requested() {
            s.children.stop_all(Duration::from_secs(3));
            bail!("interrupted");
        }
        std::thread::sleep(Duration::from_millis(1));
    }
}
