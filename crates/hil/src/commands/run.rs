//! `hil run`: one experiment. The default (no options) is the two-link SMDOB experiment
//! in real time at 1 kHz across the three processes.

use anyhow::Result;
use clap::{Args, ValueEnum};
use monitor::Summary;
use runner::experiment::{
    BY_HAND_TIMEOUT, ControllerSource, Experiment, Knobs, RunMode, TwoHostSpec,
};
use runner::faults::Fault;
use runner::netfaults::NetFault;
use runtime::cli::ExitWith;
use runtime::two_host::Role;
use std::path::{Path, PathBuf};
use std::time::Duration;

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum ModeArg {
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
    /// Controller (see `hil controllers`; default smdob); `external` waits for one started
    /// by hand. With --controller-cmd: the name in the summary (default: the script's name).
    #[arg(long)]
    pub controller: Option<String>,
    /// Run this command in place of the built-in controller, e.g. "python3
    /// examples/python/smdob.py" (words split like a shell's, no shell); the run's
    /// parameters are in its environment (docs/CONTRACT.md).
    #[arg(long)]
    pub controller_cmd: Option<String>,
    /// Run this command in place of the built-in plant, e.g. a robot's driver on the
    /// client library's `hil_plant_run` (words split like a shell's, no shell); the
    /// run's parameters are in its environment (docs/CONTRACT.md).
    #[arg(long)]
    pub plant_cmd: Option<String>,
    #[arg(long, value_enum, default_value = "realtime")]
    pub mode: ModeArg,
    /// Override the scenario's control rate (Hz).
    #[arg(long)]
    pub rate: Option<f64>,
    /// Override the scenario's duration (s).
    #[arg(long)]
    pub duration: Option<f64>,
    /// Override the scenario's `plant.safety.hold_misses`: how many consecutive missed
    /// deadlines the plant holds the last torque before it brakes.
    #[arg(long)]
    pub hold_misses: Option<u32>,
    /// Output directory (default: runs/<run-id>/); must be new or empty.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Replace the earlier run in a non-empty --out (its files only; nothing else).
    #[arg(long)]
    pub overwrite: bool,
    /// Run id: the namespace of the run's shared-memory services (default: date-time-pid).
    #[arg(long)]
    pub run_id: Option<String>,
    /// Fault to inject (repeatable): kill:PROC@T, stop:PROC@T:DUR, restart:PROC@T; on the
    /// plant's host of a two-host run also partition@T:DUR, netdelay@T:DUR:DELAY, netloss@T:DUR:PCT.
    #[arg(long = "fault")]
    pub faults: Vec<String>,
    /// What carries state and torque between plant and controller: iceoryx2 (shared
    /// memory), uds (a Unix socket between the two processes) or local (the plant calls
    /// the controller in place, one process). Monitoring streams stay on iceoryx2.
    #[arg(long, default_value = "iceoryx2")]
    pub transport: String,
    /// Wait strategy of plant and controller: hybrid, event or spin.
    #[arg(long, default_value = "hybrid")]
    pub wait: String,
    /// The hybrid wait's early wake-up and the plant's tick spin: adaptive (below their
    /// defaults of 100 us and 60 us, learned from this host's wake-ups) or fixed.
    #[arg(long, value_enum, default_value = "adaptive")]
    pub margin: runtime::margin::MarginMode,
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
    /// Lockstep and offline: every torque acts this far into its period, e.g. `300us` (a
    /// deterministic latency model; default: the whole period).
    #[arg(long)]
    pub latency: Option<String>,
    /// Run without the monitor (no recording, summary from the plant's counters only).
    #[arg(long)]
    pub no_monitor: bool,
    /// Print only the result paths, not the children's messages.
    #[arg(long)]
    pub quiet: bool,
    /// Seconds to wait for each process to come up (default 15; 600 for a controller
    /// started by hand).
    #[arg(long)]
    pub startup_timeout: Option<f64>,
    /// Two hosts: this host's side, `plant` (plant, monitor, bridge) or `controller`
    /// (controller, bridge). Both hosts run the same scenario and --run-id.
    #[arg(long, value_enum)]
    pub role: Option<Role>,
    #[command(flatten)]
    pub link: runtime::two_host::LinkArgs,
    /// Two hosts: the interface a netdelay fault delays (default: the listen address's).
    #[arg(long)]
    pub net_dev: Option<String>,
}

impl RunCommand {
    /// The experiment this command line asks for. Faults, wait and delay are parsed here
    /// rather than by clap so that a mistake is one line, like every other error.
    pub fn experiment(&self) -> Result<Experiment> {
        let mode = match self.mode {
            ModeArg::Lockstep => RunMode::Lockstep,
            ModeArg::Realtime => RunMode::Realtime,
            ModeArg::Offline => RunMode::Offline,
        };
        let (source, controller) = match (&self.controller_cmd, self.controller.as_deref()) {
            (Some(_), Some("external")) => anyhow::bail!(
                "--controller external waits for a controller started by hand and \
                 --controller-cmd starts one: give one of them"
            ),
            (Some(command), name) => {
                let words = runner::external::split_command(command, "the controller command")
                    .map_err(anyhow::Error::msg)?;
                let name = name.map_or_else(|| runner::external::label(&words), str::to_string);
                (ControllerSource::Command(command.clone()), name)
            }
            (None, Some("external")) => (ControllerSource::ByHand, "external".to_string()),
            (None, name) => (
                ControllerSource::Builtin,
                name.unwrap_or("smdob").to_string(),
            ),
        };
        let mut e = Experiment::new(&self.scenario, &controller, mode);
        e.source = source;
        if let Some(command) = &self.plant_cmd {
            // One line for an empty or unbalanced command, before anything starts.
            runner::external::split_command(command, "--plant-cmd").map_err(anyhow::Error::msg)?;
            e.plant_cmd = Some(command.clone());
        }
        e.overrides = runner::experiment::Overrides {
            rate: self.rate,
            duration: self.duration,
            hold_misses: self.hold_misses,
        };
        e.out = self.out.clone();
        e.transport = <runtime::deploy::Transport as ValueEnum>::from_str(&self.transport, false)
            .map_err(|_| {
            anyhow::anyhow!(
                "--transport {}: must be iceoryx2, uds or local",
                self.transport
            )
        })?;
        e.overwrite = self.overwrite;
        e.run_id = self.run_id.clone();
        e.faults = self
            .faults
            .iter()
            .filter(|f| !NetFault::is_network(f))
            .map(|f| f.parse::<Fault>())
            .collect::<Result<_, String>>()
            .map_err(anyhow::Error::msg)?;
        e.net_faults = self
            .faults
            .iter()
            .filter(|f| NetFault::is_network(f))
            .map(|f| f.parse::<NetFault>())
            .collect::<Result<_, String>>()
            .map_err(anyhow::Error::msg)?;
        if self.role.is_none() && (self.link.listen.is_some() || self.link.connect.is_some()) {
            anyhow::bail!(
                "--listen and --connect are for two-host runs: add --role plant or --role controller"
            );
        }
        e.two_host = self.role.map(|role| TwoHostSpec {
            role,
            link: self.link.clone(),
            net_dev: self.net_dev.clone(),
        });
        e.knobs = Knobs {
            wait: self.wait.parse().map_err(anyhow::Error::msg)?,
            margin: self.margin,
            plant_cpu: self.plant_cpu,
            controller_cpu: self.controller_cpu,
            fifo: self.fifo,
            mlockall: self.mlockall,
            pin: !self.no_pin,
            fifo_by_default: !self.no_fifo,
            pm_qos: !self.no_pm_qos,
        };
        e.inject_delay = self
            .inject_delay
            .as_deref()
            .map(str::parse)
            .transpose()
            .map_err(anyhow::Error::msg)?;
        e.lockstep_latency = self
            .latency
            .as_deref()
            .map(str::parse)
            .transpose()
            .map_err(|e: String| anyhow::anyhow!("--latency: {e}"))?;
        e.monitor = !self.no_monitor;
        e.echo = !self.quiet;
        e.startup_timeout = match self.startup_timeout {
            Some(s) if s.is_finite() && s > 0.0 => Duration::from_secs_f64(s),
            Some(s) => anyhow::bail!("--startup-timeout {s}: must be a positive number of seconds"),
            None if e.source == ControllerSource::ByHand => BY_HAND_TIMEOUT,
            None => Duration::from_secs(15),
        };
        Ok(e)
    }

    pub fn execute(self) -> Result<()> {
        let ran = self.experiment()?.run()?;
        if self.role == Some(Role::Controller) {
            println!(
                "run {}: the controller's side is done; the summary is on the plant's host (this host: {})",
                ran.run_id,
                ran.out.display()
            );
            return Ok(());
        }
        report(&ran.out, &ran.run_id)?;
        match ran.safe_stop {
            // The last line says so, and the exit status is not 0.
            Some(stop) => Err(ExitWith {
                code: ExitWith::SAFE_STOP,
                message: format!(
                    "run {} ended in a safe stop at cycle {}: {}",
                    ran.run_id, stop.cycle, stop.reason
                ),
            }
            .into()),
            None => Ok(()),
        }
    }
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
    if let Some(timing) = &summary.timing
        && let Some(l) = &timing.latency_us
    {
        println!(
            "  latency us p50 {:.1}  p99 {:.1}  p99.9 {:.1}  max {:.1}   deadline misses {}",
            l.p50, l.p99, l.p999, l.max, timing.deadline_misses
        );
    }
    if let Some(n) = &summary.network {
        println!(
            "  network (bridge to bridge, both ways) us p50 {:.1}  p99 {:.1}  p99.9 {:.1}{}",
            n.network_us.p50,
            n.network_us.p99,
            n.network_us.p999,
            n.share_of_latency_p50.map_or(String::new(), |s| format!(
                "   {:.0}% of the latency at p50",
                100.0 * s
            ))
        );
    }
    let r = &summary.recording;
    if r.unrecorded > 0 || r.writer_error.is_some() {
        // A run that did not record all of itself does not end on a clean line.
        println!(
            "results: {} (recording incomplete: {} of {} cycles recorded, {} not recorded{})",
            out.display(),
            r.samples,
            r.expected,
            r.unrecorded,
            r.writer_error
                .as_ref()
                .map_or(String::new(), |e| format!(": {e}"))
        );
    } else {
        println!("results: {}", out.display());
    }
    Ok(())
}
