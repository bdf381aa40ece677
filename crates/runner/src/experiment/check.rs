//! What is refused before anything starts: an experiment that cannot run as asked.

use super::{ControllerSource, Experiment, RunMode};
use crate::external;
use anyhow::{Context, Result, bail};
use scenario::Scenario;

impl Experiment {
    /// Checks the controller, the faults and the mode against each other and the
    /// scenario, and prints the scenario's and the controller's warnings.
    pub(super) fn check(&self, scenario: &Scenario) -> Result<()> {
        self.check_source()?;
        self.check_plant_cmd()?;
        let mut warnings = scenario.warnings();
        if self.source == ControllerSource::Builtin {
            // The controller's gains are checked here, not at load: name the file.
            controller::Controller::from_scenario(scenario, &self.controller)
                .with_context(|| self.scenario_file.display().to_string())?;
            warnings.extend(controller::warnings(scenario, &self.controller));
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
        crate::transport_check::check(self)?;
        if self.lockstep_latency.is_some() && self.mode == RunMode::Realtime {
            bail!(
                "--latency is the lockstep latency model; in real time the latency is measured \
                 (use --inject-delay to lengthen it)"
            );
        }
        Ok(())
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
                let argv = external::split_command(command, "the controller command")
                    .map_err(anyhow::Error::msg)?;
                external::find_program(&argv[0], "controller command")
                    .map_err(anyhow::Error::msg)?;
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

    /// A plant command must name a program and needs the processes on one host over
    /// iceoryx2: `offline` and `local` run the built-in plant in one process, and a
    /// two-host run's plant is the built-in one.
    fn check_plant_cmd(&self) -> Result<()> {
        let Some(command) = &self.plant_cmd else {
            return Ok(());
        };
        let what = "--plant-cmd";
        if self.mode == RunMode::Offline {
            bail!(
                "{what}: --mode offline runs the built-in plant in one process; a plant \
                 command needs --mode lockstep or realtime"
            );
        }
        if self.transport != runtime::deploy::Transport::Iceoryx2 {
            bail!(
                "{what}: --transport {}: a plant command carries its loop over iceoryx2",
                self.transport
            );
        }
        if self.two_host.is_some() {
            bail!("{what}: a two-host run's plant is the built-in one (no --role)");
        }
        let argv = external::split_command(command, what).map_err(anyhow::Error::msg)?;
        external::find_program(&argv[0], what).map_err(anyhow::Error::msg)?;
        Ok(())
    }
}
