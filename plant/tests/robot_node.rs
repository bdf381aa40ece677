//! A robot driven by `RobotNode` allocates nothing per cycle: reading the state,
//! judging the torque and telling the robot are all on fixed arrays.

use dynamics::alloc_count::{CountingAlloc, allocations};
use ipc_types::messages::Torque;
use plant::{Joints, Robot, RobotCommand, RobotNode, RobotTruth};
use runtime::node::{Answer, CycleInput, PlantCycle};
use scenario::Scenario;

#[global_allocator]
static GLOBAL: CountingAlloc = CountingAlloc;

/// A robot that integrates nothing: it reports a fixed state and takes every command.
struct Still {
    applied: u64,
}

impl Robot for Still {
    fn read_state(
        &mut self,
        k: u64,
        _t: f64,
        q: &mut Joints,
        dq: &mut Joints,
    ) -> Result<(), String> {
        q[0] = k as f64 * 1e-3;
        dq[1] = 0.5;
        Ok(())
    }

    fn write_torque(&mut self, command: &RobotCommand) -> Result<RobotTruth, String> {
        self.applied += u64::from(command.after.is_some());
        Ok(RobotTruth {
            qdd: command.after,
            disturbance: None,
        })
    }
}

fn cycle(k: u64) -> CycleInput {
    let tick = k * 1_000_000;
    CycleInput {
        k,
        tick_ns: tick,
        sent_ns: tick,
        deadline_ns: Some(tick + 1_000_000),
        answer: Some(Answer {
            torque: Torque {
                answers: k,
                stamp_ns: tick + 150_000,
                received_ns: tick + 50_000,
                controller_id: 1,
                dof: 2,
                flags: 0,
                u: [0.5, -0.5, 0.0, 0.0, 0.0, 0.0, 0.0],
            },
            seen_ns: tick + 160_000,
        }),
        unmatched: Default::default(),
        plant_stall_ns: 0,
    }
}

#[test]
fn a_driven_robots_cycles_allocate_nothing() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../scenarios/two_link.toml");
    let s = Scenario::load(path).unwrap();
    let mut node = RobotNode::from_scenario(Still { applied: 0 }, &s);
    node.state(0, 0);
    node.finish(&cycle(0));
    let before = allocations();
    for k in 1..2000 {
        std::hint::black_box(node.state(k, k * 1_000_000));
        std::hint::black_box(node.finish(&cycle(k)).truth);
    }
    assert_eq!(allocations() - before, 0);
    assert_eq!(node.robot().applied, 2000);
    let before = allocations();
    std::hint::black_box(vec![0u8; 4]);
    assert!(allocations() > before, "the counter counts");
}
