//! The whole benchmark, every comparison inside one run: the baselines, the loop in
//! lockstep (three processes, threads, a socket, in-process), real time at each rate
//! and its variants (no monitor, each wait, a CPU hog, a live view attached), and the loop over the other
//! transports at 1 kHz. [`crate::report`] turns the results into files.

use crate::hog::{Hog, StressNg};
use crate::host::{FloorPlan, HostWindow};
use crate::loops::{self, LoopResult, LoopSpec};
use crate::report::{BenchReport, HostGroup, Lockstep, ProcessRun};
use crate::{LatencyResult, RawWait, floor, iceoryx_raw, uds};
use anyhow::{Context, Result};
use runner::experiment::{ControllerSource, DEFAULT_FIFO_PRIORITY, Experiment, RunMode};
use runner::run_dir;
use runtime::margin::MarginMode;
use runtime::reports::{ControllerStats, PlantTiming};
use runtime::wait::WaitStrategy;
use std::path::{Path, PathBuf};

/// What to measure.
#[derive(Debug, Clone, PartialEq)]
pub struct BenchOptions {
    /// Real-time runs of this long (s).
    pub duration_s: f64,
    /// Round trips of each ping-pong baseline.
    pub round_trips: usize,
    /// Real-time rates of the three-process loop (Hz).
    pub rates: Vec<u32>,
    /// Runs of each three-process lockstep row (with and without the monitor): its rate
    /// swings with the host from one run to the next, so the row gives the median.
    pub lockstep_runs: usize,
    pub scenario: PathBuf,
    pub controller: String,
    /// Output directory (created; must not exist or be empty).
    pub out: PathBuf,
}

impl BenchOptions {
    /// `--quick`: 10 s real-time runs and 20 000 round trips; otherwise 60 s and 200 000.
    pub fn new(quick: bool, scenario: PathBuf, controller: &str, out: PathBuf) -> Self {
        BenchOptions {
            duration_s: if quick { 10.0 } else { 60.0 },
            round_trips: if quick {
                crate::QUICK_ROUND_TRIPS
            } else {
                crate::ROUND_TRIPS
            },
            rates: vec![1000, 5000, 10_000],
            lockstep_runs: if quick { 1 } else { 3 },
            scenario,
            controller: controller.to_string(),
            out,
        }
    }
}

/// One three-process run of the real control loop through the supervisor.
pub(crate) fn process_run(
    opts: &BenchOptions,
    out: &Path,
    name: &str,
    configure: impl FnOnce(&mut Experiment),
) -> Result<ProcessRun> {
    let dir = out.join(name);
    let mut experiment = Experiment::new(&opts.scenario, &opts.controller, RunMode::Realtime);
    experiment.out = Some(dir.clone());
    // A rerun into the same root replaces this run's directory whole.
    experiment.overwrite = true;
    experiment.overrides.duration = Some(opts.duration_s);
    configure(&mut experiment);
    crate::progress(&format!("bench: {name}"));
    experiment
        .run()
        .with_context(|| format!("bench run {name}"))?;
    read_run(name, experiment.knobs.wait, &dir, &dir)
}

/// A finished run's row: the plant's timing and the recording from `plant_dir`, the
/// controller's CPU share from `controller_dir` (another host's, in a two-host run).
fn read_run(
    name: &str,
    wait: WaitStrategy,
    plant_dir: &Path,
    controller_dir: &Path,
) -> Result<ProcessRun> {
    let plant = PlantTiming::read(plant_dir)?;
    let controller_cpu = ControllerStats::read_all(controller_dir)
        .iter()
        .map(|s| s.cpu_share)
        .fold(0.0, f64::max);
    let recording = monitor::Summary::read_json(plant_dir.join("summary.json"))
        .map(|s| (s.recording.samples, s.recording.lost))
        .unwrap_or((0, 0));
    Ok(ProcessRun::new(
        name,
        wait,
        &plant,
        controller_cpu,
        recording,
    ))
}

/// The same loop at 1 kHz with plant and controller in two network namespaces, the
/// zenoh bridges between them over a veth pair (TCP): the cross-host loop on one
/// machine.
fn two_namespaces(opts: &BenchOptions, out: &Path, name: &str) -> Result<ProcessRun> {
    let bin = runner::experiment::bin_dir()?;
    crate::progress(&format!("bench: {name}"));
    let (plant_dir, controller_dir) = (out.join(name), out.join(format!("{name}-controller")));
    let args: Vec<String> = [
        "--scenario".to_string(),
        opts.scenario.to_string_lossy().into_owned(),
        "--controller".into(),
        opts.controller.clone(),
        "--duration".into(),
        opts.duration_s.to_string(),
        "--rate".into(),
        "1000".into(),
    ]
    .into();
    let pair = runner::netns::NetnsPair::create()?;
    pair.run(
        &bin.join("hil"),
        &run_dir::new_run_id(),
        (&plant_dir, &controller_dir),
        &args,
        std::time::Duration::from_secs_f64(opts.duration_s + 120.0),
    )
    .with_context(|| format!("bench run {name}"))?;
    drop(pair);
    read_run(name, WaitStrategy::Hybrid, &plant_dir, &controller_dir)
}

/// Why the two-namespace row cannot run here (root, iproute2, a built bridge), if not.
fn two_namespaces_missing() -> Option<String> {
    let bin = runner::experiment::bin_dir().ok()?;
    runner::netns::available().err().or_else(|| {
        (!bin.join(runtime::two_host::BRIDGE_BINARY).exists()).then(|| {
            "needs the zenoh bridge (./launch.sh bench builds it when run as root)".to_string()
        })
    })
}

/// A real-time run with the host's floor measured around it.
struct FlooredRuns<'a> {
    opts: &'a BenchOptions,
    out: &'a Path,
    floor: FloorPlan,
    host: HostGroup,
}

impl FlooredRuns<'_> {
    fn floor<T>(
        &mut self,
        name: &str,
        rate_hz: f64,
        run: impl FnOnce() -> Result<T>,
    ) -> Result<(T, HostWindow)> {
        let dir = self.out.join("host").join(name);
        let (result, window) = self.floor.measure(rate_hz, &dir, run)?;
        self.host.windows.insert(name.to_string(), window.clone());
        Ok((result, window))
    }

    /// The three-process loop at `rate_hz`, configured by `configure`.
    fn process_run(
        &mut self,
        name: &str,
        rate_hz: f64,
        configure: impl FnOnce(&mut Experiment),
    ) -> Result<ProcessRun> {
        let (opts, out) = (self.opts, self.out);
        let (run, window) = self.floor(name, rate_hz, || {
            process_run(opts, out, name, |e| {
                e.overrides.rate = Some(rate_hz);
                configure(e)
            })
        })?;
        Ok(run.with_host_floor(&window))
    }

    /// The loop at 1 kHz with a live view (`hil top --headless`) attached.
    fn watched_run(&mut self, name: &str) -> Result<ProcessRun> {
        let (opts, out) = (self.opts, self.out);
        let (run, window) =
            self.floor(name, 1000.0, || crate::viewer::watched_run(opts, out, name))?;
        Ok(run.with_host_floor(&window))
    }

    /// The loop over another transport at 1 kHz.
    fn loop_run(
        &mut self,
        name: &str,
        run: impl FnOnce() -> Result<LoopResult>,
    ) -> Result<LoopResult> {
        crate::progress(&format!("bench: {name}"));
        let (result, window) = self.floor(name, 1000.0, run)?;
        Ok(result.with_host_floor(&window))
    }
}

/// Cycles of the three-process lockstep row at least: enough that the monitor's queues
/// (16 384 samples) hold a negligible share of the run. A 40 000-cycle run measured the
/// loop partly without its monitor, which drained the rest after the loop had ended.
const LOCKSTEP_CYCLES: f64 = 400_000.0;

/// The median of `values` (the mean of the middle two for an even count).
fn median(values: &[f64]) -> f64 {
    let mut sorted = values.to_vec();
    sorted.sort_by(f64::total_cmp);
    let n = sorted.len();
    match n {
        0 => 0.0,
        _ if n % 2 == 1 => sorted[n / 2],
        _ => 0.5 * (sorted[n / 2 - 1] + sorted[n / 2]),
    }
}

/// Runs everything and writes `bench.json`, `bench.md` and `latency.png` to `opts.out`.
pub fn run(opts: &BenchOptions) -> Result<BenchReport> {
    let out = run_dir::prepare_out_dir(&opts.out, run_dir::Reuse::Keep)?;
    let n = opts.round_trips;
    crate::progress(&format!("bench: baselines, {n} round trips each"));
    let baselines: Vec<LatencyResult> = vec![
        floor::measure(n)?,
        iceoryx_raw::measure(n, RawWait::Spin)?,
        iceoryx_raw::measure(n, RawWait::Event)?,
        uds::measure(n)?,
    ];
    for r in &baselines {
        crate::progress(&format!("bench: {}", r.summary_line()));
    }

    // Lockstep: the same loop over every transport, the same scenario.
    let scenario = runner::experiment::load_scenario(&opts.scenario, Default::default())?;
    let lockstep_run = |name: &str, monitor: bool| {
        process_run(opts, &out, name, |e| {
            e.mode = RunMode::Lockstep;
            e.monitor = monitor;
            e.overrides.duration = Some(
                scenario
                    .run
                    .duration_s
                    .max(LOCKSTEP_CYCLES / scenario.run.rate_hz),
            );
        })
    };
    let (mut three, mut without_monitor) = (Vec::new(), Vec::new());
    for i in 1..=opts.lockstep_runs.max(1) {
        three.push(lockstep_run(&format!("lockstep-{i}"), true)?);
        without_monitor.push(lockstep_run(&format!("lockstep-no-monitor-{i}"), false)?);
    }
    let lockstep_spec = LoopSpec {
        rate_hz: scenario.run.rate_hz,
        duration_s: scenario.run.duration_s,
        realtime: false,
    };
    let threads = loops::over_local(
        &opts.scenario,
        &opts.controller,
        lockstep_spec,
        WaitStrategy::Hybrid,
    )?;
    let socket = loops::over_uds(&opts.scenario, &opts.controller, lockstep_spec)?;
    let cycles_per_s = |runs: &[ProcessRun]| -> Vec<f64> {
        runs.iter()
            .map(|r| r.cycles as f64 / r.wall_s.max(1e-9))
            .collect()
    };
    let (three_rates, without_monitor_rates) =
        (cycles_per_s(&three), cycles_per_s(&without_monitor));
    let lockstep = Lockstep {
        three_processes_cycles_per_s: median(&three_rates),
        three_processes_runs: three_rates,
        no_monitor_cycles_per_s: median(&without_monitor_rates),
        no_monitor_runs: without_monitor_rates,
        cycles: three.iter().map(|r| r.cycles).sum(),
        recorded: three.iter().map(|r| r.recorded).sum(),
        lost: three.iter().map(|r| r.lost).sum(),
        threads_cycles_per_s: threads.cycles_per_s,
        uds_cycles_per_s: socket.cycles_per_s,
        in_process_cycles_per_s: loops::in_process(&opts.scenario, &opts.controller)?,
    };

    let mut floored = FlooredRuns {
        opts,
        out: &out,
        floor: FloorPlan::for_run(opts.duration_s, DEFAULT_FIFO_PRIORITY),
        host: HostGroup::new(),
    };
    let mut realtime = Vec::new();
    for &rate in &opts.rates {
        let rate_hz = f64::from(rate);
        realtime.push(floored.process_run(&format!("realtime-{rate}"), rate_hz, |_| {})?);
    }
    let mut variants = vec![
        floored.process_run("realtime-1000-no-monitor", 1000.0, |e| e.monitor = false)?,
        floored.process_run("realtime-1000-spin", 1000.0, |e| {
            e.knobs.wait = WaitStrategy::Spin
        })?,
        floored.process_run("realtime-1000-event", 1000.0, |e| {
            e.knobs.wait = WaitStrategy::Event
        })?,
        {
            let _hog = Hog::start(2)?;
            floored.process_run("realtime-1000-hog", 1000.0, |_| {})?
        },
        // The live view attached (compare its misses with realtime-1000's).
        floored.watched_run("realtime-1000-viewer")?,
    ];
    // The controller in C and in Python on the client library (realtime-1000 is the
    // built-in one's row).
    let (foreign, skipped) = crate::languages::available(&out);
    for why in skipped {
        eprintln!("bench: {why}");
    }
    for controller in foreign {
        variants.push(floored.process_run(controller.row, 1000.0, |e| {
            e.source = ControllerSource::Command(controller.command.clone());
            e.controller = controller.label.to_string();
        })?);
    }
    // The adaptive margins against the fixed ones they adapt below, at the fastest rate
    // (where a fixed margin costs the most CPU).
    if let Some(&fastest) = opts.rates.iter().max() {
        variants.push(floored.process_run(
            &format!("realtime-{fastest}-fixed-margin"),
            f64::from(fastest),
            |e| e.knobs.margin = MarginMode::Fixed,
        )?);
    }
    if StressNg::version().is_ok() {
        let plan = floored.floor;
        let timeout_s = (plan.run_s + 2.0 * plan.probe_s + 60.0) as u64;
        let _stress = StressNg::start(2, timeout_s)?;
        variants.push(floored.process_run("realtime-1000-stress-ng", 1000.0, |_| {})?);
    }
    // The same loop across two network namespaces (the bridge over a veth pair).
    let name = "realtime-1000-two-namespaces";
    match two_namespaces_missing() {
        Some(why) => eprintln!("bench: {name} skipped: {why}"),
        None => {
            let (run, window) = floored.floor(name, 1000.0, || two_namespaces(opts, &out, name))?;
            variants.push(run.with_host_floor(&window));
        }
    }
    let one_khz = LoopSpec {
        rate_hz: 1000.0,
        duration_s: opts.duration_s,
        realtime: true,
    };
    let (scenario_path, controller) = (&opts.scenario, opts.controller.as_str());
    let transports: Vec<LoopResult> = vec![
        floored.loop_run("uds-loop-1000", || {
            loops::over_uds(scenario_path, controller, one_khz)
        })?,
        floored.loop_run("iceoryx2-local-loop-1000", || {
            loops::over_local(scenario_path, controller, one_khz, WaitStrategy::Hybrid)
        })?,
    ];

    let host = floored.host;
    let report = BenchReport::new(
        opts, baselines, lockstep, realtime, variants, transports, host,
    );
    report.write(&out)?;
    println!("{}", report.markdown());
    println!("results: {}", out.display());
    Ok(report)
}

#[cfg(test)]
mod tests {
    use super::median;

    #[test]
    fn median_of_odd_even_and_no_runs() {
        assert_eq!(median(&[3.0, 1.0, 2.0]), 2.0);
        assert_eq!(median(&[4.0, 1.0, 3.0, 2.0]), 2.5);
        assert_eq!(median(&[7.0]), 7.0);
        assert_eq!(median(&[]), 0.0);
    }
}
