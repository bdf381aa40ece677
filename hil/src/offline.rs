//! The in-process reference runner: the same plant and controller steps as the three
//! processes in lockstep, called in the same order, without IPC. Its records, and so its
//! `summary.json` numbers, are what a lockstep run must reproduce bit for bit.

use anyhow::Result;
use controller::Controller;
use monitor::CycleRecord;
use monitor::metrics::{Metrics, MetricsAccumulator};
use plant::Plant;
use scenario::Scenario;

/// Cycle flag for a saturated torque; must equal `ipc_types::messages::cycle_flags::SATURATED`
/// (the lockstep plant sets it), checked in a test.
const SATURATED: u32 = ipc_types::messages::cycle_flags::SATURATED;

/// An in-process run: every cycle's record and the metrics over them.
pub struct OfflineRun {
    pub records: Vec<CycleRecord>,
    pub metrics: Metrics,
    /// Wall-clock time of the loop alone (no setup), for the cycles-per-second figure.
    pub loop_seconds: f64,
}

/// Runs `scenario` with controller `name` in one process.
pub fn run(scenario: &Scenario, name: &str, keep_records: bool) -> Result<OfflineRun> {
    let mut control = Controller::from_scenario(scenario, name)?;
    let mut plant = Plant::from_scenario(scenario);
    let dof = plant.dof();
    let cycles = scenario.cycles();
    let mut metrics = MetricsAccumulator::new(dof, scenario.run.duration_s);
    let mut records = Vec::with_capacity(if keep_records { cycles as usize } else { 0 });
    let start = std::time::Instant::now();
    for k in 0..cycles {
        let t = scenario.time_of_cycle(k);
        let (q, dq) = (*plant.q(), *plant.dq());
        let out = control.step(t, &q, &dq);
        let (u, saturated) = plant.saturate(&out.u);
        let record = CycleRecord {
            cycle: k,
            t,
            dof: dof as u32,
            q,
            dq,
            qd: out.qd,
            e1: out.e1,
            u,
            dhat: out.dhat,
            xhat: out.xhat,
            nominal_acc: out.nominal_acc,
            qdd_true: plant.acceleration(t, &u),
            disturbance: plant.disturbance(t),
            latency_ns: 0,
            flags: if saturated { SATURATED } else { 0 },
        };
        plant.step_period(t, &u);
        metrics.push(&record);
        if keep_records {
            records.push(record);
        }
    }
    let loop_seconds = start.elapsed().as_secs_f64();
    Ok(OfflineRun {
        records,
        metrics: metrics.finish(),
        loop_seconds,
    })
}
