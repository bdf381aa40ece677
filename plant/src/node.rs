//! The plant's side of one control cycle, whatever schedule drives it and whatever
//! carries the messages: the state it publishes at the tick; then, once the answer is
//! in (or its deadline passed), the judgement of the torque (stamps possible, on time
//! by its own send stamp, answering this cycle, the right joint count, finite), the
//! count of torques that answered another cycle (stale, or not sent yet), the fault policy's
//! decision, what acts over the period and from when (integrated by [`period`]), the
//! ground truth and the events. This file is the only place that decides a cycle.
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

use crate::misses::{Miss, MissExplainer, answer_stalled};
use crate::safety::{Arrival, Decision, FaultPolicy, HoldThenBrake, Rejection, check_torque};
use crate::{Joints, MAX_DOF, Plant};
use ipc_types::messages::{
    CycleStamps, Event, EventKind, EventRecord, Process, State, Truth, cycle_flags, plant_flags,
};
use period::{integrate, plan};
use runtime::mode::Mode;
use runtime::node::{Answer, CycleInput, CycleOutcome, PlantCycle};
use runtime::realtime::RealtimeReport;
use runtime::reports::PlantTiming;
use runtime::timing::CycleTiming;
use scenario::Scenario;

/// Most events one cycle can raise (stale, future, impossible stamps or rejected,
/// controller changed, miss or recovery, brake or re-arm, divergence).
const MAX_CYCLE_EVENTS: usize = 8;

/// The robot and its safety policy, one cycle at a time.
pub struct PlantNode<P: FaultPolicy = HoldThenBrake> {
    plant: Plant,
    policy: P,
    cycles: u64,
    rate_hz: f64,
    period_ns: u64,
    /// The deadline's offset from the tick.
    deadline_after_ns: u64,
    /// How far into its period a lockstep torque acts (s).
    lockstep_latency_s: f64,
    /// The torque acting now (the last accepted one, held; zero while braked).
    applied: Joints,
    last_controller: Option<u64>,
    timing: CycleTiming,
    overruns: u64,
    late_ticks: u64,
    cycles_run: u64,
    /// Why the plant stopped the run (its state diverged).
    stopped: Option<&'static str>,
    explainer: MissExplainer,
    log: Vec<EventRecord>,
    raised: [Event; MAX_CYCLE_EVENTS],
    n_raised: usize,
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
        let period_ns = (1e9 / s.run.rate_hz).round() as u64;
        PlantNode {
            plant,
            policy,
            cycles: s.cycles(),
            rate_hz: s.run.rate_hz,
            period_ns,
            deadline_after_ns: ((s.plant.safety.deadline_fraction * period_ns as f64) as u64)
                .max(1),
            lockstep_latency_s: 0.0,
            applied: [0.0; MAX_DOF],
            last_controller: None,
            timing: CycleTiming::new(),
            overruns: 0,
            late_ticks: 0,
            cycles_run: 0,
            stopped: None,
            explainer: MissExplainer::default(),
            log: Vec::new(),
            raised: [Event::default(); MAX_CYCLE_EVENTS],
            n_raised: 0,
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
        &self.timing
    }

    pub fn cycles_run(&self) -> u64 {
        self.cycles_run
    }

    /// Ticks the plant itself reached more than a period late.
    pub fn overruns(&self) -> u64 {
        self.overruns
    }

    /// Simulation time of cycle `k`, the same expression in every process.
    fn time_of(&self, k: u64) -> f64 {
        k as f64 / self.rate_hz
    }

    fn raise(&mut self, kind: EventKind, k: u64, t: f64, value: u64) {
        let event = runtime::link::event(Process::Plant, kind, k, t, value);
        if self.n_raised < MAX_CYCLE_EVENTS {
            self.raised[self.n_raised] = event;
            self.n_raised += 1;
        }
        if self.log.len() < PlantTiming::MAX_EVENTS
            && let Some(record) = event.record()
        {
            self.log.push(record);
        }
    }

    /// The answer if its stamps are possible, it is on time and a usable torque; any
    /// other is counted and flagged. Stamps come first: the on-time rule reads them.
    fn judge(&mut self, input: &CycleInput, t: f64, flags: &mut u32) -> Option<Answer> {
        let answer = input.answer?;
        let torque = answer.torque;
        if let Some(fault) = stamps(input).answer_fault() {
            // A contract violation: rejected, as a real robot would, so it holds and
            // counts toward the brake; its latency is no measurement.
            *flags |= cycle_flags::STAMPS_REJECTED;
            self.timing.impossible_stamps();
            self.raise(
                EventKind::ImpossibleStamps,
                input.k,
                t,
                u64::from(fault as u32),
            );
            return None;
        }
        if input.deadline_ns.is_some_and(|d| torque.stamp_ns > d) {
            // Sent after the deadline, however soon the plant noticed it.
            *flags |= cycle_flags::LATE_REJECTED;
            self.timing.late();
            return None;
        }
        match check_torque(torque.dof, &torque.u, self.plant.dof()) {
            Ok(()) => Some(answer),
            Err(why) => {
                let (flag, kind) = match why {
                    Rejection::NonFinite { .. } => {
                        self.timing.nonfinite();
                        (cycle_flags::NONFINITE_REJECTED, EventKind::NonFiniteTorque)
                    }
                    Rejection::WrongDof { .. } => {
                        self.timing.malformed();
                        (cycle_flags::MALFORMED_REJECTED, EventKind::MalformedTorque)
                    }
                };
                *flags |= flag;
                self.raise(kind, input.k, t, u64::from(torque.dof));
                None
            }
        }
    }

    /// The safety events raised so far (at most [`PlantTiming::MAX_EVENTS`]).
    pub fn events(&self) -> &[EventRecord] {
        &self.log
    }

    /// Why the plant stopped the run, if it did (its state diverged).
    pub fn stopped(&self) -> Option<&'static str> {
        self.stopped
    }

    /// What the plant reports about its run, as `plant_timing.json` holds it.
    pub fn report(
        &self,
        mode: Mode,
        realtime: RealtimeReport,
        cpu_share: f64,
        wall_s: f64,
    ) -> PlantTiming {
        PlantTiming {
            mode,
            cycles: self.cycles_run,
            overruns: self.overruns,
            late_ticks: self.late_ticks,
            cpu_share,
            wall_s,
            cycles_per_s: (wall_s > 0.0).then(|| self.cycles_run as f64 / wall_s),
            counters: self.timing.counters(),
            latency_curve_us: self.timing.percentile_curve(),
            round_trip_curve_us: self.timing.round_trip_curve(),
            realtime,
            stopped: self.stopped.map(str::to_string),
            events: self.log.clone(),
            wake_ups: Default::default(),
        }
    }
}

impl<P: FaultPolicy> PlantCycle for PlantNode<P> {
    fn cycles(&self) -> u64 {
        self.cycles
    }

    fn period_ns(&self) -> u64 {
        self.period_ns
    }

    fn state(&self, k: u64, stamp_ns: u64) -> State {
        State {
            seq: k,
            stamp_ns,
            t: self.time_of(k),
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

    /// The next tick, unless the plant itself was late at this one (a paused VM, a stop
    /// fault: it sent the state more than a tenth of a period after the tick); then the
    /// deadline counts from the send, so the controller always gets its full budget and
    /// the plant's lateness is not charged to it.
    /// Not after a missed cycle, though: that cycle waited out its own deadline, and
    /// extending this one too would put the plant further behind its clock with every
    /// cycle of a silent controller, never to catch up.
    fn deadline(&self, tick_ns: u64, sent_ns: u64) -> u64 {
        let after_a_miss = self.timing.current_miss_run() > 0;
        if late_at_tick(tick_ns, sent_ns, self.period_ns) && !after_a_miss {
            sent_ns + self.deadline_after_ns
        } else {
            tick_ns + self.deadline_after_ns
        }
    }

    fn finish(&mut self, input: &CycleInput) -> CycleOutcome<'_> {
        self.n_raised = 0;
        let k = input.k;
        // Nothing moved since the state was sent: this is that state, for the truth.
        let sent = self.state(k, input.sent_ns);
        let t = self.time_of(k);
        let mut flags = 0u32;
        let stale = input.unmatched.stale.count;
        if stale > 0 {
            flags |= cycle_flags::STALE_REJECTED;
            self.timing.stale(u64::from(stale));
            self.raise(EventKind::StaleTorque, k, t, u64::from(stale));
        }
        if let Some(late) = &input.unmatched.stale.newest {
            self.explainer.answered(self.timing.causes_mut(), late);
        }
        let future = input.unmatched.future;
        if future.count > 0 {
            flags |= cycle_flags::FUTURE_REJECTED;
            self.timing.future(u64::from(future.count));
            self.raise(EventKind::FutureTorque, k, t, future.furthest);
        }
        let plant_late = input.deadline_ns.is_some()
            && late_at_tick(input.tick_ns, input.sent_ns, self.period_ns);
        self.late_ticks += u64::from(plant_late);
        let stalled = plant_late
            || input.plant_stall_ns > 0
            || input.answer.as_ref().is_some_and(answer_stalled);
        if stalled {
            flags |= cycle_flags::HOST_STALL;
        }
        let accepted = self.judge(input, t, &mut flags);
        let arrival = match accepted {
            Some(a) => {
                let id = a.torque.controller_id;
                if self.last_controller.is_some_and(|last| last != id) {
                    self.raise(EventKind::ControllerChanged, k, t, id >> 32);
                }
                self.last_controller = Some(id);
                Arrival::OnTime { controller_id: id }
            }
            None => Arrival::Missed,
        };
        // Judged by the torque's own send stamp, on the clock of every stamp; never
        // negative: `judge` rejected any torque sent before its state.
        let latency_ns = accepted.map_or(0, |a| a.torque.stamp_ns - input.sent_ns);

        let rejected = flags
            & (cycle_flags::NONFINITE_REJECTED
                | cycle_flags::MALFORMED_REJECTED
                | cycle_flags::STAMPS_REJECTED)
            != 0;
        // The miss, if any, is the controller's breach of the contract rather than its
        // silence or slowness.
        let violated = flags & cycle_flags::STAMPS_REJECTED != 0
            || (input.answer.is_none() && future.count > 0);
        let misses_before = self.timing.current_miss_run();
        let decision = self.policy.decide(arrival);
        match arrival {
            Arrival::OnTime { .. } => {
                self.timing.on_time(latency_ns);
                if accepted.is_some() {
                    self.timing.round_trip_with_hops(&stamps(input));
                }
                if misses_before > 0 {
                    self.raise(EventKind::DeadlineRecovered, k, t, misses_before);
                }
            }
            Arrival::Missed => {
                flags |= cycle_flags::MISSED;
                self.timing.missed();
                if misses_before == 0 {
                    self.raise(EventKind::DeadlineMissed, k, t, 1);
                }
                if let Some(deadline) = input.deadline_ns {
                    let miss = Miss {
                        k,
                        sent_ns: input.sent_ns,
                        deadline_ns: deadline,
                        late: input.answer.as_ref(),
                        rejected,
                        violated,
                        stalled,
                        plant_late,
                    };
                    self.explainer.miss(self.timing.causes_mut(), miss);
                }
            }
        }
        if let Some(answer) = input.answer.as_ref().filter(|_| !rejected) {
            self.explainer.answered(self.timing.causes_mut(), answer);
        }
        match decision {
            Decision::Rearm => {
                self.timing.rearmed();
                self.raise(EventKind::Rearmed, k, t, 0);
            }
            Decision::EngageBrake => {
                self.timing.set_safe_stop();
                self.raise(EventKind::BrakeEngaged, k, t, misses_before + 1);
            }
            _ => {}
        }

        // The instant the decision acts at, seconds into the period.
        let at_s = match (input.deadline_ns, decision) {
            (None, _) => self.lockstep_latency_s,
            (Some(_), Decision::Apply | Decision::Rearm) => latency_ns as f64 / 1e9,
            (Some(deadline), _) => deadline.saturating_sub(input.sent_ns) as f64 / 1e9,
        };
        let period = plan(
            &self.plant,
            decision,
            accepted.map(|a| a.torque.u),
            at_s,
            &self.applied,
        );
        self.applied = period.after.torque();
        let shown = period.acting();
        if period.saturated {
            flags |= cycle_flags::SATURATED;
            self.timing.saturated();
        }
        if decision != Decision::Hold && decision != Decision::Apply {
            flags |= cycle_flags::BRAKED;
        }

        let truth = Truth {
            seq: k,
            stamp_ns: input.answer.map_or(input.sent_ns, |a| a.seen_ns),
            t,
            dof: self.plant.dof() as u32,
            flags,
            latency_ns,
            stamps: stamps(input),
            qdd: self.plant.acceleration(t, &shown),
            disturbance: self.plant.disturbance(t),
            applied_u: shown,
            state: sent,
        };
        let before = (*self.plant.q(), *self.plant.dq());
        integrate(&mut self.plant, t, &period);
        if !self.plant.is_finite() {
            // Stop where the state was last finite, braked, and say why.
            self.plant.set_state(&before.0, &before.1);
            self.plant.engage_brake();
            self.applied = [0.0; MAX_DOF];
            self.timing.set_safe_stop();
            self.stopped = Some("the plant's state diverged (not finite)");
            self.raise(EventKind::StateDiverged, k, t, 0);
        }
        self.cycles_run = k + 1;
        CycleOutcome {
            truth,
            events: &self.raised[..self.n_raised],
            stop: self.stopped,
        }
    }

    fn controller_announced(&mut self, controller_id: u64) {
        self.policy.controller_announced(controller_id);
    }

    fn overrun(&mut self) {
        self.overruns += 1;
    }
}

/// Whether the plant sent the state of a tick more than a tenth of a period after it.
fn late_at_tick(tick_ns: u64, sent_ns: u64, period_ns: u64) -> bool {
    sent_ns.saturating_sub(tick_ns) > period_ns / 10
}

/// The cycle's stamps as the schedule and the answer give them.
fn stamps(input: &CycleInput) -> CycleStamps {
    let answer = input.answer;
    CycleStamps {
        tick_ns: input.tick_ns,
        state_sent_ns: input.sent_ns,
        state_received_ns: answer.map_or(0, |a| a.torque.received_ns),
        torque_sent_ns: answer.map_or(0, |a| a.torque.stamp_ns),
        torque_seen_ns: answer.map_or(0, |a| a.seen_ns),
        deadline_ns: input.deadline_ns.unwrap_or(0),
    }
}

mod period;
#[cfg(test)]
mod tests;
