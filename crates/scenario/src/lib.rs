//! The scenario file (TOML): everything the three processes must agree on about a run.
//!
//! Every process loads the same file, so the schema lives here, below all of them.
//! Loading is strict: unknown keys, missing fields and wrong types are rejected by serde
//! (`deny_unknown_fields`), and [`Scenario::validate`] checks values (positive gains and
//! rates, array lengths matching the model's degrees of freedom). Each error is one line
//! naming the file and the field.
//!
//! A `kind = "urdf"` model (plant or nominal) names a URDF file: loading resolves a
//! relative `path` against the scenario file's directory, stores it absolute and parses
//! the file (errors name the field: `plant.model.path`, `controller.nominal.path`), so
//! the joint count every per-joint array is checked against comes from the URDF.

mod controller_config;
mod resolve;
mod schema;
mod validate;
mod warnings;

pub use schema::*;
pub use validate::{ScenarioError, Warning};

use std::path::Path;

/// The most joints a scenario may have: the message contract's.
pub use ipc_types::MAX_DOF;

/// Highest control rate: a 10 us period, already below what a sleeping wake-up can pace.
pub const MAX_RATE_HZ: f64 = 100_000.0;
/// Most cycles in a run (28 h at 1 kHz): bounds time, memory and recording size.
pub const MAX_CYCLES: u64 = 100_000_000;
/// Most RK4 steps per control period.
pub const MAX_SUBSTEPS: u32 = 1000;

impl Scenario {
    /// Reads, parses and validates a scenario file; relative URDF paths are resolved
    /// against the file's directory.
    pub fn load(path: impl AsRef<Path>) -> Result<Scenario, ScenarioError> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path).map_err(|e| ScenarioError::Read {
            path: path.display().to_string(),
            cause: e.to_string(),
        })?;
        let dir = match path.parent() {
            Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
            _ => Path::new(".").to_path_buf(),
        };
        Self::from_toml_str_in(&text, &dir).map_err(|e| e.in_file(path))
    }

    /// Parses and validates scenario text (no file name in errors); relative URDF paths
    /// are resolved against the current directory.
    pub fn from_toml_str(text: &str) -> Result<Scenario, ScenarioError> {
        Self::from_toml_str_in(text, Path::new("."))
    }

    /// Parses and validates scenario text, resolving relative URDF paths against `dir`.
    pub fn from_toml_str_in(text: &str, dir: &Path) -> Result<Scenario, ScenarioError> {
        let mut scenario: Scenario =
            toml::from_str(text).map_err(|e| ScenarioError::parse(text, &e))?;
        scenario.resolve(dir)?;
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
