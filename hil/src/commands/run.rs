//! `hil run`: one experiment. The default (no options) is the two-link SMDOB experiment
//! in real time at 1 kHz across the three processes.

use anyhow::{Context, Result, bail};
use clap::{Args, ValueEnum};
use hil::faults::Fault;
use hil::supervisor::{self, Plan};
use hil::{fault_report, offline, runs};
use ipc_types::cli::Mode;
use monitor::Summary;
use scenario::Scenario;
use std::path::{Path, PathBuf};
use std::time::Duration;

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum RunMode {
    /// Three processes, deterministic, as fast as the IPC allows.
    Lockstep,
    /// Three processes, paced by the clock, a deadline on every cycle.
    Realtime,
    /// One process, no IPC: the reference the lockstep run must match bit for bit.
    Offline,
}

#[derive(Debug, Args)]
pub struct RunCommand {
    /// Scenario file.
    #[arg(long, default_value = "scenarios/two_link.toml")]
    pub scenario: PathBuf,
    /// Controller: pd, smdob, smdob-implicit, leso, sto, ndob.
    #[arg(long, default_value = "smdob")]
    pub controller: String,
    #[arg(long, value_enum, default_value = "realtime")]
    pub mode: RunMode,
    /// Override the scenario's control rate (Hz).
    #[arg(long)]
    pub rate: Option<f64>,
    /// Override the scenario's duration (s).
    #[arg(long)]
    pub duration: Option<f64>,
    /// Output directory (default: runs/<run-id>/).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Run id: the namespace of the run's shared-memory services (default: date-time-pid).
    #[arg(long)]
    pub run_id: Option<String>,
    /// Fault to inject (repeatable): kill:PROC@T, stop:PROC@T:DUR, restart:PROC@T.
    #[arg(long = "fault")]
    pub faults: Vec<String>,
    /// Wait strategy of plant and controller: hybrid, event or spin.
    #[arg(long, default_value = "hybrid")]
    pub wait: String,
    /// Pin the plant to this CPU.
    #[arg(long)]
    pub plant_cpu: Option<usize>,
    /// Pin the controller to this CPU.
    #[arg(long)]
    pub controller_cpu: Option<usize>,
    /// Run plant (at this priority) and controller (one below) with SCHED_FIFO.
    #[arg(long)]
    pub fifo: Option<i32>,
    /// mlockall in plant and controller.
    #[arg(long)]
    pub mlockall: bool,
    /// Real time: do not pin plant and controller (default: plant on CPU 0, controller on CPU 1).
    #[arg(long)]
    pub no_pin: bool,
    /// Real time: run plant and controller with normal scheduling (default: SCHED_FIFO).
    #[arg(long)]
    pub no_fifo: bool,
    /// Do not hold the PM QoS wake-up latency request (`/dev/cpu_dma_latency` = 0) that
    /// plant and controller hold by default in realtime mode.
    #[arg(long)]
    pub no_pm_qos: bool,
    /// Delay every controller answer: fixed:DUR or uniform:MIN..MAX (e.g. uniform:50us..300us).
    #[arg(long)]
    pub inject_delay: Option<String>,
    /// Run without the monitor (no recording, summary from the plant's counters only).
    #[arg(long)]
    pub no_monitor: bool,
    /// Print only the result paths, not the children's messages.
    #[arg(long)]
    pub quiet: bool,
    /// Seconds to wait for each process to come up.
    #[arg(long, default_value_t = 15.0)]
    pub startup_timeout: f64,
}

/// SCHED_FIFO priority of the plant in real time (the controller runs one below): above
/// the kernel's threaded interrupt handlers' default 50, below its watchdogs at 99.
pub const DEFAULT_FIFO_PRIORITY: i32 = 80;

/// Loads a scenario and applies `--rate`/`--duration`, validating the result.
pub fn load_scenario(path: &Path, rate: Option<f64>, duration: Option<f64>) -> Result<Scenario> {
    let mut scenario = Scenario::load(path)?;
    if let Some(rate) = rate {
        scenario.run.rate_hz = rate;
    }
    if let Some(duration) = duration {
        scenario.run.duration_s = duration;
    }
    scenario
        .validate()
        .map_err(|e| anyhow::anyhow!("{e} (after --rate/--duration)"))?;
    Ok(scenario)
}

/// The directory of this executable, where the three process binaries are built too.
pub fn bin_dir() -> Result<PathBuf> {
    let exe = std::env::current_exe().context("cannot locate the hil executable")?;
    Ok(exe
        .parent()
        .context("executable has no directory")?
        .to_path_buf())
}

impl RunCommand {
    pub fn execute(self) -> Result<()> {
        let (out, run_id) = self.run()?;
        report(&out, &run_id)
    }

    /// Runs the experiment; returns its output directory and run id.
    pub fn run(&self) -> Result<(PathBuf, String)> {
        let scenario = load_scenario(&self.scenario, self.rate, self.duration)?;
        controller::Controller::from_scenario(&scenario, &self.controller)?;
        for warning in controller::warnings(&scenario, &self.controller) {
            eprintln!("hil: {warning}");
        }
        let wait: ipc_types::wait::WaitStrategy = self.wait.parse().map_err(anyhow::Error::msg)?;
        // Parsed here rather than by clap so a bad spec is one line, like every other error.
        let faults: Vec<Fault> = self
            .faults
            .iter()
            .map(|f| f.parse())
            .collect::<Result<_, String>>()
            .map_err(anyhow::Error::msg)?;
        for fault in &faults {
            fault
                .check_within(scenario.run.duration_s)
                .map_err(anyhow::Error::msg)?;
        }
        if !faults.is_empty() && self.mode != RunMode::Realtime {
            bail!("faults can only be injected in realtime mode");
        }
        let run_id = self.run_id.clone().unwrap_or_else(runs::new_run_id);
        ipc_types::services::validate_run_id(&run_id).map_err(anyhow::Error::msg)?;
        let out = runs::prepare_out_dir(
            &self
                .out
                .clone()
                .unwrap_or_else(|| PathBuf::from("runs").join(&run_id)),
        )?;
        let scenario_file = out.join("scenario.toml");
        std::fs::write(&scenario_file, toml::to_string(&scenario)?)
            .with_context(|| format!("cannot write {}", scenario_file.display()))?;
        runs::set_owner_only(&scenario_file)?;

        let mode = match self.mode {
            RunMode::Offline => {
                self.run_offline(&scenario, &out)?;
                return Ok((out, "offline".to_string()));
            }
            RunMode::Lockstep => Mode::Lockstep,
            RunMode::Realtime => Mode::Realtime,
        };
        let mut plant_args = vec!["--wait".to_string(), wait.to_string()];
        let mut controller_args = vec![
            "--wait".to_string(),
            wait.to_string(),
            "--controller".into(),
            self.controller.clone(),
        ];
        if !self.no_monitor {
            plant_args.push("--expect-monitor".into());
        }
        // Real time defaults: plant on CPU 0, controller on CPU 1, both SCHED_FIFO, so the
        // monitor and anything else on the machine cannot preempt the loop.
        let realtime = mode == Mode::Realtime;
        let two_cpus = ipc_types::realtime::online_cpus() >= 2;
        let (plant_cpu, controller_cpu) = match (
            realtime && two_cpus && !self.no_pin,
            self.plant_cpu,
            self.controller_cpu,
        ) {
            (true, p, c) => (p.or(Some(0)), c.or(Some(1))),
            (false, p, c) => (p, c),
        };
        let fifo = if realtime && !self.no_fifo {
            self.fifo.or(Some(DEFAULT_FIFO_PRIORITY))
        } else {
            self.fifo
        };
        if let Some(cpu) = plant_cpu {
            plant_args.extend(["--cpu".into(), cpu.to_string()]);
        }
        if let Some(cpu) = controller_cpu {
            controller_args.extend(["--cpu".into(), cpu.to_string()]);
        }
        if let Some(priority) = fifo {
            plant_args.extend(["--fifo".into(), priority.to_string()]);
            controller_args.extend(["--fifo".into(), (priority - 1).max(1).to_string()]);
        }
        if mode == Mode::Realtime && !self.no_pm_qos {
            for args in [&mut plant_args, &mut controller_args] {
                args.extend(["--cpu-dma-latency".into(), "0".into()]);
            }
        }
        if self.mlockall {
            plant_args.push("--mlockall".into());
            controller_args.push("--mlockall".into());
        }
        if let Some(delay) = &self.inject_delay {
            controller_args.extend(["--inject-delay".into(), delay.clone()]);
        }
        let plan = Plan {
            bin_dir: bin_dir()?,
            run_id: run_id.clone(),
            out_dir: out.clone(),
            scenario_file,
            mode,
            monitor: !self.no_monitor,
            plant_args,
            controller_args,
            monitor_args: vec!["--controller".into(), self.controller.clone()],
            faults,
            startup_timeout: Duration::from_secs_f64(self.startup_timeout),
            rate_hz: scenario.run.rate_hz,
            echo: !self.quiet,
        };
        let outcome = supervisor::run(&plan)?;
        write_processes(&out, &outcome)?;
        if !out.join("summary.json").exists() {
            // No monitor (or it was killed): the plant's own counters still give the timing.
            summary_from_plant(&scenario, &self.controller, mode, &out)?;
        }
        if !plan.faults.is_empty() {
            self.report_faults(&scenario, &outcome, &out)?;
        }
        Ok((out, run_id))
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
        let restarted = outcome
            .injected
            .iter()
            .any(|f| f.fault.action == hil::faults::Action::Restart);
        let tracking = if restarted {
            let from = 0.75 * scenario.run.duration_s;
            let reference = offline::run(scenario, &self.controller, true)?;
            fault_report::recorded_rms_e1_from(out, scenario.dof(), from).map(|after| {
                (
                    after,
                    fault_report::rms_e1_from(&reference.records, scenario.dof(), from),
                )
            })
        } else {
            None
        };
        let group = fault_report::build(
            &outcome.injected,
            &events,
            |ns| (ns.saturating_sub(t0) as f64 * 1e-9 * rate) as u64,
            tracking,
        );
        fault_report::merge_into_summary(out, group)
    }

    fn run_offline(&self, scenario: &Scenario, out: &Path) -> Result<()> {
        let run = offline::run(scenario, &self.controller, true)?;
        let mut summary = Summary::new(scenario, &self.controller, "offline", run.metrics);
        summary.recording.samples = run.records.len() as u64;
        summary.write_json(out.join("summary.json"))?;
        let title = format!("{} / {} (offline)", scenario.name, self.controller);
        monitor::plot_tracking(&run.records, &out.join("tracking.png"), &title)?;
        monitor::plot_effort(&run.records, &out.join("effort.png"), &title)?;
        eprintln!(
            "hil: offline run: {} cycles in {:.3} s ({:.0} cycles/s)",
            run.records.len(),
            run.loop_seconds,
            run.records.len() as f64 / run.loop_seconds
        );
        Ok(())
    }
}

fn write_processes(out: &Path, outcome: &supervisor::Outcome) -> Result<()> {
    let started: Vec<_> = outcome
        .started
        .iter()
        .map(|(p, pid)| serde_json::json!({"process": p.as_str(), "pid": pid}))
        .collect();
    let exits: Vec<_> = outcome
        .exits
        .iter()
        .map(|(p, pid, how)| serde_json::json!({"process": p.as_str(), "pid": pid, "end": how}))
        .collect();
    let text = serde_json::to_string_pretty(
        &serde_json::json!({"started": started, "exits": exits, "faults": outcome.injected}),
    )?;
    std::fs::write(out.join("processes.json"), text + "\n")?;
    Ok(())
}

/// A summary from `plant_timing.json` alone, for runs whose monitor did not finish.
fn summary_from_plant(scenario: &Scenario, controller: &str, mode: Mode, out: &Path) -> Result<()> {
    let Ok(text) = std::fs::read_to_string(out.join("plant_timing.json")) else {
        return Ok(());
    };
    let plant: serde_json::Value = serde_json::from_str(&text)?;
    let counters: ipc_types::timing::TimingCounters =
        serde_json::from_value(plant["counters"].clone())?;
    let metrics =
        monitor::MetricsAccumulator::new(scenario.dof(), scenario.run.duration_s).finish();
    let mut summary = Summary::new(scenario, controller, mode.as_str(), metrics);
    summary.cycles = plant["cycles"].as_u64().unwrap_or(0);
    summary.timing = monitor::Timing::from_counters(&counters);
    summary.write_json(out.join("summary.json"))?;
    Ok(())
}

/// Prints the headline numbers and where the results are.
fn report(out: &Path, run_id: &str) -> Result<()> {
    let path = out.join("summary.json");
    let summary = match Summary::read_json(&path) {
        Ok(s) => s,
        Err(_) => {
            println!(
                "run {run_id}: no summary was written (no monitor?); results in {}",
                out.display()
            );
            return Ok(());
        }
    };
    let fmt = |v: &[f64]| {
        v.iter()
            .map(|x| format!("{x:.3e}"))
            .collect::<Vec<_>>()
            .join(", ")
    };
    println!(
        "run {run_id}: {} / {} / {} at {} Hz for {} s: {} cycles, {} recorded, {} lost",
        summary.scenario,
        summary.controller,
        summary.mode,
        summary.rate_hz,
        summary.duration_s,
        summary.cycles,
        summary.recording.samples,
        summary.recording.lost
    );
    println!(
        "  rms e1 second half     [{}] rad",
        fmt(&summary.tracking.rms_e1_second_half)
    );
    println!(
        "  rms dtilde second half [{}]",
        fmt(&summary.estimation.rms_dtilde_second_half)
    );
    if let Some(l) = &summary.timing.latency_us {
        println!(
            "  latency us p50 {:.1}  p99 {:.1}  p99.9 {:.1}  max {:.1}   deadline misses {}",
            l.p50,
            l.p99,
            l.p999,
            l.max,
            summary.timing.deadline_misses.unwrap_or(0)
        );
    }
    println!("results: {}", out.display());
    Ok(())
}
