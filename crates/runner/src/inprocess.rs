//! The in-process runner: the lockstep schedule over the direct transport, with the
//! monitor's recorder watching. The same plant node, controller node, schedule and
//! recorder as a three-process lockstep run, so the two give the same records bit for
//! bit by construction; this one is also the loop's speed limit without IPC.

use anyhow::Result;
use controller::{Controller, ControllerNode};
use monitor::metrics::Metrics;
use monitor::{CycleRecord, Recorder, RecordsKept};
use plant::PlantNode;
use runtime::deploy::{LoopSpec, Placement, ScheduleTiming, Transport};
use runtime::mode::Mode;
use runtime::reports::PlantTiming;
use runtime::transport::direct::Direct;
use scenario::Scenario;

/// The in-process loop: lockstep, the controller called in place, in one thread.
const IN_PROCESS: LoopSpec = LoopSpec {
    mode: Mode::Lockstep,
    transport: Transport::Local,
    placement: Placement::InProcess,
};

/// An in-process run: its records (when kept), the metrics over all of them and the
/// plant's own account.
pub struct InProcessRun {
    pub records: Vec<CycleRecord>,
    pub metrics: Metrics,
    pub plant: PlantTiming,
    /// Cycles run.
    pub cycles: u64,
    /// Wall-clock time of the loop alone (no setup), for the cycles-per-second figure.
    pub loop_seconds: f64,
}

/// Runs `scenario` with controller `name` in one thread, keeping every record or only
/// the figures' sample.
pub fn run(scenario: &Scenario, name: &str, keep: RecordsKept) -> Result<InProcessRun> {
    run_with(scenario, name, keep, 0)
}

/// [`run`] with every torque acting `latency_ns` into its period (the lockstep latency
/// model; equal to a three-process lockstep run with the same `--latency`).
pub fn run_with(
    scenario: &Scenario,
    name: &str,
    keep: RecordsKept,
    latency_ns: u64,
) -> Result<InProcessRun> {
    let controller = ControllerNode::new(Controller::from_scenario(scenario, name)?, 1);
    let mut port = Direct::new(controller, Recorder::in_order(scenario, keep));
    let mut plant = PlantNode::from_scenario(scenario).with_lockstep_latency(latency_ns);
    let start = std::time::Instant::now();
    let end = IN_PROCESS.run_schedule(&ScheduleTiming::unbounded(), &mut plant, &mut port)?;
    let loop_seconds = start.elapsed().as_secs_f64();
    let report = plant.report(IN_PROCESS.mode, Default::default(), 1.0, loop_seconds);
    let metrics = port.tap.metrics().finish();
    let (records, _) = port.tap.into_parts();
    Ok(InProcessRun {
        records,
        metrics,
        plant: report,
        cycles: end.cycles_run,
        loop_seconds,
    })
}
