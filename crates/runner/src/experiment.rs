//! One experiment as a user asks for it, validated before anything starts, then carried
//! out: across the three processes (lockstep or real time) or in one process. `hil run`
//! builds one from its command line; the benchmark and the soak build them directly.

mod check;
mod fault_summary;
mod offline;
mod plan;

pub use self::plan::bin_dir;
use crate::fallback_summary::{summary_from_plant, summary_needs_recordings};
use crate::faults::Fault;
use crate::netfaults::NetFault;
pub use crate::overrides::{Overrides, load_scenario};
use crate::run_dir;
use crate::supervisor;
use anyhow::{Context, Result};
use runtime::cli::Mode;
use runtime::delay::{DelaySpec, Nanos};
use runtime::deploy::Transport;
use runtime::margin::MarginMode;
use runtime::reports::{PlantTiming, SafeStop};
use runtime::two_host::Role;
use runtime::wait::WaitStrategy;
use scenario::Scenario;
use std::path::PathBuf;
use std::time::Duration;

/// How the run is carried out.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RunMode {
    /// Three processes, deterministic, as fast as the IPC allows.
    Lockstep,
    /// Three processes, paced by the clock, a deadline on every cycle.
    Realtime,
    /// One process, no IPC: the reference the lockstep run must match bit for bit.
    Offline,
}

/// SCHED_FIFO priority of the plant in real time (the controller runs one below): above
/// the kernel's threaded interrupt handlers' default 50, below its watchdogs at 99.
pub const DEFAULT_FIFO_PRIORITY: i32 = 80;

/// Real-time knobs of plant and controller. In real time the defaults pin the plant to
/// CPU 0 and the controller to CPU 1, both SCHED_FIFO, with the PM QoS request held, so
/// the monitor and anything else on the machine cannot preempt the loop.
#[derive(Debug, Clone, PartialEq)]
pub struct Knobs {
    pub wait: WaitStrategy,
    pub margin: MarginMode,
    pub plant_cpu: Option<usize>,
    pub controller_cpu: Option<usize>,
    pub fifo: Option<i32>,
    pub mlockall: bool,
    /// Real time: pin to CPUs 0 and 1 unless told otherwise.
    pub pin: bool,
    /// Real time: SCHED_FIFO unless told otherwise.
    pub fifo_by_default: bool,
    /// Real time: hold `/dev/cpu_dma_latency` = 0.
    pub pm_qos: bool,
}

impl Default for Knobs {
    fn default() -> Self {
        Knobs {
            wait: WaitStrategy::Hybrid,
            margin: MarginMode::Adaptive,
            plant_cpu: None,
            controller_cpu: None,
            fifo: None,
            mlockall: false,
            pin: true,
            fifo_by_default: true,
            pm_qos: true,
        }
    }
}

/// Who answers the plant's states.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum ControllerSource {
    /// The built-in controller [`Experiment::controller`] of the registry.
    Builtin,
    /// The user's command (split into words like a shell, run without one) in place of
    /// the built-in controller; [`Experiment::controller`] only names it.
    Command(String),
    /// Nothing is started: the run waits for a controller started by hand.
    ByHand,
}

/// How long `hil run` waits for a controller started by hand unless told otherwise (time to
/// start a debugger).
pub const BY_HAND_TIMEOUT: Duration = Duration::from_secs(600);

#[derive(Debug, Clone, PartialEq)]
pub struct Experiment {
    pub scenario_file: PathBuf,
    /// What the command line changes in the scenario.
    pub overrides: Overrides,
    /// The built-in controller to run, or the name an external one has in the summary.
    pub controller: String,
    pub source: ControllerSource,
    /// The user's command run in place of the built-in plant (split into words like a
    /// shell, run without one), e.g. a robot's driver on the client library.
    pub plant_cmd: Option<String>,
    pub mode: RunMode,
    /// Default: `runs/<run-id>/`.
    pub out: Option<PathBuf>,
    /// Replace an earlier run in `out` (`--overwrite`); without it a non-empty `out` is
    /// refused.
    pub overwrite: bool,
    /// Default: date-time-pid.
    pub run_id: Option<String>,
    pub faults: Vec<Fault>,
    pub knobs: Knobs,
    pub inject_delay: Option<DelaySpec>,
    /// Lockstep and in-process: every torque acts this far into its period.
    pub lockstep_latency: Option<Nanos>,
    pub monitor: bool,
    /// Forward the processes' messages to our stderr.
    pub echo: bool,
    pub startup_timeout: Duration,
    /// One host's side of a two-host run (`--role`); `None`: everything on this host.
    pub two_host: Option<TwoHostSpec>,
    /// Faults of the network between the hosts (`partition@`, `netdelay@`, `netloss@`).
    pub net_faults: Vec<NetFault>,
    /// What carries state and torque between plant and controller (`--transport`).
    pub transport: Transport,
}

/// `--role plant --listen tcp/ADDR:PORT` or `--role controller --connect tcp/ADDR:PORT`.
#[derive(Debug, Clone, PartialEq)]
pub struct TwoHostSpec {
    pub role: Role,
    /// Where this host's bridge meets the other's, and how it judges the link.
    pub link: runtime::two_host::LinkArgs,
    /// The interface a `netdelay` fault delays (default: the one holding the listen
    /// address).
    pub net_dev: Option<String>,
}

/// Where a run's results are, and whether it ended braked.
#[derive(Debug, Clone, PartialEq)]
pub struct Ran {
    pub out: PathBuf,
    pub run_id: String,
    pub safe_stop: Option<SafeStop>,
}

impl Experiment {
    /// The default experiment of `scenario_file` with `controller` in `mode`.
    pub fn new(scenario_file: impl Into<PathBuf>, controller: &str, mode: RunMode) -> Self {
        Experiment {
            scenario_file: scenario_file.into(),
            overrides: Overrides::default(),
            controller: controller.to_string(),
            source: ControllerSource::Builtin,
            plant_cmd: None,
            mode,
            out: None,
            overwrite: false,
            run_id: None,
            faults: Vec::new(),
            knobs: Knobs::default(),
            inject_delay: None,
            lockstep_latency: None,
            monitor: true,
            echo: false,
            startup_timeout: Duration::from_secs(15),
            two_host: None,
            net_faults: Vec::new(),
            transport: Transport::Iceoryx2,
        }
    }

    /// The scenario with the command line's overrides applied, validated.
    pub fn scenario(&self) -> Result<Scenario> {
        load_scenario(&self.scenario_file, self.overrides)
    }

    /// Checks everything, prepares the output directory, runs, and post-processes the
    /// summary (plant counters when the monitor is missing, the fault report).
    pub fn run(&self) -> Result<Ran> {
        let scenario = self.scenario()?;
        self.check(&scenario)?;
        // Both hosts of a two-host run need the same id: by default the endpoint's port's.
        let shared_id = self
            .two_host
            .as_ref()
            .and_then(crate::two_host::default_run_id);
        let run_id = self
            .run_id
            .clone()
            .or_else(|| shared_id.clone())
            .unwrap_or_else(run_dir::new_run_id);
        ipc_types::services::validate_run_id(&run_id).map_err(anyhow::Error::msg)?;
        let reuse = if self.overwrite {
            run_dir::Reuse::Overwrite
        } else {
            run_dir::Reuse::Refuse
        };
        let out = run_dir::prepare_out_dir(
            &self
                .out
                .clone()
                .unwrap_or_else(|| match (&self.run_id, &shared_id) {
                    (None, Some(id)) => {
                        PathBuf::from("runs").join(format!("{id}-{}", run_dir::new_run_id()))
                    }
                    _ => PathBuf::from("runs").join(&run_id),
                }),
            reuse,
        )?;
        let scenario_file = out.join("scenario.toml");
        {
            use std::io::Write;
            let text = toml::to_string(&scenario)?;
            runtime::out_file::create_new(&scenario_file)
                .and_then(|mut f| f.write_all(text.as_bytes()))
                .with_context(|| format!("cannot write {}", scenario_file.display()))?;
        }

        let mode = match self.mode {
            RunMode::Offline => {
                let safe_stop = self.run_in_process(&scenario, &out)?;
                return Ok(Ran {
                    out,
                    run_id: "offline".to_string(),
                    safe_stop,
                });
            }
            RunMode::Lockstep => Mode::Lockstep,
            RunMode::Realtime => Mode::Realtime,
        };
        let plan = self.plan(&scenario, mode, &run_id, &out, &scenario_file)?;
        let outcome = supervisor::run(&plan)?;
        supervisor::write_processes(&out, &outcome)?;
        if let Some(spec) = &self.two_host
            && spec.role == Role::Controller
        {
            // The summary is the plant's host's; this host has the bridge's report.
            return Ok(Ran {
                out,
                run_id,
                safe_stop: None,
            });
        }
        if self.monitor && summary_needs_recordings(&out) {
            // A monitor was killed (or restarted): only the recordings cover the run.
            match monitor::report::write_report(&out) {
                Ok(report) => report.notes.iter().for_each(|n| eprintln!("hil: {n}")),
                Err(e) => eprintln!("hil: no summary from the recordings: {e}"),
            }
        }
        crate::two_host::merge_network_share(&out)?;
        if !out.join("summary.json").exists() {
            // No monitor (or it was killed): the plant's own counters still give the timing.
            summary_from_plant(&scenario, &self.controller, mode, &out)?;
        }
        if !(plan.faults.is_empty() && self.net_faults.is_empty()) {
            self.report_faults(&scenario, &outcome, &out)?;
        }
        let safe_stop = PlantTiming::read(&out).ok().and_then(|p| p.safe_stop());
        Ok(Ran {
            out,
            run_id,
            safe_stop,
        })
    }
}
