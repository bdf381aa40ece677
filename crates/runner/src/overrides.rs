//! What `hil run`'s command line changes in a scenario file, applied before the
//! scenario is validated.

use anyhow::Result;
use scenario::Scenario;
use std::path::Path;

/// What `hil run`'s command line changes in the scenario file.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Overrides {
    /// `--rate`: `run.rate_hz`.
    pub rate: Option<f64>,
    /// `--duration`: `run.duration_s`.
    pub duration: Option<f64>,
    /// `--hold-misses`: `plant.safety.hold_misses` (a noisy host's pauses tolerated).
    pub hold_misses: Option<u32>,
}

/// Loads a scenario and applies the overrides, validating the result.
pub fn load_scenario(path: &Path, overrides: Overrides) -> Result<Scenario> {
    let mut scenario = Scenario::load(path)?;
    if let Some(rate) = overrides.rate {
        scenario.run.rate_hz = rate;
    }
    if let Some(duration) = overrides.duration {
        scenario.run.duration_s = duration;
    }
    if let Some(hold_misses) = overrides.hold_misses {
        scenario.plant.safety.hold_misses = hold_misses;
    }
    scenario
        .validate()
        .map_err(|e| anyhow::anyhow!("{e} (after --rate/--duration/--hold-misses)"))?;
    Ok(scenario)
}
