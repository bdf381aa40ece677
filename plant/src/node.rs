//! The plant's side of one control cycle, whatever schedule drives it and whatever
//! carries the messages: the state it publishes at the tick; then, once the answer is
//! in (or its deadline passed), the judgement of the torque (stamps possible, on time
//! by its own send stamp, answering this cycle, the right joint count, finite), the
//! count of torques that answered another cycle (stale, or not sent yet), the fault policy's
//! decision, what acts over the period and from when (integrated by [`period`]), the
//! ground truth and the events.
//!
//! Every decision acts at its own instant inside the period, like a real robot's:
//! - an accepted torque from its send instant (the previous torque acts until then);
//! - a miss holds the previous torque; the brake it engages locks the joints at the
//!   deadline (the held torque acts until then);
//! - a re-arm releases the brake at the re-arming torque's send instant (the joints stay
//!   locked until then).
//!
//! In lockstep no clock enters the physics: a torque acts from a fixed instant into its
//! period, the latency model (0 by default: the whole period).
//!
//! The judgement itself is [`CycleJudge`]'s, shared with [`crate::RobotNode`].

use crate::judge::{Acted, CycleJudge};
use crate::safety::{FaultPolicy, HoldThenBrake};
use crate::{Joints, MAX_DOF, Plant};
use ipc_types::messages::{EventRecord, State, plant_flags};
use period::{integrate, plan};
use runtime::mode::Mode;
use runtime::node::{CycleInput, CycleOutcome, PlantCycle};
use runtime::realtime::RealtimeReport;
use runtime::reports::PlantTiming;
use runtime::timing::CycleTiming;
use scenario::Scenario;

/// The robot and its safety policy, one cycle at a time.
pub struct PlantNode<P: FaultPolicy = HoldThenBrake> {
    plant: Plant,
    judge: CycleJudge<P>,
    /// How far into its period a lockstep torque acts (s).
    lockstep_latency_s: f64,
    /// The torque acting now (the last accepted one, held; zero while braked).
    applied: Joints,
}

impl PlantNode<HoldThenBrake> {
    /// The plant a (validated) scenario describes, at its initial state, with the
    /// scenario's hold-then-brake policy.
    pub fn from_scenario(s: &Scenario) -> Self {
        PlantNode::new(
            Plant::from_scenario(s),
            HoldThenBrake::from_config(&s.plant.safety),
            s,
        )
    }
}

impl<P: FaultPolicy> PlantNode<P> {
    pub fn new(plant: Plant, policy: P, s: &Scenario) -> Self {
        let dof = plant.dof();
        PlantNode {
            plant,
            judge: CycleJudge::new(policy, s, dof),
            lockstep_latency_s: 0.0,
            applied: [0.0; MAX_DOF],
        }
    }

    /// In lockstep, let every torque act `latency_ns` into its period (a deterministic
    /// latency model; at most a period).
    pub fn with_lockstep_latency(mut self, latency_ns: u64) -> Self {
        self.lockstep_latency_s = (latency_ns as f64 / 1e9).min(self.plant.period());
        self
    }

    pub fn plant(&self) -> &Plant {
        &self.plant
    }

    pub fn timing(&self) -> &CycleTiming {
        self.judge.timing()
    }

    pub fn cycles_run(&self) -> u64 {
        self.judge.cycles_run()
    }

    /// Ticks the plant itself reached more than a period late.
    pub fn overruns(&self) -> u64 {
        self.judge.overruns()
    }

    /// The safety events raised so far (at most [`PlantTiming::MAX_EVENTS`]).
    pub fn events(&self) -> &[EventRecord] {
        self.judge.events()
    }

    /// Why the plant stopped the run, if it did (its state diverged).
    pub fn stopped(&self) -> Option<&'static str> {
        self.judge.stopped()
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
}

impl<P: FaultPolicy> PlantCycle for PlantNode<P> {
    fn cycles(&self) -> u64 {
        self.judge.cycles()
    }

    fn period_ns(&self) -> u64 {
        self.judge.period_ns()
    }

    fn state(&self, k: u64, stamp_ns: u64) -> State {
        State {
            seq: k,
            stamp_ns,
            t: self.judge.time_of(k),
            dof: self.plant.dof() as u32,
            flags: if self.plant.braked() {
                plant_flags::BRAKED
            } else {
                0
            },
            q: *self.plant.q(),
            dq: *self.plant.dq(),
        }
    }

    fn deadline(&self, tick_ns: u64, sent_ns: u64) -> u64 {
        self.judge.deadline(tick_ns, sent_ns)
    }

    fn finish(&mut self, input: &CycleInput) -> CycleOutcome<'_> {
        let k = input.k;
        // Nothing moved since the state was sent: this is that state, for the truth.
        let sent = self.state(k, input.sent_ns);
        let verdict = self.judge.judge(input);
        let t = verdict.t;
        let period = plan(
            &self.plant,
            verdict.decision,
            verdict.torque(),
            verdict.acts_at_s(input, self.lockstep_latency_s),
            &self.applied,
        );
        self.applied = period.after.torque();
        let shown = period.acting();
        let acted = Acted {
            applied_u: shown,
            saturated: period.saturated,
            qdd: self.plant.acceleration(t, &shown),
            disturbance: self.plant.disturbance(t),
        };
        let truth = self.judge.truth(input, &verdict, sent, &acted);
        let before = (*self.plant.q(), *self.plant.dq());
        integrate(&mut self.plant, t, &period);
        if !self.plant.is_finite() {
            // Stop where the state was last finite, braked, and say why.
            self.plant.set_state(&before.0, &before.1);
            self.plant.engage_brake();
            self.applied = [0.0; MAX_DOF];
            self.judge.diverged(k, t);
        }
        self.judge.close(k, truth)
    }

    fn controller_announced(&mut self, controller_id: u64) {
        self.judge.controller_announced(controller_id);
    }

    fn overrun(&mut self) {
        self.judge.overrun();
    }
}

pub(crate) mod period;
#[cfg(test)]
mod tests;
