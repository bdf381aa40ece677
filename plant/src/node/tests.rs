use super::*;
use crate::safety::Decision;
use ipc_types::messages::{EventKind, StampFault, Torque, cycle_flags};
use period::{Period, Phase};
use runtime::node::Answer;

const PERIOD_NS: u64 = 1_000_000;

fn scenario() -> Scenario {
    let text = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../scenarios/two_link.toml"
    ))
    .unwrap();
    Scenario::from_toml_str(&text).unwrap()
}

fn plant() -> Plant {
    Plant::from_scenario(&scenario())
}

fn torque(answers: u64, u: f64, stamp_ns: u64) -> Torque {
    Torque {
        answers,
        stamp_ns,
        received_ns: stamp_ns,
        controller_id: 7,
        dof: 2,
        flags: 0,
        u: [u, u, 0.0, 0.0, 0.0, 0.0, 0.0],
    }
}

/// Cycle k of a 1 kHz clocked run starting at 0 whose state was sent on the tick, with
/// the answer sent `sent_after_ns` after the state and seen `seen_after_ns` after it.
fn clocked_at(k: u64, answer: Option<(u64, u64)>, u: f64) -> CycleInput {
    let tick = k * PERIOD_NS;
    CycleInput {
        k,
        tick_ns: tick,
        sent_ns: tick,
        deadline_ns: Some(tick + PERIOD_NS),
        answer: answer.map(|(sent, seen)| Answer {
            torque: torque(k, u, tick + sent),
            seen_ns: tick + seen,
        }),
        unmatched: Default::default(),
        plant_stall_ns: 0,
    }
}

fn clocked(k: u64, latency_ns: Option<u64>) -> CycleInput {
    clocked_at(k, latency_ns.map(|l| (l, l)), 1.0)
}

fn lockstep(k: u64, u: f64) -> CycleInput {
    CycleInput {
        k,
        tick_ns: 0,
        sent_ns: 0,
        deadline_ns: None,
        answer: Some(Answer {
            torque: torque(k, u, 123),
            seen_ns: 456 + k,
        }),
        unmatched: Default::default(),
        plant_stall_ns: 0,
    }
}

#[test]
fn the_deadline_is_the_next_tick_unless_the_plant_was_late_at_the_tick() {
    let node = PlantNode::from_scenario(&scenario());
    // Sent a microsecond after the tick: the deadline stays on the next tick.
    assert_eq!(node.deadline(1_000, 2_000), 1_000 + PERIOD_NS);
    // Sent 300 us late (the plant was paused): the controller gets its full budget.
    assert_eq!(node.deadline(1_000, 301_000), 301_000 + PERIOD_NS);
}

#[test]
fn a_plant_late_after_a_missed_cycle_keeps_the_deadline_on_its_clock() {
    let mut node = PlantNode::from_scenario(&scenario());
    node.finish(&clocked(0, Some(10_000)));
    node.finish(&clocked(1, None));
    // Late because cycle 1 waited out its deadline: cycle 2's deadline stays on the
    // clock, so a silent controller cannot drag the plant behind it cycle after cycle.
    let tick = 2 * PERIOD_NS;
    assert_eq!(node.deadline(tick, tick + 300_000), tick + PERIOD_NS);
    node.finish(&clocked(2, Some(10_000)));
    // An answered cycle restores the full budget for a plant late at its tick.
    let tick = 3 * PERIOD_NS;
    assert_eq!(
        node.deadline(tick, tick + 300_000),
        tick + 300_000 + PERIOD_NS
    );
}

#[test]
fn a_torque_sent_after_the_deadline_is_a_miss_however_soon_it_is_seen() {
    let mut node = PlantNode::from_scenario(&scenario());
    node.finish(&clocked(0, Some(20_000)));
    // Sent 1 us after the deadline, seen at once: late.
    let closed = node.finish(&clocked_at(
        1,
        Some((PERIOD_NS + 1_000, PERIOD_NS + 1_000)),
        1.0,
    ));
    assert_eq!(
        closed.truth.flags,
        cycle_flags::MISSED | cycle_flags::LATE_REJECTED
    );
    assert_eq!(closed.truth.latency_ns, 0);
    assert_eq!(node.timing().counters().late_torques, 1);
    // Sent in time but seen 2 ms later (the plant was paused): on time, its latency from
    // the stamps.
    let closed = node.finish(&clocked_at(2, Some((300_000, 2_300_000)), 1.0));
    assert_eq!(closed.truth.flags, 0);
    assert_eq!(closed.truth.latency_ns, 300_000);
    assert_eq!(
        closed.truth.stamps.torque_seen_ns,
        2 * PERIOD_NS + 2_300_000
    );
    let c = node.timing().counters();
    assert_eq!((c.on_time, c.deadline_misses), (2, 1));
    assert!(
        c.latency_us.unwrap().max < 1000.0,
        "an on-time latency beyond the deadline"
    );
}

#[test]
fn decisions_choose_what_acts_before_and_after_their_instant() {
    let p = plant();
    let previous = [1.0; MAX_DOF];
    let mut big = [0.0; MAX_DOF];
    big[0] = 1e6;
    let a = plan(&p, Decision::Apply, Some(big), 2e-4, &previous);
    assert!(a.saturated && a.at_s == 2e-4);
    assert_eq!(a.before, Phase::Torque(previous));
    assert_eq!(a.after.torque()[0], 200.0);
    let late = plan(&p, Decision::Apply, Some(big), 1.0, &previous);
    assert_eq!(late.at_s, p.period(), "an instant never exceeds the period");
    let hold = plan(&p, Decision::Hold, None, 3e-4, &previous);
    assert_eq!((hold.at_s, hold.after), (0.0, Phase::Torque(previous)));
    let brake = plan(&p, Decision::EngageBrake, None, 1e-3, &previous);
    assert_eq!(
        (brake.before, brake.after),
        (Phase::Torque(previous), Phase::Locked)
    );
    assert_eq!(
        brake.acting(),
        previous,
        "the held torque acts until the brake"
    );
    let rearm = plan(&p, Decision::Rearm, Some([0.5; MAX_DOF]), 1e-4, &previous);
    assert_eq!(rearm.before, Phase::Locked);
}

#[test]
fn a_split_cycle_with_the_same_torque_matches_a_whole_period() {
    let (mut a, mut b) = (plant(), plant());
    // An uncontrolled arm falls chaotically, so compare over a short horizon (20 ms),
    // where both paths must agree to integrator round-off.
    let u = [3.0; MAX_DOF];
    for k in 0..20 {
        let t = k as f64 * a.period();
        let split = |at_s| Period {
            at_s,
            before: Phase::Torque(u),
            after: Phase::Torque(u),
            saturated: false,
        };
        integrate(&mut a, t, &split(3e-4));
        integrate(&mut b, t, &split(0.0));
    }
    assert!((a.q()[0] - b.q()[0]).abs() < 1e-9 && (a.q()[1] - b.q()[1]).abs() < 1e-9);
}

#[test]
fn missed_cycles_hold_then_brake_at_the_deadline_with_the_held_torque_acting_until_then() {
    let s = scenario();
    let hold = s.plant.safety.hold_misses as u64;
    let mut node = PlantNode::from_scenario(&s);
    let closed = node.finish(&clocked(0, Some(20_000)));
    assert_eq!(closed.truth.flags, 0);
    assert_eq!(closed.truth.applied_u[0], 1.0);
    assert_eq!(closed.truth.latency_ns, 20_000);
    for k in 1..=hold {
        let closed = node.finish(&clocked(k, None));
        assert_eq!(closed.truth.flags, cycle_flags::MISSED, "cycle {k}");
        assert_eq!(closed.truth.applied_u[0], 1.0, "the last torque is held");
    }
    // The engaging cycle: the held torque acts the whole period (the deadline is the next
    // tick), then the joints lock.
    let mut reference = node.plant().clone();
    reference.step_period(
        s.time_of_cycle(hold + 1),
        &[1.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    );
    let closed = node.finish(&clocked(hold + 1, None));
    assert_eq!(
        closed.truth.flags,
        cycle_flags::MISSED | cycle_flags::BRAKED
    );
    assert_eq!(closed.truth.applied_u[0], 1.0);
    let kinds: Vec<_> = closed.events.iter().map(|e| e.kind).collect();
    assert_eq!(kinds, [EventKind::BrakeEngaged as u32]);
    assert!(node.timing().counters().safe_stop);
    assert_eq!(
        node.plant().q(),
        reference.q(),
        "held torque until the brake"
    );
    assert_eq!(
        node.plant().dq(),
        &[0.0; MAX_DOF],
        "locked at the end of the period"
    );
    assert!(node.state(hold + 2, 0).flags & plant_flags::BRAKED != 0);
}

#[test]
fn a_rearmed_arm_stays_locked_until_the_rearming_torque_arrives() {
    let mut s = scenario();
    s.plant.safety.hold_misses = 0;
    s.plant.safety.rearm_on_time = 1;
    let mut node = PlantNode::from_scenario(&s);
    node.finish(&clocked(0, None)); // brakes
    node.controller_announced(7);
    let locked = node.plant().clone();
    let closed = node.finish(&clocked_at(1, Some((400_000, 400_000)), 2.0));
    assert_eq!(
        closed.events.iter().map(|e| e.kind).collect::<Vec<_>>(),
        [
            EventKind::DeadlineRecovered as u32,
            EventKind::Rearmed as u32
        ]
    );
    // Locked for the first 0.4 ms, then released from rest under the new torque.
    let mut reference = locked;
    reference.release_brake();
    let t = s.time_of_cycle(1);
    let rest = reference.period() - 4e-4;
    reference.advance(
        t + 4e-4,
        rest,
        &[2.0, 2.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        reference.substeps_for(rest),
    );
    assert_eq!(node.plant().q(), reference.q());
    assert_eq!(node.plant().dq(), reference.dq());
    assert!(!node.plant().braked());
}

#[test]
fn rejected_torques_are_counted_by_kind() {
    let mut node = PlantNode::from_scenario(&scenario());
    let mut input = clocked(0, Some(10_000));
    input.answer.as_mut().unwrap().torque.u[1] = f64::NAN;
    let closed = node.finish(&input);
    assert_eq!(
        closed.truth.flags,
        cycle_flags::MISSED | cycle_flags::NONFINITE_REJECTED
    );
    assert_eq!(closed.truth.applied_u, [0.0; MAX_DOF]);
    let mut input = clocked(1, Some(10_000));
    input.answer.as_mut().unwrap().torque.dof = 3;
    let closed = node.finish(&input);
    assert_eq!(
        closed.events.iter().map(|e| e.kind).collect::<Vec<_>>(),
        [EventKind::MalformedTorque as u32]
    );
    let c = node.timing().counters();
    assert_eq!((c.nonfinite_torques, c.malformed_torques), (1, 1));
}

#[test]
fn lockstep_cycles_act_over_the_whole_period() {
    let s = scenario();
    let (mut node, mut reference) = (PlantNode::from_scenario(&s), plant());
    for k in 0..50 {
        node.finish(&lockstep(k, 2.0));
        let (u, _) = reference.saturate(&[2.0, 2.0, 0.0, 0.0, 0.0, 0.0, 0.0]);
        reference.step_period(s.time_of_cycle(k), &u);
    }
    assert_eq!(node.plant().q(), reference.q(), "bit for bit");
    assert_eq!(node.plant().dq(), reference.dq());
}

#[test]
fn the_lockstep_latency_model_splits_every_period_at_the_same_instant() {
    let s = scenario();
    let mut node = PlantNode::from_scenario(&s).with_lockstep_latency(300_000);
    let mut reference = plant();
    let mut previous = [0.0; MAX_DOF];
    for k in 0..50 {
        let u = [1.0 + k as f64, -1.0, 0.0, 0.0, 0.0, 0.0, 0.0];
        node.finish(&lockstep(k, 0.0).with_torque(&u));
        let t = s.time_of_cycle(k);
        reference.advance(t, 3e-4, &previous, reference.substeps_for(3e-4));
        let rest = reference.period() - 3e-4;
        reference.advance(t + 3e-4, rest, &u, reference.substeps_for(rest));
        previous = u;
    }
    assert_eq!(node.plant().q(), reference.q(), "bit for bit");
}

#[test]
fn a_diverged_state_brakes_and_stops_the_run_at_the_last_finite_state() {
    let mut s = scenario();
    s.plant.torque_limit = vec![f64::MAX, f64::MAX];
    let mut node = PlantNode::from_scenario(&s);
    let start = *node.plant().q();
    let closed = node.finish(&lockstep(0, f64::MAX));
    assert_eq!(closed.stop, Some("the plant's state diverged (not finite)"));
    assert_eq!(
        closed.events.iter().map(|e| e.kind).collect::<Vec<_>>(),
        [EventKind::StateDiverged as u32]
    );
    assert!(node.plant().braked() && node.plant().is_finite());
    assert_eq!(node.plant().q(), &start);
    assert!(node.timing().counters().safe_stop);
}

trait WithTorque {
    fn with_torque(self, u: &Joints) -> Self;
}

impl WithTorque for CycleInput {
    fn with_torque(mut self, u: &Joints) -> Self {
        self.answer.as_mut().unwrap().torque.u = *u;
        self
    }
}

#[test]
fn misses_are_explained_by_the_stamps_of_their_answers() {
    let mut s = scenario();
    s.plant.safety.hold_misses = 100;
    let mut node = PlantNode::from_scenario(&s);
    node.finish(&clocked(0, Some(10_000)));
    // Cycle 1: the controller got the state 1.2 ms late (woke late), answered at once.
    node.finish(&clocked_at(1, Some((1_300_000, 1_300_000)), 1.0).received_after(1_200_000));
    // Cycle 2: no answer by the deadline; it turns up during cycle 3, sent in time.
    node.finish(&clocked(2, None));
    let c = node.timing().counters().misses_by_cause;
    assert_eq!((c.controller_woke_late, c.controller_silent), (1, 1));
    let mut three = clocked(3, Some(10_000));
    let mut late = three.answer.unwrap();
    late.torque.answers = 2;
    late.torque.received_ns = 2 * PERIOD_NS + 400_000;
    late.torque.stamp_ns = 2 * PERIOD_NS + 500_000;
    three.unmatched.stale.drop_one(late);
    let closed = node.finish(&three);
    assert_eq!(closed.truth.flags, cycle_flags::STALE_REJECTED);
    let c = node.timing().counters().misses_by_cause;
    assert_eq!((c.controller_silent, c.torque_seen_late), (0, 1));
    assert_eq!(c.with_host_stall, 0);
    // A stall the plant noticed marks its cycle.
    let mut four = clocked(4, None);
    four.plant_stall_ns = 3_000_000;
    let closed = node.finish(&four);
    assert!(closed.truth.flags & cycle_flags::HOST_STALL != 0);
    assert_eq!(node.timing().counters().misses_by_cause.with_host_stall, 1);
}

trait Received {
    fn received_after(self, ns: u64) -> Self;
}

impl Received for CycleInput {
    fn received_after(mut self, ns: u64) -> Self {
        let a = self.answer.as_mut().unwrap();
        a.torque.received_ns = self.sent_ns + ns;
        self
    }
}

/// Cycle 1 of a clocked run, answered by a torque with these stamps (ns from the
/// state's send, negative before it): received, sent, seen.
fn with_stamps(received: i64, sent: i64, seen: i64) -> CycleInput {
    let mut input = clocked(1, Some(0));
    let at = |offset: i64| input.sent_ns.checked_add_signed(offset).unwrap();
    let (received, sent, seen) = (at(received), at(sent), at(seen));
    let a = input.answer.as_mut().unwrap();
    (a.torque.received_ns, a.torque.stamp_ns, a.seen_ns) = (received, sent, seen);
    input
}

#[test]
fn a_torque_with_impossible_stamps_is_rejected_as_a_miss_and_counted() {
    let cases = [
        // Sent (and received) before the state was sent.
        ((-5_000, -5_000, 20_000), StampFault::SentBeforeStateSent),
        // Received before the state was sent, sent after it.
        (
            (-5_000, 20_000, 30_000),
            StampFault::ReceivedBeforeStateSent,
        ),
        // Received after the torque was sent.
        ((30_000, 20_000, 40_000), StampFault::ReceivedAfterSent),
        // Sent after the plant saw it: in the future of the plant's clock.
        ((10_000, 50_000, 20_000), StampFault::SentAfterSeen),
    ];
    for ((received, sent, seen), fault) in cases {
        let mut node = PlantNode::from_scenario(&scenario());
        node.finish(&clocked(0, Some(10_000)));
        let closed = node.finish(&with_stamps(received, sent, seen));
        assert_eq!(
            closed.truth.flags,
            cycle_flags::MISSED | cycle_flags::STAMPS_REJECTED,
            "{fault}"
        );
        assert_eq!(closed.truth.latency_ns, 0, "{fault}");
        assert_eq!(
            closed.truth.applied_u[0], 1.0,
            "{fault}: the last torque is held"
        );
        let events: Vec<_> = closed.events.iter().map(|e| (e.kind, e.value)).collect();
        assert_eq!(
            events,
            [
                (EventKind::ImpossibleStamps as u32, fault as u64),
                (EventKind::DeadlineMissed as u32, 1)
            ],
            "{fault}"
        );
        let c = node.timing().counters();
        assert_eq!(
            (c.on_time, c.deadline_misses, c.impossible_stamp_torques),
            (1, 1, 1),
            "{fault}"
        );
        assert_eq!(c.misses_by_cause.contract_violated, 1, "{fault}");
        assert_eq!(c.misses_by_cause.controller_silent, 0, "{fault}");
        // Only cycle 0 reached the histograms: nothing from the rejected torque.
        let hops = c.hops_us.unwrap();
        assert!(
            hops.answer.max < 11.0 && c.latency_us.unwrap().max < 11.0,
            "{fault}: {c:?}"
        );
    }
}

#[test]
fn a_torque_with_zero_stamps_is_rejected_and_no_hop_is_recorded() {
    for (received_ns, stamp_ns) in [(0, 1_020_000), (1_010_000, 0)] {
        let mut node = PlantNode::from_scenario(&scenario());
        let mut input = clocked(1, Some(20_000));
        let t = &mut input.answer.as_mut().unwrap().torque;
        (t.received_ns, t.stamp_ns) = (received_ns, stamp_ns);
        let closed = node.finish(&input);
        assert_eq!(
            closed.truth.flags,
            cycle_flags::MISSED | cycle_flags::STAMPS_REJECTED
        );
        assert_eq!(closed.events[0].value, StampFault::Zero as u64);
        let c = node.timing().counters();
        assert_eq!((c.on_time, c.impossible_stamp_torques), (0, 1));
        assert_eq!(
            (c.hops_us, c.latency_us, c.round_trip_us),
            (None, None, None)
        );
    }
}

#[test]
fn impossible_stamps_count_toward_the_brake() {
    let s = scenario();
    let hold = s.plant.safety.hold_misses as u64;
    let mut node = PlantNode::from_scenario(&s);
    node.finish(&clocked(0, Some(10_000)));
    for k in 1..=hold + 1 {
        let mut input = clocked(k, Some(20_000));
        input.answer.as_mut().unwrap().torque.received_ns = 0;
        node.finish(&input);
    }
    let c = node.timing().counters();
    assert_eq!(c.impossible_stamp_torques, hold + 1);
    assert!(c.safe_stop && node.plant().braked());
}

#[test]
fn torques_answering_a_future_cycle_are_counted_as_a_contract_violation() {
    let mut node = PlantNode::from_scenario(&scenario());
    node.finish(&clocked(0, Some(10_000)));
    // Cycle 1 gets only torques claiming to answer cycles 2 and 5.
    let mut one = clocked(1, None);
    for answers in [2, 5] {
        one.unmatched.future.count += 1;
        one.unmatched.future.furthest = answers;
    }
    let closed = node.finish(&one);
    assert_eq!(
        closed.truth.flags,
        cycle_flags::MISSED | cycle_flags::FUTURE_REJECTED
    );
    let events: Vec<_> = closed.events.iter().map(|e| (e.kind, e.value)).collect();
    assert_eq!(
        events,
        [
            (EventKind::FutureTorque as u32, 5),
            (EventKind::DeadlineMissed as u32, 1)
        ]
    );
    // Cycle 2 gets one beside its own answer: counted, and the answer applies.
    let mut two = clocked(2, Some(10_000));
    two.unmatched.future = runtime::answer_match::FutureAnswers {
        count: 1,
        furthest: 9,
    };
    let closed = node.finish(&two);
    assert_eq!(closed.truth.flags, cycle_flags::FUTURE_REJECTED);
    let c = node.timing().counters();
    assert_eq!((c.future_torques, c.on_time, c.deadline_misses), (3, 2, 1));
    assert_eq!(
        (
            c.misses_by_cause.contract_violated,
            c.misses_by_cause.controller_silent
        ),
        (1, 0)
    );
}

#[test]
fn every_cycle_counts_its_saturated_torque_in_lockstep_too() {
    let mut node = PlantNode::from_scenario(&scenario());
    for k in 0..5 {
        let closed = node.finish(&lockstep(k, 1e6));
        assert_eq!(closed.truth.flags, cycle_flags::SATURATED);
    }
    node.finish(&lockstep(5, 1.0));
    assert_eq!(node.timing().counters().saturated_cycles, 5);
    let report = node.report(Mode::Lockstep, Default::default(), 0.5, 0.5);
    assert_eq!(report.counters.saturated_cycles, 5);
    assert_eq!(report.cycles_per_s, Some(12.0), "6 cycles in 0.5 s");
}
