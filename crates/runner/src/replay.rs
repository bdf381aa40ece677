//! Replay: a recording's states fed to a fresh controller in one process, without
//! timing, and its torques compared with the recorded ones. The controller is driven
//! through its node ([`ControllerCycle::answer`]), exactly the code a run executes, and
//! is fed the states the live controller answered (the cycles with telemetry), in order,
//! with their cycle numbers and the plant's braked flag, so it sees what the live one
//! saw: gaps after a stall, braked cycles, and a fresh start where a new controller
//! incarnation took over.

use anyhow::{Result, bail};
use controller::{Controller, ControllerNode};
use monitor::{CycleRecord, MAX_DOF};
use runtime::node::ControllerCycle;
use scenario::Scenario;
use serde::Serialize;

/// The torque difference (replayed - recorded) of one joint over the replayed cycles.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct JointDifference {
    pub max_abs: f64,
    pub rms: f64,
}

/// The first cycle whose torque differs, on its first differing joint.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct FirstDifference {
    pub cycle: u64,
    pub joint: usize,
    pub recorded: f64,
    pub replayed: f64,
}

/// What a replay found.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ReplayReport {
    pub controller: String,
    /// Cycles the recording holds (replayed or unanswered).
    pub recorded_cycles: u64,
    /// Cycles the run had (set by the caller; what the recording should cover).
    pub run_cycles: u64,
    /// Cycles replayed (those the live controller answered).
    pub cycles: u64,
    /// Recorded cycles without the controller's telemetry: it never answered them.
    pub unanswered: u64,
    /// Controller incarnations in the recording (a restart starts a fresh controller).
    pub incarnations: u64,
    /// Cycles whose torques are equal bit for bit on every joint.
    pub identical_cycles: u64,
    pub first_difference: Option<FirstDifference>,
    pub joints: Vec<JointDifference>,
}

impl ReplayReport {
    /// Every replayed torque equals the recorded one bit for bit.
    pub fn identical(&self) -> bool {
        self.first_difference.is_none()
    }

    /// The recording covers fewer cycles than the run had (cut short, or cycles lost):
    /// what was replayed is not the whole run.
    pub fn partial(&self) -> bool {
        self.recorded_cycles < self.run_cycles
    }
}

/// Replays `records` (in cycle order, read as they are replayed: a read error ends
/// the replay with that error) against a fresh `controller` of `scenario`.
pub fn replay<E: Into<anyhow::Error>>(
    records: impl IntoIterator<Item = Result<CycleRecord, E>>,
    scenario: &Scenario,
    controller: &str,
) -> Result<ReplayReport> {
    Controller::from_scenario(scenario, controller)?;
    let dof = scenario.dof();
    let records = records.into_iter().map(|r| {
        let r = r.map_err(Into::into)?;
        if r.dof as usize != dof {
            bail!(
                "the recording has {} joints at cycle {}, the scenario {dof}",
                r.dof,
                r.cycle
            );
        }
        Ok(r)
    });
    let fresh = |id: u64| -> Result<ControllerNode> {
        Ok(ControllerNode::new(
            Controller::from_scenario(scenario, controller)?,
            id,
        ))
    };
    let mut report = replay_with(records, dof, fresh)?;
    report.controller = controller.to_string();
    Ok(report)
}

/// Replays `records` against controllers made by `fresh(incarnation)`, one per
/// controller incarnation of the recording.
pub fn replay_with<N: ControllerCycle>(
    records: impl IntoIterator<Item = Result<CycleRecord>>,
    dof: usize,
    mut fresh: impl FnMut(u64) -> Result<N>,
) -> Result<ReplayReport> {
    let mut report = ReplayReport {
        controller: String::new(),
        recorded_cycles: 0,
        run_cycles: 0,
        cycles: 0,
        unanswered: 0,
        incarnations: 0,
        identical_cycles: 0,
        first_difference: None,
        joints: vec![JointDifference::default(); dof],
    };
    let mut sum_sq = [0.0f64; MAX_DOF];
    let mut node: Option<(u64, N)> = None;
    for r in records {
        let r = r?;
        report.recorded_cycles += 1;
        if !r.has_telemetry() {
            report.unanswered += 1;
            continue;
        }
        if node.as_ref().is_none_or(|(id, _)| *id != r.controller_id) {
            report.incarnations += 1;
            node = Some((r.controller_id, fresh(report.incarnations)?));
        }
        let (_, n) = node.as_mut().expect("made above");
        let replayed = n.answer(&r.state(), 0).torque.u;
        report.cycles += 1;
        let mut same = true;
        for j in 0..dof {
            let (a, b) = (r.u_cmd[j], replayed[j]);
            if a.to_bits() == b.to_bits() {
                continue;
            }
            same = false;
            let d = b - a;
            let jd = &mut report.joints[j];
            jd.max_abs = if d.is_nan() {
                f64::NAN
            } else {
                jd.max_abs.max(d.abs())
            };
            sum_sq[j] += d * d;
            report.first_difference.get_or_insert(FirstDifference {
                cycle: r.cycle,
                joint: j,
                recorded: a,
                replayed: b,
            });
        }
        if same {
            report.identical_cycles += 1;
        }
    }
    for (jd, s) in report.joints.iter_mut().zip(sum_sq) {
        jd.rms = if report.cycles == 0 {
            0.0
        } else {
            (s / report.cycles as f64).sqrt()
        };
    }
    Ok(report)
}
