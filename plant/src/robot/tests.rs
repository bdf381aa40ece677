use super::*;
use crate::Plant;
use crate::PlantNode;
use crate::node::period::{Period, integrate};
use ipc_types::messages::{Event, Torque, Truth};
use runtime::node::Answer;

const PERIOD_NS: u64 = 1_000_000;

fn scenario() -> Scenario {
    let text = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../scenarios/two_link.toml"
    ))
    .unwrap();
    let mut s = Scenario::from_toml_str(&text).unwrap();
    s.plant.safety.hold_misses = 2;
    s.plant.safety.rearm_on_time = 2;
    s
}

/// A robot whose physics are the built-in plant's: it integrates what it is told the
/// way [`PlantNode`] integrates its own period.
struct Simulated {
    plant: Plant,
    commands: Vec<RobotCommand>,
}

impl Robot for Simulated {
    fn read_state(
        &mut self,
        _k: u64,
        _t: f64,
        q: &mut Joints,
        dq: &mut Joints,
    ) -> Result<(), String> {
        *q = *self.plant.q();
        *dq = *self.plant.dq();
        Ok(())
    }

    fn write_torque(&mut self, c: &RobotCommand) -> Result<RobotTruth, String> {
        let phase = |u: Option<Joints>| u.map_or(Phase::Locked, Phase::Torque);
        let period = Period {
            at_s: c.at_s,
            before: phase(c.before),
            after: phase(c.after),
            saturated: c.saturated,
        };
        let shown = period.acting();
        let truth = RobotTruth {
            qdd: Some(self.plant.acceleration(c.t, &shown)),
            disturbance: Some(self.plant.disturbance(c.t)),
        };
        integrate(&mut self.plant, c.t, &period);
        self.commands.push(*c);
        Ok(truth)
    }
}

fn torque(k: u64, u: f64, stamp_ns: u64, controller_id: u64) -> Torque {
    Torque {
        answers: k,
        stamp_ns,
        received_ns: stamp_ns,
        controller_id,
        dof: 2,
        flags: 0,
        u: [u, -u, 0.0, 0.0, 0.0, 0.0, 0.0],
    }
}

/// Cycle k of a 1 kHz clocked run, answered `after_ns` after its tick (sent and seen).
fn clocked(k: u64, answer: Option<(u64, f64, u64)>) -> CycleInput {
    let tick = k * PERIOD_NS;
    CycleInput {
        k,
        tick_ns: tick,
        sent_ns: tick,
        deadline_ns: Some(tick + PERIOD_NS),
        answer: answer.map(|(after_ns, u, id)| Answer {
            torque: torque(k, u, tick + after_ns, id),
            seen_ns: tick + after_ns,
        }),
        unmatched: Default::default(),
        plant_stall_ns: 0,
    }
}

/// A run through every decision: on time, saturated, late, silent, non-finite (the
/// brake), an announced controller re-arming, a wrong joint count, stale torques.
fn inputs() -> Vec<(CycleInput, Option<u64>)> {
    let mut inputs = vec![
        (clocked(0, Some((200_000, 1.0, 7))), None),
        (clocked(1, Some((300_000, 1e6, 7))), None),
        (clocked(2, Some((1_200_000, 1.0, 7))), None),
        (clocked(3, None), None),
        (clocked(4, Some((100_000, f64::NAN, 7))), None),
        (clocked(5, None), None),
        (clocked(6, Some((400_000, 2.0, 9))), Some(9)),
        (clocked(7, Some((150_000, 2.0, 9))), None),
    ];
    let mut wrong = clocked(8, Some((100_000, 1.0, 9)));
    wrong.answer.as_mut().unwrap().torque.dof = 3;
    inputs.push((wrong, None));
    for k in 9..40 {
        let mut input = clocked(k, Some((50_000 + 20_000 * (k % 7), 0.5 * k as f64, 9)));
        if k % 11 == 0 {
            input.unmatched.stale.count = 1;
        }
        inputs.push((input, None));
    }
    inputs
}

fn bits(truth: &Truth) -> String {
    format!("{truth:?}")
}

/// An event but for its wall-clock stamp (taken when it is raised).
fn unstamped(events: &[Event]) -> Vec<Event> {
    events.iter().map(|e| Event { stamp_ns: 0, ..*e }).collect()
}

/// A robot with the built-in plant's physics, driven by [`RobotNode`], goes through
/// the same states, truths, events and counters as [`PlantNode`] bit for bit: the
/// judgement and what the robot is told are the built-in plant's.
#[test]
fn a_robot_with_the_plants_physics_runs_as_the_built_in_plant_bit_for_bit() {
    let s = scenario();
    let mut builtin = PlantNode::from_scenario(&s);
    let robot = Simulated {
        plant: Plant::from_scenario(&s),
        commands: Vec::new(),
    };
    let mut driven = RobotNode::from_scenario(robot, &s);
    for (input, announced) in inputs() {
        if let Some(id) = announced {
            builtin.controller_announced(id);
            driven.controller_announced(id);
        }
        let k = input.k;
        assert_eq!(
            builtin.state(k, input.sent_ns),
            driven.state(k, input.sent_ns),
            "state {k}"
        );
        let a = builtin.finish(&input);
        let (truth_a, events_a, stop_a) = (bits(&a.truth), unstamped(a.events), a.stop);
        let b = driven.finish(&input);
        assert_eq!(truth_a, bits(&b.truth), "truth {k}");
        assert_eq!(events_a, unstamped(b.events), "events {k}");
        assert_eq!((stop_a, b.stop), (None, None));
    }
    assert_eq!(builtin.timing().counters(), driven.timing().counters());
    let records = |r: &[EventRecord]| -> Vec<_> {
        r.iter()
            .map(|e| (e.cycle, e.t.to_bits(), e.kind, e.source, e.value))
            .collect()
    };
    assert_eq!(records(builtin.events()), records(driven.events()));
    assert!(builtin.events().len() >= 6, "{:?}", builtin.events());
    let robot = driven.robot();
    assert_eq!(robot.plant.q(), builtin.plant().q(), "bit for bit");
    assert_eq!(robot.plant.dq(), builtin.plant().dq());
    let decisions: Vec<_> = robot.commands[..10].iter().map(|c| c.decision).collect();
    use Decision::*;
    assert_eq!(
        decisions,
        [
            Apply,
            Apply,
            Hold,
            Hold,
            EngageBrake,
            StayBraked,
            StayBraked,
            Rearm,
            Hold,
            Apply
        ]
    );
    let saturated = robot.commands[1];
    assert!(saturated.saturated && saturated.after.unwrap()[0] == s.plant.torque_limit[0]);
    let brake = robot.commands[4];
    assert_eq!(
        (brake.before, brake.after),
        (Some(robot.commands[1].after.unwrap()), None)
    );
    assert_eq!(
        brake.at_s,
        s.period_s(),
        "the brake engages at the deadline"
    );
}

/// A robot that fails, or measures a state that is not finite, ends the run at that
/// cycle with no further call, and the failure says where.
#[test]
fn a_failing_robot_stops_the_run_at_that_cycle() {
    struct Failing {
        fail_write_at: u64,
        nan_at: u64,
        writes: u64,
    }
    impl Robot for Failing {
        fn read_state(
            &mut self,
            k: u64,
            _t: f64,
            q: &mut Joints,
            _dq: &mut Joints,
        ) -> Result<(), String> {
            if k == self.nan_at {
                q[1] = f64::NAN;
            }
            Ok(())
        }
        fn write_torque(&mut self, c: &RobotCommand) -> Result<RobotTruth, String> {
            self.writes += 1;
            if c.k == self.fail_write_at {
                return Err("the arm refused".to_string());
            }
            Ok(RobotTruth::default())
        }
    }
    let s = scenario();
    let run = |fail_write_at, nan_at| {
        let robot = Failing {
            fail_write_at,
            nan_at,
            writes: 0,
        };
        let mut node = RobotNode::from_scenario(robot, &s);
        let mut stopped_at = None;
        for (input, _) in inputs() {
            node.state(input.k, input.sent_ns);
            if node.finish(&input).stop == Some(ROBOT_FAILED) {
                stopped_at = Some(input.k);
                break;
            }
        }
        (stopped_at, node.failure(), node.robot().writes)
    };
    let (at, why, writes) = run(3, u64::MAX);
    assert_eq!((at, writes), (Some(3), 4));
    assert_eq!(
        why.unwrap(),
        "write_torque failed at cycle 3: the arm refused"
    );
    let (at, why, writes) = run(u64::MAX, 5);
    assert_eq!(
        (at, writes),
        (Some(5), 5),
        "no torque written after the bad state"
    );
    assert_eq!(
        why.unwrap(),
        "read_state gave a state that is not finite at cycle 5 (joint 1)"
    );
    let (at, why, writes) = run(u64::MAX, u64::MAX);
    assert_eq!((at, why, writes), (None, None, inputs().len() as u64));
}
