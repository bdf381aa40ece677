//! Running the matrix, and its results per scenario, rate and controller.

use crate::plan::*;
use anyhow::{Context, Result, bail};
use monitor::{CycleRecord, RecordsKept};
use runner::inprocess::{self, InProcessRun};
use runner::run_dir;
use scenario::Scenario;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// Per-joint metrics of one run: the `summary.json` [`monitor::Metrics`] (second-half
/// statistics over `t >= duration/2`) and the torque's high-frequency share.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ControllerMetrics {
    pub rms_e1_second_half: Vec<f64>,
    pub max_abs_e1_second_half: Vec<f64>,
    pub rms_dtilde_second_half: Vec<f64>,
    pub rms_u: Vec<f64>,
    pub tv_u: Vec<f64>,
    /// Share of u's spectral energy above [`HF_CUTOFF_HZ`] over the second half.
    pub hf_share_u: Vec<f64>,
}

impl ControllerMetrics {
    /// The metrics of `run` (records kept) of `scenario`.
    pub fn of_run(run: &InProcessRun, scenario: &Scenario) -> ControllerMetrics {
        let m = &run.metrics;
        ControllerMetrics {
            rms_e1_second_half: m.tracking.rms_e1_second_half.clone(),
            max_abs_e1_second_half: m.tracking.max_abs_e1_second_half.clone(),
            rms_dtilde_second_half: m.estimation.rms_dtilde_second_half.clone(),
            rms_u: m.effort.rms_u.clone(),
            tv_u: m.effort.tv_u.clone(),
            hf_share_u: monitor::hf_share_u(
                &run.records,
                scenario.run.rate_hz,
                HF_CUTOFF_HZ,
                scenario.run.duration_s / 2.0,
            ),
        }
    }

    /// The metric named `key` (one of [`METRIC_KEYS`]).
    pub fn get(&self, key: &str) -> Option<&[f64]> {
        Some(match key {
            "rms_e1_second_half" => &self.rms_e1_second_half,
            "max_abs_e1_second_half" => &self.max_abs_e1_second_half,
            "rms_dtilde_second_half" => &self.rms_dtilde_second_half,
            "rms_u" => &self.rms_u,
            "tv_u" => &self.tv_u,
            "hf_share_u" => &self.hf_share_u,
            _ => return None,
        })
    }
}

/// One scenario's results: per rate, the controllers in run order.
#[derive(Debug, Clone, PartialEq)]
pub struct ScenarioComparison {
    pub name: String,
    pub dof: usize,
    pub duration_s: f64,
    pub by_rate: BTreeMap<u32, Vec<(String, ControllerMetrics)>>,
}

impl ScenarioComparison {
    pub fn metrics(&self, rate: u32, controller: &str) -> Option<&ControllerMetrics> {
        self.by_rate
            .get(&rate)?
            .iter()
            .find(|(n, _)| n == controller)
            .map(|(_, m)| m)
    }
}

/// Every cycle of some table-rate runs: (controller, records).
pub type KeptRecords = Vec<(String, Vec<CycleRecord>)>;

/// Runs `plan` on `scenario`. Returns the results and the table-rate records of the
/// controllers in `keep` (for the overlay figure), in plan order.
pub fn run_scenario(
    scenario: &Scenario,
    plan: &Plan,
    keep: &[String],
) -> Result<(ScenarioComparison, KeptRecords)> {
    let mut by_rate = BTreeMap::new();
    let mut kept = Vec::new();
    for (rate, names) in &plan.runs {
        let s = at_rate(scenario, *rate)?;
        let mut row = Vec::new();
        for name in names {
            let run = inprocess::run(&s, name, RecordsKept::All)
                .with_context(|| format!("{} / {name} at {rate} Hz", scenario.name))?;
            row.push((name.clone(), ControllerMetrics::of_run(&run, &s)));
            if *rate == TABLE_RATE_HZ && keep.contains(name) {
                kept.push((name.clone(), run.records));
            }
        }
        by_rate.insert(*rate, row);
    }
    Ok((
        ScenarioComparison {
            name: scenario.name.clone(),
            dof: scenario.dof(),
            duration_s: scenario.run.duration_s,
            by_rate,
        },
        kept,
    ))
}

/// The whole comparison.
#[derive(Debug, Clone, PartialEq)]
pub struct Comparison {
    /// Controllers at the table rate, in the given order.
    pub controllers: Vec<String>,
    pub plan: Plan,
    pub scenarios: Vec<ScenarioComparison>,
    pub quick: bool,
    /// Controllers drawn in the overlay figures.
    pub overlay_controllers: Vec<String>,
    /// Load-time gain warnings of the controllers.
    pub warnings: Vec<String>,
}

/// The overlay's controllers: all but `pd` (whose dtilde is the whole lumped uncertainty,
/// orders of magnitude above the observers' errors, and would flatten their curves);
/// `pd` alone if nothing else is selected.
pub fn overlay_controllers(controllers: &[String]) -> Vec<String> {
    let others: Vec<String> = controllers.iter().filter(|c| *c != "pd").cloned().collect();
    if others.is_empty() {
        controllers.to_vec()
    } else {
        others
    }
}

/// `overlay_<name>.png` with the name reduced to file-name-safe characters.
pub fn overlay_file_name(scenario: &str) -> String {
    let safe: String = scenario
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '_' || c == '-' {
                c
            } else {
                '_'
            }
        })
        .collect();
    format!("overlay_{safe}.png")
}

/// Where `execute` wrote its results.
#[derive(Debug, Clone)]
pub struct Written {
    pub comparison: Comparison,
    pub out: PathBuf,
    pub json: PathBuf,
    pub markdown: PathBuf,
    pub figures: Vec<PathBuf>,
}

/// The whole command: checks the options, the scenarios and the output directory before
/// running anything, runs the matrix, writes `compare.json`, `compare.md` and one overlay
/// figure per scenario to `opts.out`.
pub fn execute(opts: &Options) -> Result<Written> {
    if opts.controllers.is_empty() {
        bail!("--controllers: no controller selected");
    }
    let plan = Plan::new(&opts.rates, &opts.controllers);
    let mut scenarios = Vec::new();
    let mut warnings = Vec::new();
    for path in &opts.scenarios {
        let s = load_scenario(path, opts.quick)?;
        if scenarios.iter().any(|o: &Scenario| o.name == s.name) {
            bail!(
                "{}: a second scenario named `{}` (scenario names key compare.json)",
                path.display(),
                s.name
            );
        }
        warnings.extend(check_plan(&s, &plan)?);
        scenarios.push(s);
    }
    if scenarios.is_empty() {
        bail!("--scenarios: no scenario given");
    }
    let out = run_dir::prepare_out_dir(&opts.out, run_dir::Reuse::Keep)?;
    let overlay = overlay_controllers(&opts.controllers);

    let mut results = Vec::new();
    let mut figures = Vec::new();
    let mut figure_names = Vec::new();
    for s in &scenarios {
        let (result, records) = run_scenario(s, &plan, &overlay)?;
        let series: Vec<(&str, &[CycleRecord])> = records
            .iter()
            .map(|(n, r)| (n.as_str(), r.as_slice()))
            .collect();
        let file = overlay_file_name(&s.name);
        let path = out.join(&file);
        let title = format!("{} at {TABLE_RATE_HZ} Hz: {}", s.name, overlay.join(", "));
        monitor::plot_overlay(&series, &path, &title)?;
        figures.push(path);
        figure_names.push((s.name.clone(), file));
        results.push(result);
    }
    let comparison = Comparison {
        controllers: opts.controllers.clone(),
        plan,
        scenarios: results,
        quick: opts.quick,
        overlay_controllers: overlay,
        warnings,
    };
    let json = out.join("compare.json");
    write(
        &json,
        &(serde_json::to_string_pretty(&comparison.to_json())? + "\n"),
    )?;
    let markdown = out.join("compare.md");
    write(&markdown, &comparison.to_markdown(&figure_names))?;
    Ok(Written {
        comparison,
        out,
        json,
        markdown,
        figures,
    })
}

fn write(path: &Path, text: &str) -> Result<()> {
    runtime::out_file::write_replacing(path, text.as_bytes())
        .with_context(|| format!("cannot write {}", path.display()))
}
