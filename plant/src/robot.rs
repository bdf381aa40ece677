//! The plant's side of a control cycle for a robot the framework does not simulate: a
//! real arm's driver or another simulator, behind [`Robot`]'s two calls. At the tick the
//! node reads the robot's measured state; once the answer is in (or its deadline
//! passed) [`CycleJudge`] judges it exactly as it judges the built-in plant's, and the
//! node tells the robot the decision and what acts over the period ([`RobotCommand`]):
//! the same torque, saturated at the scenario's limits, from the same instant, and the
//! brake engaged or released where [`crate::PlantNode`] would.
//!
//! A failing call (or a measured state that is not finite) ends the run at that cycle:
//! no further call is made, and [`RobotNode::failure`] says what failed.

use crate::judge::{Acted, CycleJudge};
use crate::node::period::{Actuators, Phase, plan};
use crate::safety::{Decision, FaultPolicy, HoldThenBrake};
use crate::{Joints, MAX_DOF};
use ipc_types::messages::{EventRecord, State, plant_flags};
use runtime::mode::Mode;
use runtime::node::{CycleInput, CycleOutcome, PlantCycle};
use runtime::realtime::RealtimeReport;
use runtime::reports::PlantTiming;
use runtime::timing::CycleTiming;
use scenario::Scenario;
use std::cell::{Cell, RefCell};

/// What the robot does over cycle `k`'s period once the cycle is decided. A simulator
/// splits the period at `at_s`, `before` acting until then and `after` from then on; a
/// real arm, which is told at that instant, applies `after` on receipt.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RobotCommand {
    pub k: u64,
    /// Time of cycle `k` (s).
    pub t: f64,
    pub decision: Decision,
    /// The instant the decision acts at, seconds into the period (0: from its start).
    pub at_s: f64,
    /// What acts until `at_s`: a torque, or `None`: the joints are locked (braked).
    pub before: Option<Joints>,
    /// What acts from `at_s` to the end of the period.
    pub after: Option<Joints>,
    /// The accepted torque was clipped at the scenario's actuator limit.
    pub saturated: bool,
}

/// What a robot may know of a cycle besides its encoders: the joints' acceleration at
/// the cycle's state and the external disturbance (the monitor's ground truth; zeros
/// when unknown).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct RobotTruth {
    pub qdd: Option<Joints>,
    pub disturbance: Option<Joints>,
}

/// A robot driven one cycle at a time. Neither call may block for long: both are on the
/// cycle's path, the state's at the tick and the torque's before the next.
pub trait Robot {
    /// The measured state at tick `k` (time `t`): the first `dof` entries of `q` and
    /// `dq` (zeroed before the call).
    fn read_state(&mut self, k: u64, t: f64, q: &mut Joints, dq: &mut Joints)
    -> Result<(), String>;
    /// Acts on cycle `k`'s decision.
    fn write_torque(&mut self, command: &RobotCommand) -> Result<RobotTruth, String>;
}

/// The scenario's actuator limits, which the torque is saturated at before the robot
/// gets it.
struct Limits {
    dof: usize,
    torque_limit: Joints,
    period_s: f64,
}

impl Actuators for Limits {
    fn saturate(&self, u: &Joints) -> (Joints, bool) {
        crate::plant::saturate(self.dof, &self.torque_limit, u)
    }

    fn period(&self) -> f64 {
        self.period_s
    }
}

/// Why the node ends the run when a call of the robot fails.
const ROBOT_FAILED: &str = "the robot's driver failed";

/// A robot and the framework's safety policy, one cycle at a time.
pub struct RobotNode<R: Robot, P: FaultPolicy = HoldThenBrake> {
    robot: RefCell<R>,
    judge: CycleJudge<P>,
    limits: Limits,
    lockstep_latency_s: f64,
    /// The torque acting now (the last accepted one, held; zero while braked).
    applied: Joints,
    braked: bool,
    /// The state read at the last tick (its `seq` says which).
    measured: Cell<Option<State>>,
    failure: RefCell<Option<String>>,
}

impl<R: Robot> RobotNode<R, HoldThenBrake> {
    /// `robot` in a (validated) scenario's run, with the scenario's hold-then-brake
    /// policy.
    pub fn from_scenario(robot: R, s: &Scenario) -> Self {
        RobotNode::new(robot, HoldThenBrake::from_config(&s.plant.safety), s)
    }
}

impl<R: Robot, P: FaultPolicy> RobotNode<R, P> {
    pub fn new(robot: R, policy: P, s: &Scenario) -> Self {
        let dof = s.dof();
        let mut torque_limit = [0.0; MAX_DOF];
        for (limit, &given) in torque_limit.iter_mut().zip(&s.plant.torque_limit) {
            *limit = given;
        }
        RobotNode {
            robot: RefCell::new(robot),
            judge: CycleJudge::new(policy, s, dof),
            limits: Limits {
                dof,
                torque_limit,
                period_s: s.period_s(),
            },
            lockstep_latency_s: 0.0,
            applied: [0.0; MAX_DOF],
            braked: false,
            measured: Cell::new(None),
            failure: RefCell::new(None),
        }
    }

    /// In lockstep, let every torque act `latency_ns` into its period (at most a period).
    pub fn with_lockstep_latency(mut self, latency_ns: u64) -> Self {
        self.lockstep_latency_s = (latency_ns as f64 / 1e9).min(self.limits.period_s);
        self
    }

    pub fn robot(&self) -> std::cell::Ref<'_, R> {
        self.robot.borrow()
    }

    pub fn timing(&self) -> &CycleTiming {
        self.judge.timing()
    }

    pub fn cycles_run(&self) -> u64 {
        self.judge.cycles_run()
    }

    /// The safety events raised so far (at most [`PlantTiming::MAX_EVENTS`]).
    pub fn events(&self) -> &[EventRecord] {
        self.judge.events()
    }

    /// What failed, once a call of the robot has.
    pub fn failure(&self) -> Option<String> {
        self.failure.borrow().clone()
    }

    /// What the plant reports about its run, as `plant_timing.json` holds it.
    pub fn report(
        &self,
        mode: Mode,
        realtime: RealtimeReport,
        cpu_share: f64,
        wall_s: f64,
    ) -> PlantTiming {
        self.judge.report(mode, realtime, cpu_share, wall_s)
    }

    fn fail(&self, why: String) {
        let mut failure = self.failure.borrow_mut();
        if failure.is_none() {
            *failure = Some(why);
        }
    }

    /// The robot's state at tick `k`; after a failure, the last one read (the run ends
    /// at this cycle).
    fn read(&self, k: u64, stamp_ns: u64) -> State {
        let last = self.measured.get();
        let mut q = [0.0; MAX_DOF];
        let mut dq = [0.0; MAX_DOF];
        if self.failure.borrow().is_none() {
            let t = self.judge.time_of(k);
            match self.robot.borrow_mut().read_state(k, t, &mut q, &mut dq) {
                Ok(()) => {
                    let dof = self.limits.dof;
                    q[dof..].fill(0.0);
                    dq[dof..].fill(0.0);
                    let bad = (0..dof).find(|&j| !(q[j].is_finite() && dq[j].is_finite()));
                    if let Some(joint) = bad {
                        self.fail(format!(
                            "read_state gave a state that is not finite at cycle {k} (joint {joint})"
                        ));
                    }
                }
                Err(e) => self.fail(format!("read_state failed at cycle {k}: {e}")),
            }
        }
        if self.failure.borrow().is_some()
            && let Some(last) = last
        {
            (q, dq) = (last.q, last.dq);
        }
        let state = State {
            seq: k,
            stamp_ns,
            t: self.judge.time_of(k),
            dof: self.limits.dof as u32,
            flags: if self.braked { plant_flags::BRAKED } else { 0 },
            q,
            dq,
        };
        self.measured.set(Some(state));
        state
    }
}

fn phase(p: Phase) -> Option<Joints> {
    match p {
        Phase::Torque(u) => Some(u),
        Phase::Locked => None,
    }
}

impl<R: Robot, P: FaultPolicy> PlantCycle for RobotNode<R, P> {
    fn cycles(&self) -> u64 {
        self.judge.cycles()
    }

    fn period_ns(&self) -> u64 {
        self.judge.period_ns()
    }

    fn state(&self, k: u64, stamp_ns: u64) -> State {
        self.read(k, stamp_ns)
    }

    fn deadline(&self, tick_ns: u64, sent_ns: u64) -> u64 {
        self.judge.deadline(tick_ns, sent_ns)
    }

    fn finish(&mut self, input: &CycleInput) -> CycleOutcome<'_> {
        let k = input.k;
        // The state sent at the tick, for the truth (read now if none was).
        let sent = match self.measured.get() {
            Some(state) if state.seq == k => State {
                stamp_ns: input.sent_ns,
                ..state
            },
            _ => self.read(k, input.sent_ns),
        };
        let verdict = self.judge.judge(input);
        let period = plan(
            &self.limits,
            verdict.decision,
            verdict.torque(),
            verdict.acts_at_s(input, self.lockstep_latency_s),
            &self.applied,
        );
        self.applied = period.after.torque();
        self.braked = period.after == Phase::Locked;
        let command = RobotCommand {
            k,
            t: verdict.t,
            decision: verdict.decision,
            at_s: period.at_s,
            before: phase(period.before),
            after: phase(period.after),
            saturated: period.saturated,
        };
        let mut known = RobotTruth::default();
        if self.failure.get_mut().is_none() {
            match self.robot.get_mut().write_torque(&command) {
                Ok(truth) => known = truth,
                Err(e) => self.fail(format!("write_torque failed at cycle {k}: {e}")),
            }
        }
        if self.failure.get_mut().is_some() {
            self.judge.stop(ROBOT_FAILED);
        }
        let acted = Acted {
            applied_u: period.acting(),
            saturated: period.saturated,
            qdd: known.qdd.unwrap_or([0.0; MAX_DOF]),
            disturbance: known.disturbance.unwrap_or([0.0; MAX_DOF]),
        };
        let truth = self.judge.truth(input, &verdict, sent, &acted);
        self.judge.close(k, truth)
    }

    fn controller_announced(&mut self, controller_id: u64) {
        self.judge.controller_announced(controller_id);
    }

    fn overrun(&mut self) {
        self.judge.overrun();
    }
}

#[cfg(test)]
mod tests;
