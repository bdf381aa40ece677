//! The fault report of a faulted run, merged into its summary: when each fault was
//! injected, what the processes did, and whether tracking re-converged.

use super::{ControllerSource, Experiment};
use crate::faults::Action;
use crate::{external, fault_report, inprocess, supervisor};
use anyhow::Result;
use monitor::RecordsKept;
use scenario::Scenario;
use std::path::Path;

impl Experiment {
    pub(super) fn report_faults(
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
            let reference = inprocess::run(scenario, name, RecordsKept::All)?;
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
}
