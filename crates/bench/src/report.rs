//! The benchmark's results, typed: `bench.json` (every number), `bench.md` (the tables
//! and the targets' verdicts) and `latency.png` (the latency curves).
//!
//! - [`targets`]: the targets as data, judged and rendered by one function;
//! - `tables`: the Markdown tables of the latencies and the lockstep rates;
//! - `host_tables`: the real-time rows against the host's floor, by cause of miss.

mod host_tables;
mod tables;
pub mod targets;

use crate::LatencyResult;
use crate::host::{HostFloor, HostWindow};
use crate::loops::LoopResult;
use crate::suite::BenchOptions;
use anyhow::{Context, Result};
use runtime::realtime::RealtimeReport;
use runtime::reports::PlantTiming;
use runtime::timing::MissCauses;
use runtime::wait::WaitStrategy;
use serde::ser::SerializeMap;
use serde::{Serialize, Serializer};
use std::collections::BTreeMap;
use std::path::Path;

/// The machine the numbers come from.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Machine {
    pub cpu: String,
    pub cores: usize,
    pub kernel: String,
}

impl Machine {
    pub fn current() -> Machine {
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
        Machine {
            cpu,
            cores: runtime::realtime::online_cpus(),
            kernel,
        }
    }
}

/// One three-process run (plant, controller, monitor) through the supervisor.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ProcessRun {
    pub name: String,
    pub wait: WaitStrategy,
    /// Round trip per on-time cycle: state sent -> its torque seen by the plant (both
    /// hops, like a ping-pong baseline and a cyclictest wake-up chain).
    pub p50_us: f64,
    pub p99_us: f64,
    pub p999_us: f64,
    pub p9999_us: f64,
    pub max_us: f64,
    /// State sent -> torque sent (what the physics sees: the split instant), p50 / p99.
    pub send_to_send_p50_us: f64,
    pub send_to_send_p99_us: f64,
    /// The round trip's parts (state hop, the controller's answer, torque hop).
    pub hops_us: Option<runtime::timing::HopsUs>,
    pub misses: u64,
    pub max_consecutive_misses: u64,
    pub cycles: u64,
    pub overruns: u64,
    pub wall_s: f64,
    pub cpu_plant: f64,
    pub cpu_controller: f64,
    /// Samples the monitor lost.
    pub lost: u64,
    pub realtime: RealtimeReport,
    pub latency_curve_us: Vec<(f64, f64)>,
    pub misses_by_cause: MissCauses,
    /// The host's floor beside the run.
    #[serde(flatten)]
    pub host: HostFloor,
    /// Cycles the monitor recorded (every cycle, when it ran and lost none).
    pub recorded: u64,
}

impl ProcessRun {
    /// Sets the host's floor measured around this run.
    pub fn with_host_floor(mut self, host: &HostWindow) -> ProcessRun {
        self.host = self.host.with_window(host, self.wall_s);
        self
    }

    pub fn new(
        name: &str,
        wait: WaitStrategy,
        plant: &PlantTiming,
        cpu_controller: f64,
        (recorded, lost): (u64, u64),
    ) -> ProcessRun {
        let (l, s) = (plant.counters.round_trip_us, plant.counters.latency_us);
        let at = |f: fn(&runtime::timing::LatencyUs) -> f64| l.as_ref().map_or(f64::NAN, f);
        let send = |f: fn(&runtime::timing::LatencyUs) -> f64| s.as_ref().map_or(f64::NAN, f);
        ProcessRun {
            name: name.to_string(),
            wait,
            p50_us: at(|l| l.p50),
            p99_us: at(|l| l.p99),
            p999_us: at(|l| l.p999),
            p9999_us: at(|l| l.p9999),
            max_us: at(|l| l.max),
            send_to_send_p50_us: send(|l| l.p50),
            send_to_send_p99_us: send(|l| l.p99),
            hops_us: plant.counters.hops_us,
            misses: plant.counters.deadline_misses,
            max_consecutive_misses: plant.counters.max_consecutive_misses,
            cycles: plant.cycles,
            overruns: plant.overruns,
            wall_s: plant.wall_s,
            cpu_plant: plant.cpu_share,
            cpu_controller,
            lost,
            realtime: plant.realtime.clone(),
            latency_curve_us: plant.round_trip_curve_us.clone(),
            misses_by_cause: plant.counters.misses_by_cause,
            host: HostFloor::from_miss_streaks(&crate::periodic::miss_streaks_ns(&plant.events)),
            recorded,
        }
    }
}

/// The loop in lockstep over each transport (cycles per second).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Lockstep {
    /// The median of the three-process runs, the monitor recording every cycle.
    pub three_processes_cycles_per_s: f64,
    /// Each three-process run's cycles/s.
    pub three_processes_runs: Vec<f64>,
    /// The median of the same loop's runs without a monitor, and each run's.
    pub no_monitor_cycles_per_s: f64,
    pub no_monitor_runs: Vec<f64>,
    /// Cycles of the three-process runs, and those their monitor recorded and lost.
    pub cycles: u64,
    pub recorded: u64,
    pub lost: u64,
    /// Plant and controller threads over iceoryx2 `local`.
    pub threads_cycles_per_s: f64,
    pub uds_cycles_per_s: f64,
    /// Direct calls in one thread: the loop without IPC.
    pub in_process_cycles_per_s: f64,
}

/// The host's floor: the tools, and the windows measured around each real-time run
/// (keyed by run name).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct HostGroup {
    /// cyclictest's version, or how to install it.
    pub cyclictest: String,
    /// stress-ng's version, or how to install it (its variant is left out without it).
    pub stress_ng: String,
    /// The host's real-time settings (preemption model, isolated cores, ...), read once.
    pub settings: Vec<crate::settings::Setting>,
    pub windows: BTreeMap<String, HostWindow>,
}

impl HostGroup {
    pub fn new() -> HostGroup {
        let either = |r: Result<String, String>| r.unwrap_or_else(|e| e);
        HostGroup {
            cyclictest: either(crate::host::cyclictest_version()),
            stress_ng: either(crate::hog::StressNg::version()),
            settings: crate::settings::check(Path::new("/"), &crate::host::CORES),
            windows: BTreeMap::new(),
        }
    }
}

impl Default for HostGroup {
    fn default() -> Self {
        HostGroup::new()
    }
}

/// One of the bench's targets (docs/REALTIME.md), with its verdict and its numbers.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Target {
    pub target: String,
    /// `None`: not measured (a tool was missing).
    pub reached: Option<bool>,
    pub detail: String,
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct BenchReport {
    pub machine: Machine,
    pub duration_s: f64,
    pub round_trips: usize,
    pub floor: LatencyResult,
    pub iceoryx2_raw: LatencyResult,
    pub iceoryx2_event: LatencyResult,
    pub uds_raw: LatencyResult,
    pub lockstep: Lockstep,
    /// The three-process loop at each rate, keyed by rate.
    #[serde(serialize_with = "by_rate")]
    pub realtime: Vec<ProcessRun>,
    /// At 1 kHz: without the monitor, with each wait, under a CPU hog; keyed by name.
    #[serde(serialize_with = "by_name")]
    pub variants: Vec<ProcessRun>,
    /// The same loop at 1 kHz over the other transports, keyed by transport.
    #[serde(serialize_with = "by_transport")]
    pub transports: Vec<LoopResult>,
    pub host: HostGroup,
    pub targets: Vec<Target>,
}

fn keyed<S: Serializer, T: Serialize>(
    items: &[T],
    key: impl Fn(&T) -> String,
    s: S,
) -> Result<S::Ok, S::Error> {
    let mut map = s.serialize_map(Some(items.len()))?;
    for item in items {
        map.serialize_entry(&key(item), item)?;
    }
    map.end()
}

fn by_rate<S: Serializer>(runs: &[ProcessRun], s: S) -> Result<S::Ok, S::Error> {
    keyed(
        runs,
        |r| r.name.trim_start_matches("realtime-").to_string(),
        s,
    )
}

fn by_name<S: Serializer>(runs: &[ProcessRun], s: S) -> Result<S::Ok, S::Error> {
    keyed(runs, |r| r.name.clone(), s)
}

fn by_transport<S: Serializer>(loops: &[LoopResult], s: S) -> Result<S::Ok, S::Error> {
    keyed(loops, |l| l.transport.clone(), s)
}

impl BenchReport {
    pub fn new(
        opts: &BenchOptions,
        baselines: Vec<LatencyResult>,
        lockstep: Lockstep,
        realtime: Vec<ProcessRun>,
        variants: Vec<ProcessRun>,
        transports: Vec<LoopResult>,
        host: HostGroup,
    ) -> BenchReport {
        let [floor, iceoryx2_raw, iceoryx2_event, uds_raw]: [LatencyResult; 4] = baselines
            .try_into()
            .expect("four baselines: floor, iceoryx2 spin, iceoryx2 event, socket");
        let mut report = BenchReport {
            machine: Machine::current(),
            duration_s: opts.duration_s,
            round_trips: opts.round_trips,
            floor,
            iceoryx2_raw,
            iceoryx2_event,
            uds_raw,
            lockstep,
            realtime,
            variants,
            transports,
            host,
            targets: Vec::new(),
        };
        report.targets = report.judge();
        report
    }

    fn at_rate(&self, rate: u32) -> Option<&ProcessRun> {
        self.realtime
            .iter()
            .find(|r| r.name == format!("realtime-{rate}"))
    }

    /// The host's floor around the run called `name`.
    fn window(&self, name: &str) -> Option<&HostWindow> {
        self.host.windows.get(name)
    }

    /// `bench.json`, `bench.md` and `latency.png` into `out`.
    pub fn write(&self, out: &Path) -> Result<()> {
        runtime::reports::write_json(&out.join("bench.json"), self)?;
        let md = self.markdown();
        runtime::out_file::write_replacing(&out.join("bench.md"), md.as_bytes())
            .context("cannot write bench.md")?;
        let mut curves: Vec<(String, Vec<(f64, f64)>)> = vec![
            ("shared cache line (floor)".into(), self.floor.curve.clone()),
            (
                "iceoryx2 raw, busy-poll".into(),
                self.iceoryx2_raw.curve.clone(),
            ),
            (
                "iceoryx2 raw, event".into(),
                self.iceoryx2_event.curve.clone(),
            ),
            ("Unix socket raw".into(), self.uds_raw.curve.clone()),
        ];
        for t in &self.transports {
            curves.push((
                format!("{} loop 1 kHz", t.transport),
                t.latency.curve.clone(),
            ));
        }
        for r in &self.realtime {
            curves.push((format!("hil {}", r.name), r.latency_curve_us.clone()));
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
        Ok(())
    }
}

#[cfg(test)]
mod tests;
