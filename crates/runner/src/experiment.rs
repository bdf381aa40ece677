//! One experiment as a user asks for it, validated before anything starts, then carried
//! out: across the three processes (lockstep or real time) or in one process. `hil run`
//! builds one from its command line; the benchmark and the soak build them directly.

use crate::fallback_summary::{summary_from_plant, summary_needs_recordings};
use crate::faults::{Action, Fault};
use crate::netfaults::NetFault;
pub use crate::overrides::{Overrides, load_scenario};
use crate::supervisor::{self, ControllerPlan, Plan};
use crate::{external, fault_report, inprocess, run_dir};
use anyhow::{Context, Result, bail};
use monitor::{Keep, Summary};
use runtime::cli::{ControllerArgs, LoopArgs, Mode, MonitorArgs, OnPlantLoss, PlantArgs, RunArgs};
use runtime::delay::{DelaySpec, Nanos};
use runtime::margin::MarginMode;
use runtime::reports::{PlantTiming, SafeStop};
use runtime::two_host::Role;
use runtime::wait::WaitStrategy;
use scenario::Scenario;
use std::path::{Path, PathBuf};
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
}

/// `--role plant --listen tcp/ADDR:PORT` or `--role controller --connect tcp/ADDR:PORT`.
#[derive(Debug, Clone, PartialEq)]
pub struct TwoHostSpec {
    pub role: Role,
    pub listen: Option<String>,
    pub connect: Option<String>,
    /// Seconds to wait for the other host's side at start-up.
    pub peer_timeout: f64,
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
        self.check_source()?;
        let mut warnings = scenario.warnings();
        if self.source == ControllerSource::Builtin {
            // The controller's gains are checked here, not at load: name the file.
            controller::Controller::from_scenario(&scenario, &self.controller)
                .with_context(|| self.scenario_file.display().to_string())?;
            warnings.extend(controller::warnings(&scenario, &self.controller));
        }
        for warning in warnings {
            eprintln!("hil: {warning}");
        }
        for fault in &self.faults {
            fault
                .check_within(scenario.run.duration_s)
                .map_err(anyhow::Error::msg)?;
        }
        if !(self.faults.is_empty() && self.net_faults.is_empty()) && self.mode != RunMode::Realtime
        {
            bail!("faults can only be injected in realtime mode");
        }
        for fault in &self.net_faults {
            fault
                .check_within(scenario.run.duration_s)
                .map_err(anyhow::Error::msg)?;
        }
        crate::two_host::check_spec(self)?;
        if self.lockstep_latency.is_some() && self.mode == RunMode::Realtime {
            bail!(
                "--latency is the lockstep latency model; in real time the latency is measured \
                 (use --inject-delay to lengthen it)"
            );
        }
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

    /// An external controller is checked before anything starts: its command must name a
    /// program, it needs the processes (not `offline`), and one started by hand cannot
    /// be faulted (the supervisor neither owns nor can restart it).
    fn check_source(&self) -> Result<()> {
        if self.source != ControllerSource::Builtin && self.mode == RunMode::Offline {
            bail!(
                "--mode offline runs the built-in controller in one process; an external \
                 controller needs --mode lockstep or realtime"
            );
        }
        match &self.source {
            ControllerSource::Builtin => {}
            ControllerSource::Command(command) => {
                let argv = external::split_command(command).map_err(anyhow::Error::msg)?;
                external::find_program(&argv[0]).map_err(anyhow::Error::msg)?;
            }
            ControllerSource::ByHand => {
                if let Some(f) = self
                    .faults
                    .iter()
                    .find(|f| f.process == ipc_types::messages::Process::Controller)
                {
                    bail!(
                        "fault {}:controller: a controller started by hand is not the \
                         supervisor's to signal or restart (use --controller-cmd)",
                        f.action_name()
                    );
                }
            }
        }
        Ok(())
    }

    /// Each process's command line.
    fn plan(
        &self,
        scenario: &Scenario,
        mode: Mode,
        run_id: &str,
        out: &Path,
        scenario_file: &Path,
    ) -> Result<Plan> {
        let run = RunArgs {
            scenario: scenario_file.to_path_buf(),
            run_id: run_id.to_string(),
            mode,
            startup_timeout: 10.0,
            out: Some(out.to_path_buf()),
        };
        let k = &self.knobs;
        let realtime = mode == Mode::Realtime;
        let pin = realtime && k.pin && runtime::realtime::online_cpus() >= 2;
        let fifo = match (realtime && k.fifo_by_default, k.fifo) {
            (_, Some(p)) => Some(p),
            (true, None) => Some(DEFAULT_FIFO_PRIORITY),
            (false, None) => None,
        };
        if realtime
            && k.wait == WaitStrategy::Spin
            && let Some(priority) = fifo
            && let Some(note) = runtime::realtime::throttling_of_a_spinning_thread(priority)
        {
            runtime::say!("hil: warning: --wait spin: {note}");
        }
        let looping = |cpu: Option<usize>, default_cpu: usize, fifo: Option<i32>| LoopArgs {
            wait: k.wait,
            margin: k.margin,
            cpu: cpu.or(pin.then_some(default_cpu)),
            fifo,
            mlockall: k.mlockall,
            cpu_dma_latency: (realtime && k.pm_qos).then_some(0),
        };
        let two_host = crate::two_host::side(self, &run);
        // The controller's host has no monitor: the recording is the plant's host's.
        let monitor = self.monitor
            && two_host
                .as_ref()
                .is_none_or(|side| side.role == Role::Plant);
        let bin_dir = bin_dir()?;
        let controller = ControllerArgs {
            run: run.clone(),
            looping: looping(k.controller_cpu, 1, fifo.map(|p| (p - 1).max(1))),
            controller: self.controller.clone(),
            inject_delay: self.inject_delay,
            on_plant_loss: OnPlantLoss::Exit,
            plant_silence: 0.05,
            plant_timeout: 10.0,
            wake_early_us: 100,
            state_spin_us: 150,
        };
        let env = || external::environment(&controller, &bin_dir.join("hil"));
        let controller = match &self.source {
            ControllerSource::Builtin => ControllerPlan::Builtin(controller),
            ControllerSource::Command(command) => ControllerPlan::Command {
                argv: external::split_command(command).map_err(anyhow::Error::msg)?,
                env: env(),
                realtime: controller.looping.realtime_request(),
            },
            ControllerSource::ByHand => ControllerPlan::ByHand {
                env: env(),
                timeout: self.startup_timeout,
            },
        };
        Ok(Plan {
            bin_dir,
            run_id: run_id.to_string(),
            out_dir: out.to_path_buf(),
            plant: PlantArgs {
                run: run.clone(),
                looping: looping(k.plant_cpu, 0, fifo),
                expect_monitor: self.monitor,
                lockstep_timeout: 5.0,
                tick_spin_us: 60,
                torque_spin_us: 50,
                latency: self.lockstep_latency,
            },
            controller,
            monitor: monitor.then(|| MonitorArgs {
                run,
                controller: self.controller.clone(),
                plant_silence: 0.05,
                plant_timeout: 10.0,
                no_figures: false,
            }),
            faults: self.faults.clone(),
            startup_timeout: self.startup_timeout,
            rate_hz: scenario.run.rate_hz,
            echo: self.echo,
            two_host,
        })
    }

    fn report_faults(
        &self,
        scenario: &Scenario,
        outcome: &supervisor::Outcome,
        out: &Path,
    ) -> Result<()> {
        let events = fault_report::read_events(out);
        let t0 = outcome.t0_ns.unwrap_or(0);
        let rate = scenario.run.rate_hz;
        // Tracking must re-converge after a recovery: a restart, or the link's return.
        let restarted = outcome
            .injected
            .iter()
            .any(|f| f.fault.action == Action::Restart)
            || !outcome.injected_net.is_empty();
        // An external controller is judged against its built-in counterpart, if it has one.
        let reference_controller = match self.source {
            ControllerSource::Builtin => Some(self.controller.as_str()),
            _ => external::builtin_counterpart(&self.controller),
        };
        let tracking = if let (true, Some(name)) = (restarted, reference_controller) {
            let from = 0.75 * scenario.run.duration_s;
            let reference = inprocess::run(scenario, name, Keep::All)?;
            fault_report::recorded_rms_e1_from(out, scenario.dof(), from).map(|after| {
                (
                    after,
                    fault_report::rms_e1_from(&reference.records, scenario.dof(), from),
                )
            })
        } else {
            None
        };
        let cycle_of = |ns: u64| (ns.saturating_sub(t0) as f64 * 1e-9 * rate) as u64;
        let mut report = fault_report::build(&outcome.injected, &events, cycle_of, tracking);
        crate::netfaults::extend_report(&mut report, &outcome.injected_net, &events, cycle_of);
        fault_report::merge_into_summary(out, report)
    }

    fn run_in_process(&self, scenario: &Scenario, out: &Path) -> Result<Option<SafeStop>> {
        let latency = self.lockstep_latency.unwrap_or_default().0;
        let run = inprocess::run_with(scenario, &self.controller, Keep::ForFigures, latency)?;
        let mut summary = Summary::new(scenario, &self.controller, "offline", run.metrics);
        summary.recording.samples = run.cycles;
        // One thread: the answer carries its state's stamp, so there is no latency to
        // report, only the plant's counters and the loop's rate.
        summary.timing = Some(monitor::Timing {
            latency_us: None,
            ..monitor::Timing::from_plant(&run.plant)
        });
        summary.safe_stop_at_end = run.plant.safe_stop();
        summary.write_json(out.join("summary.json"))?;
        let title = format!("{} / {} (offline)", scenario.name, self.controller);
        monitor::plot_tracking(&run.records, &out.join("tracking.png"), &title)?;
        monitor::plot_effort(&run.records, &out.join("effort.png"), &title)?;
        eprintln!(
            "hil: offline run: {} cycles in {:.3} s ({:.0} cycles/s)",
            run.cycles,
            run.loop_seconds,
            run.cycles as f64 / run.loop_seconds
        );
        Ok(summary.safe_stop_at_end)
    }
}

/// The directory of this executable, where the three process binaries are built too.
pub fn bin_dir() -> Result<PathBuf> {
    let exe = std::env::current_exe().context("cannot locate the hil executable")?;
    Ok(exe
        .parent()
        .context("executable has no directory")?
        .to_path_buf())
}
