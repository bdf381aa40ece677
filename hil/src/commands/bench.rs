//! `hil bench`: the latency benchmark on pinned cores, every comparison inside one run
//! (the host's speed drifts between minutes). Writes `bench.json`, `bench.md` and
//! `latency.png`, and says for each target whether it was reached.

use super::run::RunCommand;
use anyhow::{Context, Result};
use clap::{Args, Parser};
use hil::bench::{self, LatencyResult, RawWait, floor, hog::Hog, iceoryx_raw, uds};
use hil::{offline, runs};
use serde_json::{Value, json};
use std::path::{Path, PathBuf};

#[derive(Debug, Args)]
pub struct BenchCommand {
    /// Short runs (10 s real-time runs, 20 000 round trips) instead of 60 s and 200 000.
    #[arg(long)]
    pub quick: bool,
    /// Override the duration of every real-time run (s), e.g. for a smoke test.
    #[arg(long)]
    pub duration: Option<f64>,
    /// Override the round trips of the ping-pong baselines.
    #[arg(long)]
    pub round_trips: Option<usize>,
    /// Real-time rates to measure (Hz).
    #[arg(long, value_delimiter = ',', default_value = "1000,5000,10000")]
    pub rates: Vec<u32>,
    #[arg(long, default_value = "scenarios/two_link.toml")]
    pub scenario: PathBuf,
    #[arg(long, default_value = "smdob")]
    pub controller: String,
    /// Output directory (default: runs/bench-<date>-<time>-<pid>/).
    #[arg(long)]
    pub out: Option<PathBuf>,
}

#[derive(Parser)]
struct RunOnly {
    #[command(flatten)]
    run: RunCommand,
}

/// One three-process run of the real control loop, and what it measured.
struct LoopRun {
    name: String,
    wait: String,
    summary: Value,
    plant: Value,
    controller_cpu: f64,
}

impl LoopRun {
    fn json(&self) -> Value {
        let l = &self.plant["counters"]["latency_us"];
        json!({
            "wait": self.wait,
            "p50_us": l["p50"], "p99_us": l["p99"], "p999_us": l["p999"], "p9999_us": l["p9999"], "max_us": l["max"],
            "misses": self.plant["counters"]["deadline_misses"],
            "max_consecutive_misses": self.plant["counters"]["max_consecutive_misses"],
            "cycles": self.plant["cycles"],
            "overruns": self.plant["overruns"],
            "cpu_plant": self.plant["cpu_share"],
            "cpu_controller": self.controller_cpu,
            "lost": self.summary["recording"]["lost"],
            "realtime": self.plant["realtime"],
        })
    }

    fn curve(&self) -> Vec<(f64, f64)> {
        self.plant["latency_curve_us"]
            .as_array()
            .into_iter()
            .flatten()
            .filter_map(|p| Some((p[0].as_f64()?, p[1].as_f64()?)))
            .collect()
    }

    fn p(&self, key: &str) -> f64 {
        self.plant["counters"]["latency_us"][key]
            .as_f64()
            .unwrap_or(f64::NAN)
    }

    fn misses(&self) -> u64 {
        self.plant["counters"]["deadline_misses"]
            .as_u64()
            .unwrap_or(u64::MAX)
    }
}

fn read(path: &Path) -> Value {
    std::fs::read_to_string(path)
        .ok()
        .and_then(|t| serde_json::from_str(&t).ok())
        .unwrap_or(Value::Null)
}

impl BenchCommand {
    fn run_loop(&self, out: &Path, name: &str, extra: &[&str]) -> Result<LoopRun> {
        let dir = out.join(name);
        let mut args: Vec<String> = ["run", "--quiet", "--scenario"]
            .iter()
            .map(|s| s.to_string())
            .collect();
        args.push(self.scenario.to_string_lossy().into_owned());
        args.extend([
            "--controller".into(),
            self.controller.clone(),
            "--out".into(),
            dir.to_string_lossy().into_owned(),
        ]);
        args.extend(extra.iter().map(|s| s.to_string()));
        let command = RunOnly::try_parse_from(&args)
            .context("bench run arguments")?
            .run;
        eprintln!("bench: {name}: hil {}", args[1..].join(" "));
        command.run().with_context(|| format!("bench run {name}"))?;
        let controller_cpu = std::fs::read_dir(&dir)?
            .flatten()
            .filter(|e| {
                e.file_name()
                    .to_string_lossy()
                    .starts_with("controller_stats_")
            })
            .map(|e| read(&e.path())["cpu_share"].as_f64().unwrap_or(0.0))
            .fold(0.0, f64::max);
        let wait = extra
            .windows(2)
            .find(|w| w[0] == "--wait")
            .map_or("hybrid", |w| w[1])
            .to_string();
        Ok(LoopRun {
            name: name.to_string(),
            wait,
            summary: read(&dir.join("summary.json")),
            plant: read(&dir.join("plant_timing.json")),
            controller_cpu,
        })
    }

    pub fn execute(self) -> Result<()> {
        let duration = self
            .duration
            .unwrap_or(if self.quick { 10.0 } else { 60.0 });
        let n = self.round_trips.unwrap_or(if self.quick {
            bench::QUICK_ROUND_TRIPS
        } else {
            bench::ROUND_TRIPS
        });
        let out = runs::prepare_out_dir(&self.out.clone().unwrap_or_else(|| {
            PathBuf::from("runs").join(format!("bench-{}", runs::new_run_id()))
        }))?;
        let d = format!("{duration}");

        eprintln!("bench: baselines, {n} round trips each");
        let floor = floor::measure(n)?;
        let raw_spin = iceoryx_raw::measure(n, RawWait::Spin)?;
        let raw_event = iceoryx_raw::measure(n, RawWait::Event)?;
        let uds_raw = uds::measure(n)?;
        for r in [&floor, &raw_spin, &raw_event, &uds_raw] {
            eprintln!("bench: {}", r.summary_line());
        }

        // Lockstep: the three processes against the in-process runner, same scenario.
        let lockstep = self.run_loop(&out, "lockstep", &["--mode", "lockstep"])?;
        let scenario = scenario::Scenario::load(&self.scenario)?;
        let in_process = offline::run(&scenario, &self.controller, false)?;
        let in_process_cps = scenario.cycles() as f64 / in_process.loop_seconds;
        let lockstep_cps = lockstep.plant["cycles"].as_f64().unwrap_or(0.0)
            / lockstep.plant["wall_s"].as_f64().unwrap_or(f64::NAN);

        let mut realtime = Vec::new();
        for &rate in &self.rates {
            let r = rate.to_string();
            realtime.push((
                rate,
                self.run_loop(
                    &out,
                    &format!("realtime-{rate}"),
                    &["--rate", &r, "--duration", &d],
                )?,
            ));
        }
        let variants = [
            self.run_loop(
                &out,
                "realtime-1000-no-monitor",
                &["--duration", &d, "--no-monitor"],
            )?,
            self.run_loop(
                &out,
                "realtime-1000-spin",
                &["--duration", &d, "--wait", "spin"],
            )?,
            self.run_loop(
                &out,
                "realtime-1000-event",
                &["--duration", &d, "--wait", "event"],
            )?,
            {
                let _hog = Hog::start(2)?;
                self.run_loop(&out, "realtime-1000-hog", &["--duration", &d])?
            },
        ];
        let uds_rt = uds::control_loop(&self.scenario, &self.controller, 1000.0, duration, true)?;
        let uds_lockstep = uds::control_loop(
            &self.scenario,
            &self.controller,
            scenario.run.rate_hz,
            scenario.run.duration_s,
            false,
        )?;

        let machine = machine();
        let latency = |r: &LatencyResult| json!({"p50_us": r.p50_us, "p99_us": r.p99_us, "p999_us": r.p999_us, "p9999_us": r.p9999_us, "max_us": r.max_us, "samples": r.samples, "pinned": r.pinned, "notes": r.notes});
        let uds_loop_json = |u: &uds::UdsLoopResult| {
            json!({
                "wait": "blocking read", "p50_us": u.latency.p50_us, "p99_us": u.latency.p99_us, "p999_us": u.latency.p999_us,
                "p9999_us": u.latency.p9999_us, "max_us": u.latency.max_us, "misses": u.misses, "cycles": u.cycles,
                "overruns": u.overruns, "cpu_plant": u.plant_cpu_share, "cpu_controller": u.controller_cpu_share,
            })
        };
        let rt_json: serde_json::Map<String, Value> = realtime
            .iter()
            .map(|(rate, run)| (rate.to_string(), run.json()))
            .collect();
        let variants_json: serde_json::Map<String, Value> = variants
            .iter()
            .map(|v| (v.name.clone(), v.json()))
            .collect();
        let one_k = realtime
            .iter()
            .find(|(rate, _)| *rate == 1000)
            .map(|(_, r)| r);
        let ten_k = realtime
            .iter()
            .find(|(rate, _)| *rate == 10_000)
            .map(|(_, r)| r);

        // The targets of the issue, each with its verdict and numbers.
        let mut targets = Vec::new();
        let mut target = |name: &str, ok: bool, detail: String| {
            targets.push(json!({"target": name, "reached": ok, "detail": detail}))
        };
        if let Some(r) = one_k {
            target(
                "1 kHz p50 within 2x of raw iceoryx2 busy-poll",
                r.p("p50") <= 2.0 * raw_spin.p50_us,
                format!("{:.2} us vs 2 x {:.2} us", r.p("p50"), raw_spin.p50_us),
            );
            target(
                "1 kHz p99 below the Unix socket's p50",
                r.p("p99") < uds_raw.p50_us,
                format!("{:.2} us vs {:.2} us", r.p("p99"), uds_raw.p50_us),
            );
            target(
                "1 kHz p99.9 below the Unix socket's p99",
                r.p("p999") < uds_raw.p99_us,
                format!("{:.2} us vs {:.2} us", r.p("p999"), uds_raw.p99_us),
            );
            target(
                &format!("1 kHz zero misses over {duration} s with the monitor"),
                r.misses() == 0,
                format!(
                    "{} misses, {} plant overruns",
                    r.misses(),
                    r.plant["overruns"]
                ),
            );
            let (cp, cc) = (
                r.plant["cpu_share"].as_f64().unwrap_or(1.0),
                r.controller_cpu,
            );
            target(
                "plant and controller each below 15% of a core at 1 kHz (hybrid)",
                cp < 0.15 && cc < 0.15,
                format!("plant {:.1}%, controller {:.1}%", cp * 100.0, cc * 100.0),
            );
        }
        if let Some(r) = ten_k {
            target(
                &format!("10 kHz zero misses over {duration} s (pinned, SCHED_FIFO)"),
                r.misses() == 0,
                format!(
                    "{} misses, {} plant overruns",
                    r.misses(),
                    r.plant["overruns"]
                ),
            );
        }
        target(
            "lockstep at least 100 000 cycles/s with three processes",
            lockstep_cps >= 100_000.0,
            format!(
                "{lockstep_cps:.0} cycles/s ({:.0}% of in-process {in_process_cps:.0})",
                100.0 * lockstep_cps / in_process_cps
            ),
        );

        let report = json!({
            "machine": machine,
            "duration_s": duration,
            "round_trips": n,
            "floor": latency(&floor),
            "iceoryx2_raw": latency(&raw_spin),
            "iceoryx2_event": latency(&raw_event),
            "uds_raw": latency(&uds_raw),
            "realtime": rt_json,
            "variants": variants_json,
            "uds": {"1000": uds_loop_json(&uds_rt), "lockstep_cycles_per_s": uds_lockstep.cycles_per_s},
            "lockstep": {"cycles_per_s": lockstep_cps, "in_process_cycles_per_s": in_process_cps, "ratio": lockstep_cps / in_process_cps},
            "targets": targets,
        });
        std::fs::write(
            out.join("bench.json"),
            serde_json::to_string_pretty(&report)? + "\n",
        )?;

        let mut curves: Vec<(String, Vec<(f64, f64)>)> = vec![
            ("shared cache line (floor)".into(), floor.curve.clone()),
            ("iceoryx2 raw, busy-poll".into(), raw_spin.curve.clone()),
            ("iceoryx2 raw, event".into(), raw_event.curve.clone()),
            ("Unix socket raw".into(), uds_raw.curve.clone()),
            (
                "UDS control loop 1 kHz".into(),
                uds_rt.latency.curve.clone(),
            ),
        ];
        for (rate, run) in &realtime {
            curves.push((
                format!("hil loop {} kHz", *rate as f64 / 1000.0),
                run.curve(),
            ));
        }
        let series: Vec<(&str, Vec<(f64, f64)>)> = curves
            .iter()
            .map(|(n, c)| (n.as_str(), c.clone()))
            .collect();
        monitor::plot_latency(
            &series,
            &out.join("latency.png"),
            "round trip state -> torque, two pinned cores",
        )?;
        let md = markdown(&report);
        std::fs::write(out.join("bench.md"), &md)?;
        println!("{md}");
        println!("results: {}", out.display());
        Ok(())
    }
}

fn machine() -> Value {
    let cpu = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|t| {
            t.lines()
                .find(|l| l.starts_with("model name"))
                .map(|l| l.split(':').nth(1).unwrap_or("").trim().to_string())
        })
        .unwrap_or_else(|| "unknown".into());
    let kernel = std::fs::read_to_string("/proc/sys/kernel/osrelease")
        .map(|s| s.trim().to_string())
        .unwrap_or_default();
    json!({"cpu": cpu, "cores": ipc_types::realtime::online_cpus(), "kernel": kernel})
}

fn f(v: &Value) -> String {
    match v.as_f64() {
        Some(x) if x.abs() >= 100.0 => format!("{x:.0}"),
        Some(x) => format!("{x:.2}"),
        None => v.to_string(),
    }
}

fn markdown(r: &Value) -> String {
    let mut md = format!(
        "# hil bench\n\nMachine: {} ({} cores, kernel {}). Real-time runs of {} s; ping-pongs of {} round trips; two-link SMDOB.\n\n",
        r["machine"]["cpu"].as_str().unwrap_or(""),
        r["machine"]["cores"],
        r["machine"]["kernel"].as_str().unwrap_or(""),
        r["duration_s"],
        r["round_trips"]
    );
    md += "## Round trip, two processes pinned to cores 0 and 1 (us)\n\n| method | p50 | p99 | p99.9 | p99.99 | max |\n|---|---:|---:|---:|---:|---:|\n";
    for (name, key) in [
        ("shared cache line (floor)", "floor"),
        ("iceoryx2 raw, busy-poll", "iceoryx2_raw"),
        ("iceoryx2 raw, event wake-up", "iceoryx2_event"),
        ("Unix socket, blocking reads", "uds_raw"),
    ] {
        let x = &r[key];
        md += &format!(
            "| {name} | {} | {} | {} | {} | {} |\n",
            f(&x["p50_us"]),
            f(&x["p99_us"]),
            f(&x["p999_us"]),
            f(&x["p9999_us"]),
            f(&x["max_us"])
        );
    }
    md += "\n## The control loop (plant -> controller -> plant), state sent -> torque received (us)\n\n| run | wait | p50 | p99 | p99.9 | p99.99 | max | misses | cycles | plant overruns | CPU plant | CPU controller |\n|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n";
    let mut rows: Vec<(String, &Value)> = Vec::new();
    for (rate, v) in r["realtime"].as_object().into_iter().flatten() {
        rows.push((format!("hil {rate} Hz"), v));
    }
    for (name, v) in r["variants"].as_object().into_iter().flatten() {
        rows.push((format!("hil {name}"), v));
    }
    rows.push(("Unix socket loop 1000 Hz".into(), &r["uds"]["1000"]));
    for (name, x) in rows {
        md += &format!(
            "| {name} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {:.1}% | {:.1}% |\n",
            x["wait"].as_str().unwrap_or(""),
            f(&x["p50_us"]),
            f(&x["p99_us"]),
            f(&x["p999_us"]),
            f(&x["p9999_us"]),
            f(&x["max_us"]),
            x["misses"],
            x["cycles"],
            x["overruns"],
            x["cpu_plant"].as_f64().unwrap_or(0.0) * 100.0,
            x["cpu_controller"].as_f64().unwrap_or(0.0) * 100.0
        );
    }
    md += &format!(
        "\n## Lockstep\n\nThree processes: {:.0} cycles/s; in-process runner: {:.0} cycles/s (ratio {:.2}); Unix socket loop: {:.0} cycles/s.\n\n## Targets\n\n| target | reached | numbers |\n|---|---|---|\n",
        r["lockstep"]["cycles_per_s"].as_f64().unwrap_or(0.0),
        r["lockstep"]["in_process_cycles_per_s"]
            .as_f64()
            .unwrap_or(0.0),
        r["lockstep"]["ratio"].as_f64().unwrap_or(0.0),
        r["uds"]["lockstep_cycles_per_s"].as_f64().unwrap_or(0.0)
    );
    for t in r["targets"].as_array().into_iter().flatten() {
        md += &format!(
            "| {} | {} | {} |\n",
            t["target"].as_str().unwrap_or(""),
            if t["reached"] == true {
                "yes"
            } else {
                "**no**"
            },
            t["detail"].as_str().unwrap_or("")
        );
    }
    md += "\nPlant overruns are ticks the plant itself reached more than a period late (the VM was descheduled): a deadline miss that no transport can avoid.\n";
    md
}
