//! Starts the three processes of one run in order (monitor, controller, plant), each
//! after the previous one has announced itself; injects the scheduled faults; turns
//! any unexpected child failure into a failed run with that child's message; and makes
//! sure no child outlives the run, whatever happens (error, Ctrl-C, panic).

use crate::faults::{Action, Fault};
use anyhow::{Context, Result, anyhow, bail};
use ipc_types::clock::now_ns;
use ipc_types::link::{self, Link, Pub, Sub, publish, receive, termination};
use ipc_types::messages::{Announce, AnnounceKind, Event, EventKind, Process};
use ipc_types::services::CONTROL_HISTORY;
use serde::Serialize;
use std::collections::VecDeque;
use std::io::{BufRead, BufReader, Write};
use std::path::PathBuf;
use std::process::{Child, Command, ExitStatus, Stdio};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// Everything needed to start one run.
#[derive(Debug, Clone)]
pub struct Plan {
    /// Directory holding the `plant`, `controller` and `monitor` binaries.
    pub bin_dir: PathBuf,
    pub run_id: String,
    pub out_dir: PathBuf,
    /// The scenario file every process loads (already validated).
    pub scenario_file: PathBuf,
    pub mode: ipc_types::cli::Mode,
    /// Run a monitor (recording, summary, figures).
    pub monitor: bool,
    /// Extra arguments per process, e.g. `--controller smdob --wait hybrid --cpu 1`.
    pub plant_args: Vec<String>,
    pub controller_args: Vec<String>,
    pub monitor_args: Vec<String>,
    pub faults: Vec<Fault>,
    pub startup_timeout: Duration,
    /// Control rate, to stamp injected faults with their cycle.
    pub rate_hz: f64,
    /// Forward the children's stderr to ours (otherwise only to their log files).
    pub echo: bool,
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
    /// `CLOCK_MONOTONIC` ns of cycle 0.
    pub t0_ns: Option<u64>,
}

struct Running {
    process: Process,
    child: Child,
    pid: u32,
    /// Killed on purpose: its death does not fail the run.
    killed_by_fault: bool,
    tail: Arc<Mutex<VecDeque<String>>>,
    exited: Option<ExitStatus>,
}

/// Kills every child still running when dropped (error paths, panics).
struct Children(Vec<Running>);

impl Drop for Children {
    fn drop(&mut self) {
        for r in self.0.iter_mut().filter(|r| r.exited.is_none()) {
            let _ = r.child.kill();
            let _ = r.child.wait();
        }
    }
}

impl Children {
    fn live(&mut self, process: Process) -> Option<&mut Running> {
        self.0
            .iter_mut()
            .rev()
            .find(|r| r.process == process && r.exited.is_none())
    }

    /// Asks live children to stop (SIGTERM), then kills what is left after `grace`.
    fn stop_all(&mut self, grace: Duration) {
        for r in self.0.iter().filter(|r| r.exited.is_none()) {
            // SAFETY: plain kill(2) on our own child's pid.
            unsafe { libc::kill(r.pid as i32, libc::SIGTERM) };
        }
        let start = Instant::now();
        while start.elapsed() < grace && self.0.iter_mut().any(|r| r.poll().is_none()) {
            std::thread::sleep(Duration::from_millis(5));
        }
        for r in self.0.iter_mut().filter(|r| r.exited.is_none()) {
            let _ = r.child.kill();
            r.exited = r.child.wait().ok();
        }
    }
}

impl Running {
    fn poll(&mut self) -> Option<ExitStatus> {
        if self.exited.is_none() {
            self.exited = self.child.try_wait().ok().flatten();
        }
        self.exited
    }

    fn last_message(&self) -> String {
        let tail = self
            .tail
            .lock()
            .map(|t| t.iter().cloned().collect::<Vec<_>>())
            .unwrap_or_default();
        tail.iter()
            .rev()
            .find(|l| l.contains("error"))
            .or(tail.last())
            .cloned()
            .unwrap_or_else(|| "(no message)".to_string())
    }
}

fn describe(status: &ExitStatus) -> String {
    use std::os::unix::process::ExitStatusExt;
    match (status.code(), status.signal()) {
        (Some(code), _) => format!("exit status {code}"),
        (None, Some(sig)) => format!("killed by signal {sig}"),
        _ => "unknown end".to_string(),
    }
}

/// Refuses a run id that live processes are using (joining would command their robot),
/// and removes what killed processes of an earlier run with this id left behind. A
/// process killed a moment ago may still be exiting, or hold its node as a zombie: that
/// is waited out (1 s for a running process, 3 s for a dead one's node), not mistaken
/// for a live run.
pub fn claim_run_id(run_id: &str) -> Result<()> {
    let start = Instant::now();
    loop {
        let alive: Vec<_> = link::list_nodes(run_id)?
            .into_iter()
            .filter(|n| n.alive)
            .collect();
        let live: Vec<String> = alive
            .iter()
            .filter(|n| link::process_running(n.pid))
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
    link::remove_dead_nodes(run_id)?;
    Ok(())
}

struct Session<'a> {
    plan: &'a Plan,
    children: Children,
    outcome: Outcome,
    control: Sub<Announce>,
    events: Pub<Event>,
    hellos: Vec<(Process, u32)>,
}

impl Session<'_> {
    fn spawn(&mut self, process: Process) -> Result<u32> {
        let binary = self.plan.bin_dir.join(process.as_str());
        let extra = match process {
            Process::Plant => &self.plan.plant_args,
            Process::Controller => &self.plan.controller_args,
            _ => &self.plan.monitor_args,
        };
        let mut command = Command::new(&binary);
        command
            .arg("--scenario")
            .arg(&self.plan.scenario_file)
            .arg("--run-id")
            .arg(&self.plan.run_id)
            .arg("--mode")
            .arg(self.plan.mode.as_str())
            .arg("--out")
            .arg(&self.plan.out_dir)
            .args(extra)
            .stdin(Stdio::null())
            .stdout(if self.plan.echo {
                Stdio::inherit()
            } else {
                Stdio::null()
            })
            .stderr(Stdio::piped());
        let mut child = command
            .spawn()
            .with_context(|| format!("cannot start {}", binary.display()))?;
        let pid = child.id();
        let tail = Arc::new(Mutex::new(VecDeque::new()));
        let stderr = child.stderr.take().expect("stderr is piped");
        let log_path = self.plan.out_dir.join(format!("{process}.log"));
        let (sink, echo) = (tail.clone(), self.plan.echo);
        std::thread::spawn(move || {
            let mut log = std::fs::OpenOptions::new()
                .create(true)
                .append(true)
                .open(log_path)
                .ok();
            for line in BufReader::new(stderr).lines().map_while(Result::ok) {
                if echo {
                    eprintln!("{line}");
                }
                if let Some(log) = log.as_mut() {
                    let _ = writeln!(log, "{line}");
                }
                if let Ok(mut tail) = sink.lock() {
                    if tail.len() == 20 {
                        tail.pop_front();
                    }
                    tail.push_back(line);
                }
            }
        });
        self.outcome.started.push((process, pid));
        self.children.0.push(Running {
            process,
            child,
            pid,
            killed_by_fault: false,
            tail,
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
                Some(AnnounceKind::Hello) => self.hellos.push((process, a.pid)),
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
                if !status.success() && !r.killed_by_fault {
                    // Let its stderr thread catch up with the last lines.
                    std::thread::sleep(Duration::from_millis(50));
                    bail!(
                        "{} (pid {}) failed with {}: {}",
                        r.process,
                        r.pid,
                        describe(&status),
                        r.last_message()
                    );
                }
            }
        }
        Ok(())
    }

    fn start(&mut self, process: Process) -> Result<()> {
        let pid = self.spawn(process)?;
        let deadline = Instant::now() + self.plan.startup_timeout;
        loop {
            self.poll_control()?;
            self.check_children()?;
            let up = match process {
                Process::Plant => self.outcome.t0_ns.is_some(),
                _ => self.hellos.iter().any(|&(p, id)| p == process && id == pid),
            };
            if up {
                return Ok(());
            }
            if self.children.0.last().is_some_and(|r| r.exited.is_some()) {
                bail!("{process} (pid {pid}) exited during start-up");
            }
            if termination::requested() {
                bail!("interrupted during start-up");
            }
            if Instant::now() > deadline {
                bail!(
                    "{process} (pid {pid}) did not come up within {:.0} s",
                    self.plan.startup_timeout.as_secs_f64()
                );
            }
            std::thread::sleep(Duration::from_millis(2));
        }
    }

    fn inject(&mut self, fault: Fault, run_time_s: f64) -> Result<()> {
        let pid = match fault.action {
            Action::Restart => self.spawn(fault.process)?,
            Action::Kill | Action::Stop { .. } => {
                let running = self.children.live(fault.process).ok_or_else(|| {
                    anyhow!(
                        "fault {}:{}: no live {} to signal",
                        fault.action_name(),
                        fault.process,
                        fault.process
                    )
                })?;
                let signal = if fault.action == Action::Kill {
                    libc::SIGKILL
                } else {
                    libc::SIGSTOP
                };
                if fault.action == Action::Kill {
                    running.killed_by_fault = true;
                }
                // SAFETY: kill(2) on our own child's pid.
                unsafe { libc::kill(running.pid as i32, signal) };
                running.pid
            }
        };
        let stamp_ns = now_ns();
        let cycle = (run_time_s * self.plan.rate_hz) as u64;
        let _ = publish(
            &self.events,
            link::event(
                Process::Supervisor,
                EventKind::FaultInjected,
                cycle,
                run_time_s,
                pid as u64,
            ),
        );
        if self.plan.echo {
            eprintln!(
                "hil: injected {} on {} (pid {pid}) at {run_time_s:.3} s",
                fault.action_name(),
                fault.process
            );
        }
        self.outcome.injected.push(InjectedFault {
            fault,
            pid,
            stamp_ns,
            run_time_s,
            resumed_ns: None,
        });
        Ok(())
    }
}

/// Runs one experiment to its end.
pub fn run(plan: &Plan) -> Result<Outcome> {
    claim_run_id(&plan.run_id)?;
    let delivery = plan.mode.delivery();
    let link = Link::open(&plan.run_id, Process::Supervisor, delivery)?;
    let mut session = Session {
        plan,
        children: Children(Vec::new()),
        outcome: Outcome::default(),
        control: link.subscriber(CONTROL_HISTORY)?,
        events: link.publisher()?,
        hellos: Vec::new(),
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
    link::remove_dead_nodes(&plan.run_id)?;
    link::remove_run_files(&plan.run_id)?;
    result.map(|()| outcome)
}

fn supervise(s: &mut Session) -> Result<()> {
    if s.plan.monitor {
        s.start(Process::Monitor)?;
    }
    s.start(Process::Controller)?;
    s.start(Process::Plant)?;
    let t0 = s.outcome.t0_ns.expect("plant started");

    let mut pending: Vec<Fault> = s.plan.faults.clone();
    pending.sort_by(|a, b| a.at_s.total_cmp(&b.at_s));
    let mut pending: VecDeque<Fault> = pending.into();
    let mut resume: Vec<(u64, u32, usize)> = Vec::new(); // (when, pid, index in injected)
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
            if let Action::Stop { duration_s } = fault.action {
                let index = s.outcome.injected.len() - 1;
                resume.push((
                    now + (duration_s * 1e9) as u64,
                    s.outcome.injected[index].pid,
                    index,
                ));
            }
        }
        resume.retain(|&(when, pid, index)| {
            if now < when {
                return true;
            }
            // SAFETY: kill(2) on our own child's pid.
            unsafe { libc::kill(pid as i32, libc::SIGCONT) };
            s.outcome.injected[index].resumed_ns = Some(now_ns());
            false
        });
        s.check_children()?;
        if s.children.0.iter_mut().all(|r| r.poll().is_some()) {
            // A stopped child that ended cannot be resumed; nothing is left to wait for.
            return Ok(());
        }
        if termination::requested() {
            s.children.stop_all(Duration::from_secs(3));
            bail!("interrupted");
        }
        std::thread::sleep(Duration::from_millis(1));
    }
}
