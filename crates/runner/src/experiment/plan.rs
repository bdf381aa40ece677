//! Each process's command line for one experiment: its real-time knobs resolved to
//! CPUs and priorities, the controller chosen by its source.

use super::{ControllerSource, DEFAULT_FIFO_PRIORITY, Experiment};
use crate::external;
use crate::supervisor::{ControllerPlan, Plan, PlantCommand};
use anyhow::{Context, Result};
use runtime::cli::{ControllerArgs, LoopArgs, Mode, MonitorArgs, OnPlantLoss, PlantArgs, RunArgs};
use runtime::deploy::Transport;
use runtime::two_host::Role;
use runtime::wait::WaitStrategy;
use scenario::Scenario;
use std::path::{Path, PathBuf};

impl Experiment {
    /// Each process's command line.
    pub(super) fn plan(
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
            transport: self.transport,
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
            ControllerSource::Builtin if self.transport == Transport::Local => {
                ControllerPlan::InPlant
            }
            ControllerSource::Builtin => ControllerPlan::Builtin(controller),
            ControllerSource::Command(command) => ControllerPlan::Command {
                argv: external::split_command(command, "the controller command")
                    .map_err(anyhow::Error::msg)?,
                env: env(),
                realtime: controller.looping.realtime_request(),
            },
            ControllerSource::ByHand => ControllerPlan::ByHand {
                env: env(),
                timeout: self.startup_timeout,
            },
        };
        let plant = PlantArgs {
            run: run.clone(),
            looping: looping(k.plant_cpu, 0, fifo),
            expect_monitor: self.monitor,
            lockstep_timeout: 5.0,
            tick_spin_us: 60,
            torque_spin_us: 50,
            latency: self.lockstep_latency,
            controller: (self.transport == Transport::Local).then(|| self.controller.clone()),
        };
        let plant_cmd = match &self.plant_cmd {
            Some(command) => Some(PlantCommand {
                argv: external::split_command(command, "--plant-cmd")
                    .map_err(anyhow::Error::msg)?,
                env: external::plant_environment(&plant, &bin_dir.join("hil")),
            }),
            None => None,
        };
        Ok(Plan {
            bin_dir,
            run_id: run_id.to_string(),
            out_dir: out.to_path_buf(),
            plant,
            plant_cmd,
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
}

/// The directory of this executable, where the three process binaries are built too.
pub fn bin_dir() -> Result<PathBuf> {
    let exe = std::env::current_exe().context("cannot locate the hil executable")?;
    Ok(exe
        .parent()
        .context("executable has no directory")?
        .to_path_buf())
}
