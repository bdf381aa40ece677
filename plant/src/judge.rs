//! The judgement of one cycle's answer, whatever moves the joints: whether the torque's
//! stamps are possible, it is on time by its own send stamp, answers this cycle, has the
//! right joint count and is finite; the count of torques that answered another cycle
//! (stale, or not sent yet); the fault policy's decision; the counters, the events and
//! the plant's report. [`crate::PlantNode`] pairs it with the simulated physics,
//! [`crate::RobotNode`] with a robot's driver: both decide a cycle here, the same way.

use crate::Joints;
use crate::misses::{Miss, MissExplainer, answer_stalled};
use crate::safety::{Arrival, Decision, FaultPolicy, Rejection, check_torque};
use ipc_types::messages::{
    CycleStamps, Event, EventKind, EventRecord, Process, State, Truth, cycle_flags,
};
use runtime::mode::Mode;
use runtime::node::{Answer, CycleInput, CycleOutcome};
use runtime::realtime::RealtimeReport;
use runtime::reports::PlantTiming;
use runtime::timing::CycleTiming;
use scenario::Scenario;

/// Most events one cycle can raise (stale, future, impossible stamps or rejected,
/// controller changed, miss or recovery, brake or re-arm, divergence).
const MAX_CYCLE_EVENTS: usize = 8;

/// What the judgement of one cycle decided.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Verdict {
    pub k: u64,
    /// Simulation time of cycle `k` (s).
    pub t: f64,
    pub decision: Decision,
    /// The torque accepted (on time, answering this cycle, usable), if any.
    pub accepted: Option<Answer>,
    /// The accepted torque's latency by its own send stamp (ns; 0 without one).
    pub latency_ns: u64,
    /// The cycle's `cycle_flags` so far.
    pub flags: u32,
}

impl Verdict {
    /// The accepted torque's joint values.
    pub fn torque(&self) -> Option<Joints> {
        self.accepted.map(|a| a.torque.u)
    }

    /// The instant the decision acts at, seconds into the period: in lockstep
    /// `lockstep_latency_s` (no clock enters the physics); in real time an accepted
    /// torque from its send instant, a miss at the deadline.
    pub fn acts_at_s(&self, input: &CycleInput, lockstep_latency_s: f64) -> f64 {
        match (input.deadline_ns, self.decision) {
            (None, _) => lockstep_latency_s,
            (Some(_), Decision::Apply | Decision::Rearm) => self.latency_ns as f64 / 1e9,
            (Some(deadline), _) => deadline.saturating_sub(input.sent_ns) as f64 / 1e9,
        }
    }
}

/// What acted on the joints over a cycle, for its truth.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Acted {
    /// The torque the cycle stands for.
    pub applied_u: Joints,
    /// The accepted torque was clipped at the actuator limit.
    pub saturated: bool,
    /// The joints' acceleration at the cycle's state (zeros where unknown).
    pub qdd: Joints,
    /// The external disturbance at the cycle's time (zeros where unknown).
    pub disturbance: Joints,
}

/// The deadline judgement and safety policy of a plant of `dof` joints, one cycle at a
/// time, with the counters and events its report holds.
pub struct CycleJudge<P: FaultPolicy> {
    policy: P,
    dof: usize,
    cycles: u64,
    rate_hz: f64,
    period_ns: u64,
    /// The deadline's offset from the tick.
    deadline_after_ns: u64,
    last_controller: Option<u64>,
    timing: CycleTiming,
    overruns: u64,
    late_ticks: u64,
    cycles_run: u64,
    /// Why the plant stopped the run.
    stopped: Option<&'static str>,
    explainer: MissExplainer,
    log: Vec<EventRecord>,
    raised: [Event; MAX_CYCLE_EVENTS],
    n_raised: usize,
}

impl<P: FaultPolicy> CycleJudge<P> {
    /// The judge of a (validated) scenario's run of a plant of `dof` joints.
    pub fn new(policy: P, s: &Scenario, dof: usize) -> Self {
        let period_ns = (1e9 / s.run.rate_hz).round() as u64;
        CycleJudge {
            policy,
            dof,
            cycles: s.cycles(),
            rate_hz: s.run.rate_hz,
            period_ns,
            deadline_after_ns: ((s.plant.safety.deadline_fraction * period_ns as f64) as u64)
                .max(1),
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

    pub fn dof(&self) -> usize {
        self.dof
    }

    /// Cycles in the run.
    pub fn cycles(&self) -> u64 {
        self.cycles
    }

    pub fn period_ns(&self) -> u64 {
        self.period_ns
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

    /// The safety events raised so far (at most [`PlantTiming::MAX_EVENTS`]).
    pub fn events(&self) -> &[EventRecord] {
        &self.log
    }

    /// Why the plant stopped the run, if it did.
    pub fn stopped(&self) -> Option<&'static str> {
        self.stopped
    }

    /// Simulation time of cycle `k`, the same expression in every process.
    pub fn time_of(&self, k: u64) -> f64 {
        k as f64 / self.rate_hz
    }

    /// The next tick, unless the plant itself was late at this one (a paused VM, a stop
    /// fault: it sent the state more than a tenth of a period after the tick); then the
    /// deadline counts from the send, so the controller always gets its full budget and
    /// the plant's lateness is not charged to it.
    /// Not after a missed cycle, though: that cycle waited out its own deadline, and
    /// extending this one too would put the plant further behind its clock with every
    /// cycle of a silent controller, never to catch up.
    pub fn deadline(&self, tick_ns: u64, sent_ns: u64) -> u64 {
        let after_a_miss = self.timing.current_miss_run() > 0;
        if late_at_tick(tick_ns, sent_ns, self.period_ns) && !after_a_miss {
            sent_ns + self.deadline_after_ns
        } else {
            tick_ns + self.deadline_after_ns
        }
    }

    /// A controller announced itself (hello) with this instance id.
    pub fn controller_announced(&mut self, controller_id: u64) {
        self.policy.controller_announced(controller_id);
    }

    /// The plant itself reached a tick more than a period late.
    pub fn overrun(&mut self) {
        self.overruns += 1;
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
    fn accept(&mut self, input: &CycleInput, t: f64, flags: &mut u32) -> Option<Answer> {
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
        match check_torque(torque.dof, &torque.u, self.dof) {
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

    /// Judges cycle `input.k`'s answer (or its absence) and decides: apply, hold, brake,
    /// re-arm. Starts the cycle's events.
    pub fn judge(&mut self, input: &CycleInput) -> Verdict {
        self.n_raised = 0;
        let k = input.k;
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
        let accepted = self.accept(input, t, &mut flags);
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
        // negative: `accept` rejected any torque sent before its state.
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
        Verdict {
            k,
            t,
            decision,
            accepted,
            latency_ns,
            flags,
        }
    }

    /// The cycle's truth once what acts over the period is known: the state sent at the
    /// tick and what `acted` over the period.
    pub fn truth(
        &mut self,
        input: &CycleInput,
        verdict: &Verdict,
        state: State,
        acted: &Acted,
    ) -> Truth {
        let mut flags = verdict.flags;
        if acted.saturated {
            flags |= cycle_flags::SATURATED;
            self.timing.saturated();
        }
        if verdict.decision != Decision::Hold && verdict.decision != Decision::Apply {
            flags |= cycle_flags::BRAKED;
        }
        Truth {
            seq: verdict.k,
            stamp_ns: input.answer.map_or(input.sent_ns, |a| a.seen_ns),
            t: verdict.t,
            dof: self.dof as u32,
            flags,
            latency_ns: verdict.latency_ns,
            stamps: stamps(input),
            qdd: acted.qdd,
            disturbance: acted.disturbance,
            applied_u: acted.applied_u,
            state,
        }
    }

    /// The plant's state diverged (not finite) over cycle `k`: a safe stop that ends
    /// the run.
    pub fn diverged(&mut self, k: u64, t: f64) {
        self.timing.set_safe_stop();
        self.stopped = Some("the plant's state diverged (not finite)");
        self.raise(EventKind::StateDiverged, k, t, 0);
    }

    /// The plant ends the run at this cycle, for `reason` (no event of its own).
    pub fn stop(&mut self, reason: &'static str) {
        self.stopped = Some(reason);
    }

    /// Closes cycle `k` with its truth: what the schedule publishes.
    pub fn close(&mut self, k: u64, truth: Truth) -> CycleOutcome<'_> {
        self.cycles_run = k + 1;
        CycleOutcome {
            truth,
            events: &self.raised[..self.n_raised],
            stop: self.stopped,
        }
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
