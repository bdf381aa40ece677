//! The benchmark's results, typed: `bench.json` (every number), `bench.md` (the tables
//! and the targets' verdicts) and `latency.png` (the latency curves).

use crate::LatencyResult;
use crate::host::{Expected, HostWindow};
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
    pub fn this() -> Machine {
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
    pub host: Expected,
    /// Cycles the monitor recorded (every cycle, when it ran and lost none).
    pub recorded: u64,
}

impl ProcessRun {
    /// Sets the host's floor measured around this run.
    pub fn beside(mut self, host: &HostWindow) -> ProcessRun {
        self.host = self.host.beside(host, self.wall_s);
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
            host: Expected::of_streaks(&crate::periodic::miss_streaks_ns(&plant.events)),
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

/// A target of the issues, with its verdict and the numbers behind it.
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
            machine: Machine::this(),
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

    /// The targets, each with its verdict.
    fn judge(&self) -> Vec<Target> {
        let mut targets = Vec::new();
        let mut target = |name: String, reached: Option<bool>, detail: String| {
            targets.push(Target {
                target: name,
                reached,
                detail,
            })
        };
        let not_measured = || format!("not measured: {}", self.host.cyclictest);
        let d = self.duration_s;
        let raw = &self.iceoryx2_raw;
        if let Some(r) = self.at_rate(1000) {
            if let Some(passed) = r.host.deadlines_passed {
                target(
                    format!(
                        "1 kHz misses over {d} s within the deadlines cyclictest's late wake-ups passed"
                    ),
                    Some(r.misses <= passed),
                    format!(
                        "{} misses vs {passed} deadlines passed by cyclictest's wake-ups later than 1 ms (it skips the periods a stall covers; the loop runs each)",
                        r.misses
                    ),
                );
            }
            if let (Some(scaled), Some(steal)) = (r.host.deadlines_at_run_steal, r.host.steal) {
                target(
                    format!(
                        "1 kHz misses over {d} s within cyclictest's deadlines passed, at the host's steal during the run"
                    ),
                    Some(r.misses as f64 <= scaled),
                    format!(
                        "{} misses vs {scaled:.0}: {} deadlines passed beside it while the host stole {:.0} ms of the two cores, {:.0} ms during the run",
                        r.misses,
                        r.host.deadlines_passed.unwrap_or(0),
                        steal.cyclictest_ms,
                        steal.run_ms
                    ),
                );
            }
            match r.host.misses {
                Some(expected) => target(
                    format!("1 kHz misses over {d} s with the monitor within the host's expected"),
                    Some(r.misses <= expected),
                    format!(
                        "{} misses vs {expected} cyclictest wake-ups later than 1 ms beside it (probe: {:.0} gaps)",
                        r.misses,
                        r.host.probe_gaps.unwrap_or(0.0)
                    ),
                ),
                None => target(
                    "1 kHz misses within the host's expected".into(),
                    None,
                    not_measured(),
                ),
            }
            let causes = &r.misses_by_cause;
            let classified = causes.classified();
            target(
                "every 1 kHz miss classified".into(),
                Some(classified == r.misses),
                format!("{classified} of {} misses: {}", r.misses, causes.describe()),
            );
            let window = self.window(&r.name);
            for (name, pick, factor, ours) in [
                (
                    "1 kHz p99.9 within cyclictest's p99.9 (same cores, same run)",
                    (|c: &crate::host::CyclictestRun| c.p999_us) as fn(&_) -> f64,
                    1.0,
                    r.p999_us,
                ),
                (
                    "1 kHz p99 within half of cyclictest's p99",
                    |c| c.p99_us,
                    0.5,
                    r.p99_us,
                ),
            ] {
                match window.and_then(|w| w.cyclictest_us(pick)) {
                    Some(host) => target(
                        name.into(),
                        Some(ours <= factor * host),
                        format!("{ours:.2} us vs {factor} x {host:.2} us"),
                    ),
                    None => target(name.into(), None, not_measured()),
                }
            }
            if let Some(floor) = r.host.pause_floor {
                // Beyond the probe's grid, any p99 is within what the pauses impose.
                let allowed = floor
                    .p99_independent_us
                    .map_or(f64::INFINITY, |x| r.p50_us + x);
                target(
                    "1 kHz p99 within p50 + what the host's pauses alone impose at p99".into(),
                    Some(r.p99_us <= allowed),
                    format!(
                        "{:.2} us vs {:.2} + {} us (the probe's pause floor beside it)",
                        r.p99_us,
                        r.p50_us,
                        floor.p99_range()
                    ),
                );
            }
            target(
                "1 kHz p50 within 2x of raw iceoryx2 busy-poll".into(),
                Some(r.p50_us <= 2.0 * raw.p50_us),
                format!("{:.2} us vs 2 x {:.2} us", r.p50_us, raw.p50_us),
            );
            target(
                "1 kHz p99 below the Unix socket's p50".into(),
                Some(r.p99_us < self.uds_raw.p50_us),
                format!("{:.2} us vs {:.2} us", r.p99_us, self.uds_raw.p50_us),
            );
            target(
                "1 kHz p99.9 below the Unix socket's p99".into(),
                Some(r.p999_us < self.uds_raw.p99_us),
                format!("{:.2} us vs {:.2} us", r.p999_us, self.uds_raw.p99_us),
            );
            target(
                "plant and controller each below 15% of a core at 1 kHz (hybrid)".into(),
                Some(r.cpu_plant < 0.15 && r.cpu_controller < 0.15),
                format!(
                    "plant {:.1}%, controller {:.1}%",
                    r.cpu_plant * 100.0,
                    r.cpu_controller * 100.0
                ),
            );
        }
        if let Some(r) = self.at_rate(10_000) {
            let cpu = format!(
                "plant {:.1}%, controller {:.1}%",
                r.cpu_plant * 100.0,
                r.cpu_controller * 100.0
            );
            match r.host.misses {
                Some(expected) => target(
                    format!("10 kHz misses over {d} s within 1.5x the host's expected"),
                    Some(r.misses as f64 <= 1.5 * expected as f64),
                    format!(
                        "{} misses vs 1.5 x {expected} cyclictest wake-ups later than 100 us",
                        r.misses
                    ),
                ),
                None => target(
                    "10 kHz misses within 1.5x the host's expected".into(),
                    None,
                    not_measured(),
                ),
            }
            target(
                "plant and controller each below 70% of a core at 10 kHz".into(),
                Some(r.cpu_plant < 0.7 && r.cpu_controller < 0.7),
                cpu,
            );
        }
        for adaptive in &self.realtime {
            let fixed_name = format!("{}-fixed-margin", adaptive.name);
            let Some(fixed) = self.variants.iter().find(|v| v.name == fixed_name) else {
                continue;
            };
            let cpu = |r: &ProcessRun| r.cpu_plant + r.cpu_controller;
            let slack = adaptive.host.misses.unwrap_or(0);
            target(
                format!(
                    "{}: adaptive margins cost less CPU than fixed, with no more misses than fixed + the host's expected",
                    adaptive.name
                ),
                Some(cpu(adaptive) < cpu(fixed) && adaptive.misses <= fixed.misses + slack),
                format!(
                    "CPU {:.1}% vs {:.1}% (plant + controller), misses {} vs {} (+{slack})",
                    cpu(adaptive) * 100.0,
                    cpu(fixed) * 100.0,
                    adaptive.misses,
                    fixed.misses
                ),
            );
        }
        let l = &self.lockstep;
        let raw_rate = 1e6 / raw.p50_us.max(1e-9);
        target(
            "lockstep, three processes, at least 0.5x the raw busy-poll round-trip rate".into(),
            Some(l.three_processes_cycles_per_s >= 0.5 * raw_rate),
            format!(
                "{:.0} cycles/s (median of {}) vs 0.5 x {raw_rate:.0} (1 / {:.2} us); \
                 without the monitor {:.0}",
                l.three_processes_cycles_per_s,
                l.three_processes_runs.len(),
                raw.p50_us,
                l.no_monitor_cycles_per_s
            ),
        );
        target(
            "lockstep at least 100 000 cycles/s with three processes".into(),
            Some(l.three_processes_cycles_per_s >= 100_000.0),
            format!(
                "{:.0} cycles/s ({:.0}% of in-process {:.0})",
                l.three_processes_cycles_per_s,
                100.0 * l.three_processes_cycles_per_s / l.in_process_cycles_per_s,
                l.in_process_cycles_per_s
            ),
        );
        target(
            "lockstep: the monitor recorded every cycle".into(),
            Some(l.recorded == l.cycles && l.lost == 0),
            format!("{} of {} cycles, {} lost", l.recorded, l.cycles, l.lost),
        );
        targets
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

    /// The tables and verdicts as Markdown.
    pub fn markdown(&self) -> String {
        let m = &self.machine;
        let mut md = format!(
            "# hil bench\n\nMachine: {} ({} cores, kernel {}). Real-time runs of {} s; \
             ping-pongs of {} round trips; two-link SMDOB.\n\n",
            m.cpu, m.cores, m.kernel, self.duration_s, self.round_trips
        );
        md += "## Round trip, two processes pinned to cores 0 and 1 (us)\n\n\
               | method | p50 | p99 | p99.9 | p99.99 | max |\n|---|---:|---:|---:|---:|---:|\n";
        for (name, x) in [
            ("shared cache line (floor)", &self.floor),
            ("iceoryx2 raw, busy-poll", &self.iceoryx2_raw),
            ("iceoryx2 raw, event wake-up", &self.iceoryx2_event),
            ("Unix socket, blocking reads", &self.uds_raw),
        ] {
            md += &format!(
                "| {name} | {} | {} | {} | {} | {} |\n",
                f(x.p50_us),
                f(x.p99_us),
                f(x.p999_us),
                f(x.p9999_us),
                f(x.max_us)
            );
        }
        md += "\n## The control loop (plant -> controller -> plant), round trip: state sent -> \
               torque seen by the plant (us); send-to-send p50: state sent -> torque sent\n\n\
               | run | wait | p50 | p99 | p99.9 | p99.99 | max | send-to-send p50 | misses | \
               cycles | plant overruns | CPU plant | CPU controller |\n\
               |---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n";
        for r in self.realtime.iter().chain(&self.variants) {
            md += &format!(
                "| hil {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {:.1}% | {:.1}% |\n",
                r.name,
                r.wait,
                f(r.p50_us),
                f(r.p99_us),
                f(r.p999_us),
                f(r.p9999_us),
                f(r.max_us),
                f(r.send_to_send_p50_us),
                r.misses,
                r.cycles,
                r.overruns,
                r.cpu_plant * 100.0,
                r.cpu_controller * 100.0
            );
        }
        for t in &self.transports {
            let l = &t.latency;
            md += &format!(
                "| {} loop, 1 kHz, no monitor | - | {} | {} | {} | {} | {} | - | {} | {} | {} | {:.1}% | {:.1}% |\n",
                t.transport,
                f(l.p50_us),
                f(l.p99_us),
                f(l.p999_us),
                f(l.p9999_us),
                f(l.max_us),
                t.misses,
                t.cycles,
                t.overruns,
                t.plant_cpu_share * 100.0,
                t.controller_cpu_share * 100.0
            );
        }
        md += "\n## The round trip by hop, p50 / p99 (us): state sent -> received by the \
               controller, -> torque sent, -> seen by the plant\n\n\
               | run | state hop | answer | torque hop |\n|---|---:|---:|---:|\n";
        for r in self.rows() {
            if let Some(h) = &r.hops {
                let pair = |l: &runtime::timing::LatencyUs| format!("{} / {}", f(l.p50), f(l.p99));
                md += &format!(
                    "| {} | {} | {} | {} |\n",
                    r.name,
                    pair(&h.state_hop),
                    pair(&h.answer),
                    pair(&h.torque_hop)
                );
            }
        }
        md += &self.host_markdown();
        let l = &self.lockstep;
        let runs = |r: &[f64]| {
            r.iter()
                .map(|v| format!("{v:.0}"))
                .collect::<Vec<_>>()
                .join(", ")
        };
        md += &format!(
            "\n## Lockstep (cycles/s)\n\n| three processes | without the monitor | two threads \
             (iceoryx2 local) | Unix socket | in-process |\n|---:|---:|---:|---:|---:|\n\
             | {:.0} | {:.0} | {:.0} | {:.0} | {:.0} |\n\nThree processes: the median of \
             {} runs ({}); without the monitor: the median of {} ({}).\n",
            l.three_processes_cycles_per_s,
            l.no_monitor_cycles_per_s,
            l.threads_cycles_per_s,
            l.uds_cycles_per_s,
            l.in_process_cycles_per_s,
            l.three_processes_runs.len(),
            runs(&l.three_processes_runs),
            l.no_monitor_runs.len(),
            runs(&l.no_monitor_runs)
        );
        md += "\n## Targets\n\n| target | reached | numbers |\n|---|---|---|\n";
        for t in &self.targets {
            md += &format!(
                "| {} | {} | {} |\n",
                t.target,
                match t.reached {
                    Some(true) => "yes",
                    Some(false) => "**no**",
                    None => "not measured",
                },
                t.detail
            );
        }
        md += "\nPlant overruns are ticks the plant itself reached more than a period late \
               (the VM was descheduled): a deadline miss that no transport can avoid.\n";
        md
    }
}

impl BenchReport {
    /// Every real-time row with its host floor and its misses by cause.
    fn rows(&self) -> Vec<Row<'_>> {
        let runs = self.realtime.iter().chain(&self.variants).map(|r| Row {
            name: format!("hil {}", r.name),
            key: r.name.clone(),
            latency: [r.p50_us, r.p99_us, r.p999_us, r.max_us],
            misses: r.misses,
            causes: &r.misses_by_cause,
            hops: r.hops_us,
            host: r.host,
        });
        let loops = self.transports.iter().map(|t| Row {
            name: format!("{} loop, no monitor", t.transport),
            key: format!("{}-loop-1000", t.transport),
            latency: [
                t.latency.p50_us,
                t.latency.p99_us,
                t.latency.p999_us,
                t.latency.max_us,
            ],
            misses: t.misses,
            causes: &t.misses_by_cause,
            hops: t.hops_us,
            host: t.host,
        });
        runs.chain(loops).collect()
    }

    /// The loop beside cyclictest and the probe, and every miss by cause.
    fn host_markdown(&self) -> String {
        let mut md = format!(
            "\n## Real time against the host's floor\n\ncyclictest ({}) on the same cores at the \
             loop's period, half the run's length right before it and half right after; the \
             clock-gap probe (pinned SCHED_FIFO spin, resting a tenth of the time) beside it, scaled to the run's length. \
             Latencies in us; the loop's are state sent -> torque seen (two hops), \
             cyclictest's one timer wake-up.\n\n\
             The pause floor is what the host's pauses alone add to a round trip at p99, \
             from the probe: the range runs from pauses of both cores at once to \
             independent ones.\n\n\
             Deadlines passed: the deadlines cyclictest's late wake-ups passed (a stall \
             of 62 periods is one late wake-up to cyclictest, which skips the periods it \
             covered, and 62 misses to a loop that runs every period).\n\n\
             Steal: the time the host's own clock says it took from the two cores (the \
             guest kernel's steal time), during cyclictest's windows and during the run; \
             at the run's steal: the deadlines passed scaled by the two.\n\n\
             | run | loop p50 | p99 | p99.9 | max | misses | host expected | deadlines \
             passed | steal ms beside / run | at the run's steal | probe gaps | pause floor p99 \
             | cyclictest p50 | p99 | p99.9 | max |\n\
             |---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n",
            self.host.cyclictest
        );
        let or_dash = |x: Option<String>| x.unwrap_or_else(|| "-".into());
        for row in self.rows() {
            let w = self.window(&row.key);
            let ct = |pick: fn(&crate::host::CyclictestRun) -> f64| {
                or_dash(w.and_then(|w| w.cyclictest_us(pick)).map(f))
            };
            let [p50, p99, p999, max] = row.latency.map(f);
            md += &format!(
                "| {} | {p50} | {p99} | {p999} | {max} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |\n",
                row.name,
                row.misses,
                or_dash(row.host.misses.map(|e| e.to_string())),
                or_dash(row.host.deadlines_passed.map(|e| e.to_string())),
                or_dash(
                    row.host
                        .steal
                        .map(|s| format!("{:.0} / {:.0}", s.cyclictest_ms, s.run_ms))
                ),
                or_dash(row.host.deadlines_at_run_steal.map(|e| format!("{e:.0}"))),
                or_dash(row.host.probe_gaps.map(|p| format!("{p:.0}"))),
                or_dash(row.host.pause_floor.map(|p| p.p99_range())),
                ct(|c| c.p50_us),
                ct(|c| c.p99_us),
                ct(|c| c.p999_us),
                ct(|c| c.max_us),
            );
        }
        md += &self.periodic_markdown();
        md += &self.settings_markdown();
        md += "\n### Every miss by cause\n\nThe last column: how many of the run's streaks \
               of misses began within 6 % of a period around one phase of it, for the longest \
               period of 10 ms to 1 s they bunch at (at random about 6 % would; `-`: no period, \
               or fewer than 20 streaks).\n\n| run | misses | controller woke late | \
               controller computed late | torque seen late | controller silent | plant late \
               at the tick | with a host stall | miss streaks at one phase |\n\
               |---|---:|---:|---:|---:|---:|---:|---:|---:|\n";
        for row in self.rows() {
            let c = row.causes;
            let periodic = row.host.periodic_misses.map_or("-".into(), |p| {
                format!(
                    "{} of {} ({} ms period)",
                    p.in_window, p.stalls, p.period_ms
                )
            });
            md += &format!(
                "| {} | {} | {} | {} | {} | {} | {} | {} | {periodic} |\n",
                row.name,
                row.misses,
                c.controller_woke_late,
                c.controller_computed_late,
                c.torque_seen_late,
                c.controller_silent,
                c.plant_late_at_tick,
                c.with_host_stall
            );
        }
        md
    }
}

impl BenchReport {
    /// Whether the probes found the host's stalls bunched at one phase of a period.
    fn periodic_markdown(&self) -> String {
        let probes: Vec<_> = self
            .host
            .windows
            .values()
            .flat_map(|w| [&w.probe_before, &w.probe_after])
            .collect();
        let found: Vec<_> = probes.iter().filter_map(|p| p.periodic_stalls).collect();
        if found.is_empty() {
            return format!(
                "\nThe probes' stalls kept to no period in any of their {} windows.\n",
                probes.len()
            );
        }
        let mut periods: Vec<String> = found.iter().map(|p| p.period_ms.to_string()).collect();
        periods.sort();
        periods.dedup();
        let (lo, hi) = found
            .iter()
            .map(|p| p.share() * 100.0)
            .fold((f64::INFINITY, 0.0f64), |(l, h), s| (l.min(s), h.max(s)));
        format!(
            "\nThe probes' stalls kept to one phase of a period in {} of their {} windows \
             (period {} ms; {lo:.0}-{hi:.0} % of the stalls within 6 % of the period around \
             one phase, where 6 % would be chance): the host stalls every vCPU at once, on \
             its own clock.\n",
            found.len(),
            probes.len(),
            periods.join(", "),
        )
    }

    /// What this host has of a real-time host's settings.
    fn settings_markdown(&self) -> String {
        let settings = &self.host.settings;
        let off = settings.iter().filter(|s| s.ok == Some(false)).count();
        let checked = settings.iter().filter(|s| s.ok.is_some()).count();
        let mut md = format!(
            "\n### The host's real-time settings\n\n{off} of the {checked} checked settings \
             are not those of a real-time host (docs/REALTIME.md, \"Making a host better\"); \
             the rows above are judged against the floor measured beside them.\n\n\
             | setting | this host | a real-time host | as wanted |\n|---|---|---|---|\n"
        );
        for s in settings {
            let ok = match s.ok {
                Some(true) => "yes",
                Some(false) => "**no**",
                None => "-",
            };
            md += &format!("| {} | {} | {} | {ok} |\n", s.setting, s.found, s.wanted);
        }
        md
    }
}

/// A real-time row of the tables.
struct Row<'a> {
    name: String,
    /// Its host window's key.
    key: String,
    /// p50, p99, p99.9, max (us).
    latency: [f64; 4],
    misses: u64,
    causes: &'a MissCauses,
    hops: Option<runtime::timing::HopsUs>,
    host: Expected,
}

fn f(x: f64) -> String {
    if x.abs() >= 100.0 {
        format!("{x:.0}")
    } else {
        format!("{x:.2}")
    }
}
