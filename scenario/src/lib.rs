//! The scenario file (TOML): everything the three processes must agree on about a run.
//!
//! Every process loads the same file, so the schema lives here, below all of them.
//! Loading is strict: unknown keys, missing fields and wrong types are rejected by serde
//! (`deny_unknown_fields`), and [`Scenario::validate`] checks values (positive gains and
//! rates, array lengths matching the model's degrees of freedom). Each error is one line
//! naming the file and the field.

mod schema;
mod validate;

pub use schema::*;
pub use validate::{ScenarioError, Warning};

use std::path::Path;

/// The most joints a scenario may have; mirrors `ipc_types::MAX_DOF` (checked in tests there).
pub const MAX_DOF: usize = 7;

impl Scenario {
    /// Reads, parses and validates a scenario file.
    pub fn load(path: impl AsRef<Path>) -> Result<Scenario, ScenarioError> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path).map_err(|e| ScenarioError::Read {
            path: path.display().to_string(),
            cause: e.to_string(),
        })?;
        Self::from_toml_str(&text).map_err(|e| e.in_file(path))
    }

    /// Parses and validates scenario text (no file name in errors).
    pub fn from_toml_str(text: &str) -> Result<Scenario, ScenarioError> {
        let scenario: Scenario =
            toml::from_str(text).map_err(|e| ScenarioError::parse(text, &e))?;
        scenario.validate()?;
        Ok(scenario)
    }

    /// Degrees of freedom of the plant model.
    pub fn dof(&self) -> usize {
        self.plant.model.dof()
    }

    /// Number of control cycles in the run: `round(rate * duration)`.
    pub fn cycles(&self) -> u64 {
        (self.run.rate_hz * self.run.duration_s).round() as u64
    }

    /// Control period in seconds.
    pub fn period_s(&self) -> f64 {
        1.0 / self.run.rate_hz
    }

    /// Simulation time of cycle `k`, computed the same way by every process so that
    /// lockstep runs are bit-identical to the in-process reference.
    pub fn time_of_cycle(&self, k: u64) -> f64 {
        k as f64 / self.run.rate_hz
    }
}
