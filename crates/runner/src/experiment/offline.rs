//! The offline mode: the whole run in this process, its summary and figures written
//! like the monitor's.

use super::Experiment;
use crate::inprocess;
use anyhow::Result;
use monitor::{RecordsKept, Summary};
use runtime::reports::SafeStop;
use scenario::Scenario;
use std::path::Path;

impl Experiment {
    pub(super) fn run_in_process(
        &self,
        scenario: &Scenario,
        out: &Path,
    ) -> Result<Option<SafeStop>> {
        let latency = self.lockstep_latency.unwrap_or_default().0;
        let run =
            inprocess::run_with(scenario, &self.controller, RecordsKept::ForFigures, latency)?;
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
