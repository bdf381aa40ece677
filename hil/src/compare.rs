//! `hil compare`: the observer family on the paper scenarios and the discretisation study
//! (explicit against implicit SMDOB over control rates).
//!
//! Every run goes through the in-process runner ([`crate::offline::run`]), which calls the
//! same plant and controller steps in the same order as the three-process lockstep run and
//! so gives bit-identical records: these numbers are the lockstep results, obtained
//! without starting processes.
//!
//! The matrix: at [`TABLE_RATE_HZ`] every selected controller on every scenario; at every
//! other selected rate only the SMDOB variants ([`SWEEP_CONTROLLERS`]) among the selected
//! controllers. Per run and joint: the `summary.json` metrics (same accumulator, same
//! definitions) and the share of the torque's spectral energy above [`HF_CUTOFF_HZ`] in
//! the second half ([`monitor::hf_share_u`]).

use crate::offline::{self, OfflineRun};
use crate::runs;
use anyhow::{Context, Result, bail};
use controller::Controller;
use monitor::CycleRecord;
use scenario::Scenario;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// The rate of the per-scenario tables and figures (the paper's examples run at 1 kHz).
pub const TABLE_RATE_HZ: u32 = 1000;
/// `--rates` default.
pub const DEFAULT_RATES: &str = "250,500,1000,2000";
/// `--controllers` default: every controller, in `Controller::NAMES` order.
pub const DEFAULT_CONTROLLERS: &str = "pd,smdob,smdob-implicit,leso,sto,ndob";
/// `--scenarios` default: the paper's two examples.
pub const DEFAULT_SCENARIOS: &str = "scenarios/one_link.toml,scenarios/two_link.toml";
/// Controllers of the rate sweep (when selected): the discretisation study.
pub const SWEEP_CONTROLLERS: [&str; 2] = ["smdob", "smdob-implicit"];
/// Torque energy above this frequency counts as chattering.
pub const HF_CUTOFF_HZ: f64 = 20.0;
/// `--quick` duration of every scenario (s).
pub const QUICK_DURATION_S: f64 = 10.0;
/// Highest accepted `--rates` entry: every run keeps its records (for the spectrum), about
/// 0.6 kB per cycle, so 20 kHz over a 40 s scenario is already ~0.5 GB.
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

/// `pd,smdob` -> the names in order, deduplicated; each one of `Controller::NAMES`.
pub fn parse_controllers(list: &str) -> Result<Vec<String>> {
    let mut names: Vec<String> = Vec::new();
    for item in list_items(list, "--controllers")? {
        if !Controller::NAMES.contains(&item) {
            bail!(
                "--controllers: unknown controller `{item}`; known controllers: {}",
                Controller::NAMES.join(", ")
            );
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
    pub fn of_run(run: &OfflineRun, scenario: &Scenario) -> ControllerMetrics {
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
            Controller::from_scenario(&s, name)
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
            let run = offline::run(&s, name, true)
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

impl Comparison {
    /// `{"rates": {"<rate>": {"<scenario>": {"<controller>": {"<metric>": [per joint]}}}}}`;
    /// a non-finite value is written as `null`.
    pub fn to_json(&self) -> serde_json::Value {
        let mut rates = serde_json::Map::new();
        for (rate, _) in &self.plan.runs {
            let mut scenarios = serde_json::Map::new();
            for sc in &self.scenarios {
                let mut controllers = serde_json::Map::new();
                for (name, m) in sc.by_rate.get(rate).into_iter().flatten() {
                    controllers.insert(
                        name.clone(),
                        serde_json::to_value(m).expect("metrics serialise"),
                    );
                }
                scenarios.insert(sc.name.clone(), controllers.into());
            }
            rates.insert(rate.to_string(), scenarios.into());
        }
        serde_json::json!({ "rates": rates })
    }

    /// The per-scenario tables at the table rate (Markdown).
    pub fn table_rate_tables(&self) -> String {
        let mut out = String::new();
        for sc in &self.scenarios {
            out += &format!(
                "### {} at {TABLE_RATE_HZ} Hz ({} s, values per joint: {})\n\n",
                sc.name,
                sc.duration_s,
                joint_legend(sc.dof)
            );
            out += &metrics_header(&["controller"]);
            for (name, m) in sc.by_rate.get(&TABLE_RATE_HZ).into_iter().flatten() {
                out += &metrics_row(&[&format!("`{name}`")], m);
            }
            out.push('\n');
        }
        out
    }

    /// The rate-sweep table (Markdown): every scenario, sweep controller and rate.
    pub fn sweep_table(&self) -> String {
        let mut out = metrics_header(&["scenario", "controller", "rate (Hz)"]);
        let mut rows = 0;
        for sc in &self.scenarios {
            for name in SWEEP_CONTROLLERS {
                for (rate, row) in &sc.by_rate {
                    if let Some((_, m)) = row.iter().find(|(n, _)| n == name) {
                        out +=
                            &metrics_row(&[&sc.name, &format!("`{name}`"), &rate.to_string()], m);
                        rows += 1;
                    }
                }
            }
        }
        if rows == 0 {
            return "No sweep: neither `smdob` nor `smdob-implicit` was selected.\n".into();
        }
        out
    }

    /// `smdob / smdob-implicit` per joint for tv u, rms dtilde and rms e1 (second half),
    /// per scenario and rate (Markdown); empty if either is missing.
    pub fn ratio_table(&self) -> String {
        let mut out = String::from(
            "| scenario | rate (Hz) | tv u | rms dtilde, 2nd half | rms e1, 2nd half |\n|---|---:|---:|---:|---:|\n",
        );
        let mut rows = 0;
        for sc in &self.scenarios {
            for rate in sc.by_rate.keys() {
                let (Some(e), Some(i)) = (
                    sc.metrics(*rate, "smdob"),
                    sc.metrics(*rate, "smdob-implicit"),
                ) else {
                    continue;
                };
                let ratio = |a: &[f64], b: &[f64]| {
                    a.iter()
                        .zip(b)
                        .map(|(x, y)| fmt_ratio(x / y))
                        .collect::<Vec<_>>()
                        .join(" / ")
                };
                out += &format!(
                    "| {} | {rate} | {} | {} | {} |\n",
                    sc.name,
                    ratio(&e.tv_u, &i.tv_u),
                    ratio(&e.rms_dtilde_second_half, &i.rms_dtilde_second_half),
                    ratio(&e.rms_e1_second_half, &i.rms_e1_second_half),
                );
                rows += 1;
            }
        }
        if rows == 0 {
            return String::new();
        }
        out
    }

    /// The whole `compare.md`; `figures` are the overlay files written (names only).
    pub fn to_markdown(&self, figures: &[(String, String)]) -> String {
        let mut md = String::from("# Observer comparison and discretisation study\n\n");
        md += &format!(
            "Scenarios: {}{}. Every number comes from the in-process runner \
             (`hil run --mode offline`), which calls the same plant and controller steps in \
             the same order as the three-process lockstep run and is bit-identical to it by \
             construction: these are the lockstep results.\n\n",
            self.scenarios
                .iter()
                .map(|s| format!(
                    "`{}` ({} s, {} joint{})",
                    s.name,
                    s.duration_s,
                    s.dof,
                    plural(s.dof)
                ))
                .collect::<Vec<_>>()
                .join(", "),
            if self.quick {
                format!(" (`--quick`: every scenario shortened to {QUICK_DURATION_S} s)")
            } else {
                String::new()
            },
        );
        md += &format!(
            "Metrics, one value per joint (`joint 1 / joint 2`), with the definitions of \
             `summary.json`: second half = samples with `t >= duration/2`; `e1 = qd - q` (rad); \
             `dtilde = dbar - dhat` (rad/s^2), the lumped uncertainty's estimation error; \
             `u` the applied torque (N m), its RMS and total variation `sum |u(k+1) - u(k)|` over \
             the whole run; hf share = share of u's spectral energy above {HF_CUTOFF_HZ} Hz \
             over the second half (Hann window, mean removed), a measure of chattering.\n\n"
        );
        md += &format!("## Controllers at {TABLE_RATE_HZ} Hz\n\n");
        md += &self.table_rate_tables();
        md += "## Rate sweep: explicit against implicit SMDOB\n\n";
        md += "Same gains at every rate (`[controller.smdob]`); only `run.rate_hz` changes.\n\n";
        md += &self.sweep_table();
        md.push('\n');
        let ratios = self.ratio_table();
        if !ratios.is_empty() {
            md += "## Ratios smdob / smdob-implicit\n\n";
            md += "Per joint; above 1 means the implicit discretisation is better.\n\n";
            md += &ratios;
            md.push('\n');
        }
        md += "## The paper's other comparator\n\n";
        md += "The paper's other comparator, \"the SMDOB in [26]\" (dashed lines of Figures 1 \
               and 3), cannot be reconstructed from the text: its Table 1 lists only that \
               observer's parameters, not its equations. It is not in this comparison; \
               `smdob` is the paper's own SMDOB (Eqs. (10)-(11)) discretised by explicit Euler, \
               `smdob-implicit` the same observer and gains with the sign term discretised \
               implicitly.\n\n";
        if !figures.is_empty() {
            md += "## Figures\n\n";
            md += &format!(
                "e1 and dtilde of every joint at {TABLE_RATE_HZ} Hz for {}.",
                self.overlay_controllers
                    .iter()
                    .map(|c| format!("`{c}`"))
                    .collect::<Vec<_>>()
                    .join(", ")
            );
            if self.controllers.iter().any(|c| c == "pd")
                && !self.overlay_controllers.iter().any(|c| c == "pd")
            {
                md += " `pd` is not drawn: without an observer its dtilde is the whole lumped \
                       uncertainty, orders of magnitude above the observers' errors, and would \
                       flatten their curves; its numbers are in the tables.";
            }
            md += "\n\n";
            for (scenario, file) in figures {
                md += &format!("- `{scenario}`: [{file}]({file})\n");
            }
            md.push('\n');
        }
        if !self.warnings.is_empty() {
            md += "## Gain warnings\n\n";
            for w in &self.warnings {
                md += &format!("- {w}\n");
            }
            md.push('\n');
        }
        md
    }
}

fn plural(n: usize) -> &'static str {
    if n == 1 { "" } else { "s" }
}

fn joint_legend(dof: usize) -> String {
    (1..=dof)
        .map(|j| format!("joint {j}"))
        .collect::<Vec<_>>()
        .join(" / ")
}

/// Column titles of [`METRIC_KEYS`].
const METRIC_TITLES: [&str; 6] = [
    "rms e1, 2nd half (rad)",
    "max \\|e1\\|, 2nd half (rad)",
    "rms dtilde, 2nd half (rad/s^2)",
    "rms u (N m)",
    "tv u (N m)",
    "hf share u > 20 Hz, 2nd half",
];

fn metrics_header(lead: &[&str]) -> String {
    let titles: Vec<&str> = lead.iter().copied().chain(METRIC_TITLES).collect();
    let align: Vec<&str> = lead
        .iter()
        .map(|_| "---")
        .chain(METRIC_TITLES.iter().map(|_| "---:"))
        .collect();
    format!("| {} |\n|{}|\n", titles.join(" | "), align.join("|"))
}

fn metrics_row(lead: &[&str], m: &ControllerMetrics) -> String {
    let cells: Vec<String> = lead
        .iter()
        .map(|s| s.to_string())
        .chain(METRIC_KEYS.iter().map(|k| {
            m.get(k)
                .unwrap_or_default()
                .iter()
                .map(|x| fmt_value(*x))
                .collect::<Vec<_>>()
                .join(" / ")
        }))
        .collect();
    format!("| {} |\n", cells.join(" | "))
}

/// Three significant digits in exponent form, e.g. `1.23e-3`.
pub fn fmt_value(x: f64) -> String {
    if x.is_finite() {
        format!("{x:.2e}")
    } else {
        format!("{x}")
    }
}

/// Three significant digits in plain form, e.g. `12.3`, `0.981`, `1520`.
pub fn fmt_ratio(x: f64) -> String {
    if !x.is_finite() {
        return format!("{x}");
    }
    if x == 0.0 {
        return "0".into();
    }
    let magnitude = x.abs().log10().floor() as i32;
    let decimals = (2 - magnitude).clamp(0, 12) as usize;
    format!("{x:.decimals$}")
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
    let out = runs::prepare_out_dir(&opts.out)?;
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
        runs::set_owner_only(&path)?;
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
    std::fs::write(path, text).with_context(|| format!("cannot write {}", path.display()))?;
    runs::set_owner_only(path)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn names(list: &[&str]) -> Vec<String> {
        list.iter().map(|s| s.to_string()).collect()
    }

    #[test]
    fn rates_parse_sorted_and_deduplicated() {
        assert_eq!(
            parse_rates("2000, 250,1000,250").unwrap(),
            vec![250, 1000, 2000]
        );
    }

    #[test]
    fn bad_rates_are_errors_naming_the_entry() {
        for bad in ["0", "-5", "1e3", "500.5", "abc", "250,,500", "", "20001"] {
            let e = parse_rates(bad).unwrap_err().to_string();
            assert!(e.starts_with("--rates:"), "{bad}: {e}");
            assert!(!e.contains('\n'), "one line: {e}");
        }
        let e = parse_rates("250,fast").unwrap_err().to_string();
        assert!(e.contains("`fast`"), "{e}");
    }

    #[test]
    fn unknown_controller_is_an_error_listing_the_known_ones() {
        let e = parse_controllers("smdob,smdobb").unwrap_err().to_string();
        assert!(
            e.contains("`smdobb`") && e.contains("smdob-implicit"),
            "{e}"
        );
        assert_eq!(
            parse_controllers("sto,pd,sto").unwrap(),
            names(&["sto", "pd"])
        );
    }

    #[test]
    fn plan_runs_everything_at_1khz_and_only_smdob_variants_elsewhere() {
        let all = parse_controllers(DEFAULT_CONTROLLERS).unwrap();
        let plan = Plan::new(&[250, 2000], &all);
        assert_eq!(
            plan.runs,
            vec![
                (250, names(&["smdob", "smdob-implicit"])),
                (1000, all.clone()),
                (2000, names(&["smdob", "smdob-implicit"])),
            ]
        );
        // No SMDOB variant selected: the table rate only.
        let plan = Plan::new(&[250], &names(&["pd", "leso"]));
        assert_eq!(plan.runs, vec![(1000, names(&["pd", "leso"]))]);
    }

    #[test]
    fn overlay_leaves_out_pd_unless_alone() {
        assert_eq!(
            overlay_controllers(&names(&["pd", "smdob", "sto"])),
            names(&["smdob", "sto"])
        );
        assert_eq!(overlay_controllers(&names(&["pd"])), names(&["pd"]));
        assert_eq!(overlay_file_name("two link/x"), "overlay_two_link_x.png");
    }

    #[test]
    fn ratios_and_values_have_three_significant_digits() {
        assert_eq!(fmt_ratio(12.345), "12.3");
        assert_eq!(fmt_ratio(0.98765), "0.988");
        assert_eq!(fmt_ratio(1523.4), "1523");
        assert_eq!(fmt_ratio(0.0), "0");
        assert_eq!(fmt_value(0.0012345), "1.23e-3");
        assert_eq!(fmt_value(f64::NAN), "NaN");
    }

    fn metrics(scale: f64) -> ControllerMetrics {
        let v = vec![scale, 2.0 * scale];
        ControllerMetrics {
            rms_e1_second_half: v.clone(),
            max_abs_e1_second_half: v.clone(),
            rms_dtilde_second_half: v.clone(),
            rms_u: v.clone(),
            tv_u: v.clone(),
            hf_share_u: v,
        }
    }

    fn comparison() -> Comparison {
        let controllers = names(&["pd", "smdob", "smdob-implicit"]);
        let plan = Plan::new(&[500], &controllers);
        let mut by_rate = BTreeMap::new();
        by_rate.insert(
            1000,
            vec![
                ("pd".to_string(), metrics(1.0)),
                ("smdob".to_string(), metrics(10.0)),
                ("smdob-implicit".to_string(), metrics(0.5)),
            ],
        );
        by_rate.insert(
            500,
            vec![
                ("smdob".to_string(), metrics(4.0)),
                ("smdob-implicit".to_string(), metrics(2.0)),
            ],
        );
        Comparison {
            overlay_controllers: overlay_controllers(&controllers),
            controllers,
            plan,
            scenarios: vec![ScenarioComparison {
                name: "s".into(),
                dof: 2,
                duration_s: 4.0,
                by_rate,
            }],
            quick: false,
            warnings: vec![],
        }
    }

    #[test]
    fn json_nests_rate_scenario_controller_metric() {
        let j = comparison().to_json();
        assert_eq!(
            j["rates"]["1000"]["s"]["smdob"]["tv_u"],
            serde_json::json!([10.0, 20.0])
        );
        assert_eq!(
            j["rates"]["500"]["s"]["smdob-implicit"]["hf_share_u"],
            serde_json::json!([2.0, 4.0])
        );
        assert!(j["rates"]["500"]["s"].get("pd").is_none());
        assert_eq!(j["rates"].as_object().unwrap().len(), 2);
    }

    #[test]
    fn markdown_has_tables_ratios_and_the_missing_comparator_note() {
        let md = comparison().to_markdown(&[("s".into(), "overlay_s.png".into())]);
        assert!(md.contains("| `smdob` | 1.00e1 / 2.00e1 |"), "{md}");
        // smdob / smdob-implicit = 10 / 0.5 at 1 kHz, 4 / 2 at 500 Hz.
        assert!(md.contains("| s | 1000 | 20.0 / 20.0 |"), "{md}");
        assert!(md.contains("| s | 500 | 2.00 / 2.00 |"), "{md}");
        assert!(
            md.contains("SMDOB in [26]") && md.contains("Table 1"),
            "{md}"
        );
        assert!(md.contains("bit-identical"), "{md}");
        assert!(md.contains("`pd` is not drawn"), "{md}");
    }
}
