//! The summary of a run whose live monitor could not write a whole one: rebuilt from
//! the recordings, or from the plant's own counters when there is no recording.

use anyhow::Result;
use monitor::Summary;
use runtime::cli::Mode;
use runtime::reports::PlantTiming;
use scenario::Scenario;
use std::path::Path;

/// Whether the live monitor's summary misses part of the run: there is none (the
/// monitor was killed), several monitors recorded a segment each, or some cycles were
/// not recorded (the summary from the recordings lists which).
pub(crate) fn summary_needs_recordings(out: &Path) -> bool {
    if !out.join(monitor::recording::segment_file(0)).exists() {
        return false;
    }
    match Summary::read_json(out.join("summary.json")) {
        Err(_) => true,
        Ok(s) => {
            s.recording.unrecorded > 0 || out.join(monitor::recording::segment_file(1)).exists()
        }
    }
}

/// A summary from `plant_timing.json` alone, for runs without a monitor or recording.
pub(crate) fn summary_from_plant(
    scenario: &Scenario,
    controller: &str,
    mode: Mode,
    out: &Path,
) -> Result<()> {
    let Ok(plant) = PlantTiming::read(out) else {
        return Ok(());
    };
    let metrics =
        monitor::MetricsAccumulator::new(scenario.dof(), scenario.run.duration_s).finish();
    let mut summary = Summary::new(scenario, controller, mode.as_str(), metrics);
    summary.cycles = plant.cycles;
    summary.timing = Some(monitor::Timing::from_plant(&plant));
    summary.safe_stop_at_end = plant.safe_stop();
    summary.write_json(out.join("summary.json"))?;
    Ok(())
}
