//! What the study runs: the options of `hil compare`, checked, and the matrix of
//! (rate, controller) runs.

use anyhow::{Context, Result, bail};
use scenario::Scenario;
use std::path::{Path, PathBuf};

/// The rate of the per-scenario tables and figures (the paper's examples run at 1 kHz).
pub const TABLE_RATE_HZ: u32 = 1000;
/// `--rates` default.
pub const DEFAULT_RATES: &str = "250,500,1000,2000";
/// `--controllers` default: every controller the registry marks for the study, in its order.
pub fn default_controllers() -> String {
    controller::registry::CONTROLLERS
        .iter()
        .filter(|e| e.in_compare)
        .map(|e| e.name)
        .collect::<Vec<_>>()
        .join(",")
}
/// `--scenarios` default: the paper's two examples.
pub const DEFAULT_SCENARIOS: &str = "scenarios/one_link.toml,scenarios/two_link.toml";
/// Controllers of the rate sweep (when selected): the discretisation study.
pub const SWEEP_CONTROLLERS: [&str; 2] = ["smdob", "smdob-implicit"];
/// Torque energy above this frequency counts as chattering.
pub const HF_CUTOFF_HZ: f64 = 20.0;
/// `--quick` duration of every scenario (s).
pub const QUICK_DURATION_S: f64 = 10.0;
/// Highest accepted `--rates` entry: every run keeps all its records in memory (for the
/// spectrum), so memory grows with rate times duration.
pub const MAX_RATE_HZ: u32 = 20_000;
/// The metric keys of every controller entry of `compare.json`, in report order.
pub const METRIC_KEYS: [&str; 6] = [
    "rms_e1_second_half",
    "max_abs_e1_second_half",
    "rms_dtilde_second_half",
    "rms_u",
    "tv_u",
    "hf_share_u",
];

/// The parsed command line of `hil compare`.
#[derive(Debug, Clone, PartialEq)]
pub struct Options {
    pub out: PathBuf,
    pub scenarios: Vec<PathBuf>,
    /// Sweep rates (Hz), sorted, without duplicates; [`TABLE_RATE_HZ`] is run regardless.
    pub rates: Vec<u32>,
    /// Controllers in the given order, without duplicates.
    pub controllers: Vec<String>,
    /// Every scenario shortened to [`QUICK_DURATION_S`].
    pub quick: bool,
}

impl Options {
    /// Parses the comma-separated lists of the command line.
    pub fn parse(
        out: PathBuf,
        scenarios: &str,
        rates: &str,
        controllers: &str,
        quick: bool,
    ) -> Result<Options> {
        Ok(Options {
            out,
            scenarios: parse_scenarios(scenarios)?,
            rates: parse_rates(rates)?,
            controllers: parse_controllers(controllers)?,
            quick,
        })
    }
}

/// Items of a comma-separated list, trimmed; empty items are an error.
fn list_items<'a>(list: &'a str, what: &str) -> Result<Vec<&'a str>> {
    let items: Vec<&str> = list.split(',').map(str::trim).collect();
    if items.iter().any(|s| s.is_empty()) {
        bail!("{what}: empty entry in `{list}` (expected a comma-separated list)");
    }
    Ok(items)
}

/// `250,500,1000` -> sorted, deduplicated rates; each an integer in `1..=MAX_RATE_HZ`.
pub fn parse_rates(list: &str) -> Result<Vec<u32>> {
    let mut rates = Vec::new();
    for item in list_items(list, "--rates")? {
        let rate: u32 = item.parse().map_err(|_| {
            anyhow::anyhow!("--rates: bad rate `{item}` (expected a whole number of Hz)")
        })?;
        if rate == 0 || rate > MAX_RATE_HZ {
            bail!("--rates: bad rate `{item}` (must be 1 to {MAX_RATE_HZ} Hz)");
        }
        rates.push(rate);
    }
    rates.sort_unstable();
    rates.dedup();
    Ok(rates)
}

/// `pd,smdob` -> the names in order, deduplicated; each one of the registry.
pub fn parse_controllers(list: &str) -> Result<Vec<String>> {
    let mut names: Vec<String> = Vec::new();
    for item in list_items(list, "--controllers")? {
        if let Err(e) = controller::registry::find(item) {
            bail!("--controllers: {e}");
        }
        if !names.iter().any(|n| n == item) {
            names.push(item.to_string());
        }
    }
    Ok(names)
}

/// `a.toml,b.toml` -> the paths.
pub fn parse_scenarios(list: &str) -> Result<Vec<PathBuf>> {
    Ok(list_items(list, "--scenarios")?
        .into_iter()
        .map(PathBuf::from)
        .collect())
}

/// What runs: per rate (ascending) the controllers, in order.
#[derive(Debug, Clone, PartialEq)]
pub struct Plan {
    pub runs: Vec<(u32, Vec<String>)>,
}

impl Plan {
    /// At [`TABLE_RATE_HZ`] all `controllers`; at each other of `rates` the selected ones
    /// of [`SWEEP_CONTROLLERS`] (none selected: no sweep).
    pub fn new(rates: &[u32], controllers: &[String]) -> Plan {
        let sweep = sweep_controllers(controllers);
        let mut all: Vec<u32> = rates.to_vec();
        all.push(TABLE_RATE_HZ);
        all.sort_unstable();
        all.dedup();
        let runs = all
            .into_iter()
            .filter_map(|rate| {
                let names = if rate == TABLE_RATE_HZ {
                    controllers.to_vec()
                } else {
                    sweep.clone()
                };
                (!names.is_empty()).then_some((rate, names))
            })
            .collect();
        Plan { runs }
    }
}

/// The selected controllers of the rate sweep, in [`SWEEP_CONTROLLERS`] order.
pub fn sweep_controllers(controllers: &[String]) -> Vec<String> {
    SWEEP_CONTROLLERS
        .iter()
        .filter(|s| controllers.iter().any(|c| c == *s))
        .map(|s| s.to_string())
        .collect()
}

/// `scenario` at `rate_hz`, validated.
pub fn at_rate(scenario: &Scenario, rate_hz: u32) -> Result<Scenario> {
    let mut s = scenario.clone();
    s.run.rate_hz = f64::from(rate_hz);
    s.validate()
        .map_err(|e| anyhow::anyhow!("scenario `{}` at {rate_hz} Hz: {e}", scenario.name))?;
    Ok(s)
}

/// Loads a scenario file, shortened to [`QUICK_DURATION_S`] if `quick`, validated.
pub fn load_scenario(path: &Path, quick: bool) -> Result<Scenario> {
    let mut s = Scenario::load(path)?;
    if quick {
        s.run.duration_s = QUICK_DURATION_S;
    }
    s.validate()
        .map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
    Ok(s)
}

/// Checks that every run of `plan` can be built (rate accepted, gain sections present)
/// before anything runs, and returns the controllers' load-time warnings (at the table rate).
pub fn check_plan(scenario: &Scenario, plan: &Plan) -> Result<Vec<String>> {
    let mut warnings = Vec::new();
    for (rate, names) in &plan.runs {
        let s = at_rate(scenario, *rate)?;
        for name in names {
            controller::Controller::from_scenario(&s, name)
                .with_context(|| format!("scenario `{}`", scenario.name))?;
            if *rate == TABLE_RATE_HZ {
                warnings.extend(
                    controller::warnings(&s, name)
                        .into_iter()
                        .map(|w| format!("{} / {name}: {w}", scenario.name)),
                );
            }
        }
    }
    Ok(warnings)
}
