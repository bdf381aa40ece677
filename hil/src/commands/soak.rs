//! `hil soak`: many short real-time runs, each with random kill/stop faults, and a
//! report: runs, faults, all detected, the longest detection time, samples lost, and
//! whether any process or shared memory outlived its run. Not part of the test suite.

use super::run::RunCommand;
use anyhow::{Context, Result};
use clap::{Args, Parser};
use hil::runs;
use serde_json::{Value, json};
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

#[derive(Parser)]
struct RunOnly {
    #[command(flatten)]
    run: RunCommand,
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

impl SoakCommand {
    pub fn execute(self) -> Result<()> {
        let seed = self.seed.unwrap_or_else(|| ipc_types::clock::now_ns() | 1);
        let mut rng = Rng(seed);
        let root = runs::prepare_out_dir(&self.out)?;
        let mut rows = Vec::new();
        let (mut faults, mut detected_all, mut max_detection_us, mut lost, mut failed) =
            (0usize, true, 0f64, 0u64, 0u32);
        let (mut stale, mut leftover): (Vec<String>, Vec<String>) = (Vec::new(), Vec::new());
        for i in 0..self.runs {
            let schedule = schedule(&mut rng, self.duration);
            let run_id = format!("soak-{}-{i}", std::process::id());
            let dir = root.join(format!("run-{i:03}"));
            let mut args: Vec<String> = ["run", "--quiet", "--run-id", &run_id]
                .iter()
                .map(|s| s.to_string())
                .collect();
            args.extend([
                "--scenario".into(),
                self.scenario.to_string_lossy().into_owned(),
            ]);
            args.extend([
                "--duration".into(),
                self.duration.to_string(),
                "--out".into(),
                dir.to_string_lossy().into_owned(),
            ]);
            for f in &schedule {
                args.extend(["--fault".into(), f.clone()]);
            }
            let command = RunOnly::try_parse_from(&args)
                .context("soak run arguments")?
                .run;
            let result = command.run();
            faults += schedule.len();
            let summary: Value = std::fs::read_to_string(dir.join("summary.json"))
                .ok()
                .and_then(|t| serde_json::from_str(&t).ok())
                .unwrap_or(Value::Null);
            let f = &summary["faults"];
            let all = f["all_detected"].as_bool().unwrap_or(false);
            detected_all &= all;
            max_detection_us = max_detection_us.max(f["max_detection_us"].as_f64().unwrap_or(0.0));
            let run_lost = summary["recording"]["lost"].as_u64().unwrap_or(0);
            lost += run_lost;
            let files = ipc_types::link::run_files(&run_id);
            stale.extend(files.iter().map(|p| p.display().to_string()));
            let procs = processes_mentioning(&run_id);
            leftover.extend(procs.iter().cloned());
            if result.is_err() {
                failed += 1;
            }
            let line = format!(
                "run {i:3}: {:<60} detected {:<5} max {:>9.0} us  lost {run_lost}{}",
                schedule.join(" "),
                all,
                f["max_detection_us"].as_f64().unwrap_or(0.0),
                result
                    .as_ref()
                    .err()
                    .map(|e| format!("  FAILED: {e:#}"))
                    .unwrap_or_default()
            );
            println!("{line}");
            rows.push(json!({
                "run": i, "faults": schedule, "ok": result.is_ok(), "error": result.err().map(|e| format!("{e:#}")),
                "all_detected": all, "max_detection_us": f["max_detection_us"], "lost": run_lost,
                "stale_files": files.len(), "leftover_processes": procs.len(),
            }));
        }
        let report = json!({
            "seed": seed, "runs": self.runs, "duration_s": self.duration, "faults": faults,
            "failed_runs": failed, "all_detected": detected_all, "max_detection_us": max_detection_us,
            "samples_lost": lost, "stale_shared_memory": stale, "leftover_processes": leftover, "details": rows,
        });
        let path = root.join("soak.json");
        std::fs::write(&path, serde_json::to_string_pretty(&report)? + "\n")?;
        println!(
            "soak: {} runs ({} failed), {faults} faults, all detected: {detected_all}, max detection {:.1} ms, samples lost {lost}, stale shared memory {}, leftover processes {} (seed {seed}) -> {}",
            self.runs,
            failed,
            max_detection_us / 1e3,
            stale.len(),
            leftover.len(),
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
        if pid == std::process::id() || !ipc_types::link::process_running(pid) {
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
