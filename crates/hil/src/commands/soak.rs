//! `hil soak`: many short real-time runs, each with random kill/stop faults, and a
//! report: runs, faults, all detected, the longest detection time, samples lost, and
//! whether any process or shared memory outlived its run. Not part of the test suite.

use anyhow::Result;
use clap::Args;
use monitor::Summary;
use runner::experiment::{Experiment, RunMode};
use runner::faults::Fault;
use runner::run_dir;
use serde::Serialize;
use std::path::PathBuf;

#[derive(Debug, Args)]
pub struct SoakCommand {
    /// Number of runs.
    #[arg(long, default_value_t = 50)]
    pub runs: u32,
    /// Duration of each run (s).
    #[arg(long, default_value_t = 4.0)]
    pub duration: f64,
    #[arg(long, default_value = "scenarios/two_link.toml")]
    pub scenario: PathBuf,
    /// Seed of the fault schedule (default: from the clock), printed for replay.
    #[arg(long)]
    pub seed: Option<u64>,
    /// Output directory: one sub-directory per run and `soak.json`.
    #[arg(long, default_value = "runs/soak")]
    pub out: PathBuf,
}

/// Deterministic pseudo-random numbers for the schedule (xorshift64*).
struct Rng(u64);

impl Rng {
    fn unit(&mut self) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        (self.0.wrapping_mul(0x2545_f491_4f6c_dd1d) >> 11) as f64 / (1u64 << 53) as f64
    }
    fn between(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.unit()
    }
}

/// One or two faults: a kill or stop of a random process at a random time, sometimes a
/// controller restart after a kill, sometimes a second fault on another process.
fn schedule(rng: &mut Rng, duration: f64) -> Vec<String> {
    let mut faults = Vec::new();
    let pick = |rng: &mut Rng| match rng.unit() {
        u if u < 0.5 => "controller",
        u if u < 0.8 => "monitor",
        _ => "plant",
    };
    let first = pick(rng);
    let at = rng.between(1.0, duration - 1.5);
    let stop = rng.unit() < 0.5;
    if stop {
        faults.push(format!(
            "stop:{first}@{at:.3}:{:.3}",
            rng.between(0.05, 0.3)
        ));
    } else {
        faults.push(format!("kill:{first}@{at:.3}"));
        if first == "controller" && rng.unit() < 0.5 {
            faults.push(format!(
                "restart:controller@{:.3}",
                at + rng.between(0.2, 0.6)
            ));
        }
    }
    let plant_killed = first == "plant" && !stop;
    if !plant_killed && rng.unit() < 0.3 {
        let second = if first == "monitor" {
            "controller"
        } else {
            "monitor"
        };
        let at2 = rng.between(1.0, duration - 1.0);
        faults.push(format!(
            "stop:{second}@{at2:.3}:{:.3}",
            rng.between(0.05, 0.2)
        ));
    }
    faults
}

/// One soak run, as `soak.json` lists it.
#[derive(Debug, Serialize)]
struct SoakRun {
    run: u32,
    faults: Vec<String>,
    ok: bool,
    error: Option<String>,
    all_detected: bool,
    max_detection_us: f64,
    lost: u64,
    stale_files: usize,
    leftover_processes: usize,
}

/// `soak.json`.
#[derive(Debug, Serialize)]
struct SoakReport {
    seed: u64,
    runs: u32,
    duration_s: f64,
    faults: usize,
    failed_runs: u32,
    all_detected: bool,
    max_detection_us: f64,
    samples_lost: u64,
    stale_shared_memory: Vec<String>,
    leftover_processes: Vec<String>,
    details: Vec<SoakRun>,
}

impl SoakCommand {
    pub fn execute(self) -> Result<()> {
        let seed = self.seed.unwrap_or_else(|| runtime::clock::now_ns() | 1);
        let mut rng = Rng(seed);
        let root = run_dir::prepare_out_dir(&self.out, run_dir::Reuse::Keep)?;
        let mut report = SoakReport {
            seed,
            runs: self.runs,
            duration_s: self.duration,
            faults: 0,
            failed_runs: 0,
            all_detected: true,
            max_detection_us: 0.0,
            samples_lost: 0,
            stale_shared_memory: Vec::new(),
            leftover_processes: Vec::new(),
            details: Vec::new(),
        };
        let bar = super::progress::bar(self.runs as u64, "soak runs");
        for i in 0..self.runs {
            bar.set_position(i as u64);
            let schedule = schedule(&mut rng, self.duration);
            let run_id = format!("soak-{}-{i}", std::process::id());
            let dir = root.join(format!("run-{i:03}"));
            let mut experiment = Experiment::new(&self.scenario, "smdob", RunMode::Realtime);
            experiment.run_id = Some(run_id.clone());
            experiment.overrides.duration = Some(self.duration);
            experiment.out = Some(dir.clone());
            // A rerun into the same root replaces this run's directory whole.
            experiment.overwrite = true;
            experiment.faults = schedule
                .iter()
                .map(|f| f.parse::<Fault>())
                .collect::<Result<_, String>>()
                .map_err(anyhow::Error::msg)?;
            let result = experiment.run();
            report.faults += schedule.len();
            let summary = Summary::read_json(dir.join("summary.json")).ok();
            let injection = summary
                .as_ref()
                .and_then(|s| s.faults.as_ref())
                .and_then(|f| f.injection.as_ref());
            let all = injection.is_some_and(|f| f.all_detected);
            let max_us = injection.map_or(0.0, |f| f.max_detection_us);
            let run_lost = summary.as_ref().map_or(0, |s| s.recording.lost);
            report.all_detected &= all;
            report.max_detection_us = report.max_detection_us.max(max_us);
            report.samples_lost += run_lost;
            let files = runtime::namespace::run_files(&run_id);
            report
                .stale_shared_memory
                .extend(files.iter().map(|p| p.display().to_string()));
            let procs = processes_mentioning(&run_id);
            report.leftover_processes.extend(procs.iter().cloned());
            if result.is_err() {
                report.failed_runs += 1;
            }
            let error = result.err().map(|e| format!("{e:#}"));
            // The bar (stderr, terminals only) steps aside for the line.
            bar.suspend(|| {
                println!(
                    "run {i:3}: {:<60} detected {:<5} max {:>9.0} us  lost {run_lost}{}",
                    schedule.join(" "),
                    all,
                    max_us,
                    error
                        .as_ref()
                        .map(|e| format!("  FAILED: {e}"))
                        .unwrap_or_default()
                )
            });
            report.details.push(SoakRun {
                run: i,
                faults: schedule,
                ok: error.is_none(),
                error,
                all_detected: all,
                max_detection_us: max_us,
                lost: run_lost,
                stale_files: files.len(),
                leftover_processes: procs.len(),
            });
        }
        bar.finish_and_clear();
        let path = root.join("soak.json");
        runtime::reports::write_json(&path, &report)?;
        println!(
            "soak: {} runs ({} failed), {} faults, all detected: {}, max detection {:.1} ms, samples lost {}, stale shared memory {}, leftover processes {} (seed {seed}) -> {}",
            self.runs,
            report.failed_runs,
            report.faults,
            report.all_detected,
            report.max_detection_us / 1e3,
            report.samples_lost,
            report.stale_shared_memory.len(),
            report.leftover_processes.len(),
            path.display()
        );
        Ok(())
    }
}

/// Command lines of live processes that mention `needle`.
fn processes_mentioning(needle: &str) -> Vec<String> {
    let mut found = Vec::new();
    for entry in std::fs::read_dir("/proc").into_iter().flatten().flatten() {
        let Ok(pid) = entry.file_name().to_string_lossy().parse::<u32>() else {
            continue;
        };
        if pid == std::process::id() || !runtime::namespace::process_running(pid) {
            continue;
        }
        if let Ok(cmdline) = std::fs::read(entry.path().join("cmdline")) {
            let cmdline = String::from_utf8_lossy(&cmdline).replace('\0', " ");
            if cmdline.contains(needle) {
                found.push(format!("{pid}: {cmdline}"));
            }
        }
    }
    found
}
