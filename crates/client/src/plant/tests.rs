use super::*;
use ipc_types::messages::Torque;
use runtime::node::{Answer, CycleInput, PlantCycle};
use std::ffi::CStr;

/// What the robot's callbacks saw.
#[derive(Default)]
struct Seen {
    reads: u64,
    commands: Vec<HilRobotCommand>,
    fail_write_at: Option<u64>,
}

/// # Safety
/// `user` is a `Seen`; `q` and `dq` hold `dof` doubles.
unsafe extern "C" fn read(
    user: *mut c_void,
    k: u64,
    _t: f64,
    dof: u32,
    q: *mut f64,
    dq: *mut f64,
) -> c_int {
    // SAFETY: the test passes a `Seen` and the library arrays of MAX_DOF doubles.
    unsafe {
        let seen = &mut *user.cast::<Seen>();
        seen.reads += 1;
        for j in 0..dof as usize {
            *q.add(j) = k as f64;
            *dq.add(j) = -(j as f64);
        }
    }
    0
}

/// # Safety
/// `user` is a `Seen`; `command` and `truth` are valid.
unsafe extern "C" fn write(
    user: *mut c_void,
    command: *const HilRobotCommand,
    truth: *mut HilRobotTruth,
) -> c_int {
    // SAFETY: as for `read`.
    unsafe {
        let seen = &mut *user.cast::<Seen>();
        seen.commands.push(*command);
        (*truth).known = HIL_TRUTH_QDD;
        (*truth).qdd = [1.5; MAX_DOF];
        (*truth).disturbance = [9.0; MAX_DOF];
        if seen.fail_write_at == Some((*command).k) {
            return 7;
        }
    }
    0
}

fn scenario() -> Scenario {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../scenarios/two_link.toml");
    let mut s = Scenario::load(path).unwrap();
    s.plant.safety.hold_misses = 1;
    s
}

/// Cycle `k` of a 1 kHz clocked run, answered 200 us after its tick with `u` if any.
fn cycle(k: u64, u: Option<[f64; 2]>) -> CycleInput {
    let tick = k * 1_000_000;
    CycleInput {
        k,
        tick_ns: tick,
        sent_ns: tick,
        deadline_ns: Some(tick + 1_000_000),
        answer: u.map(|u| Answer {
            torque: Torque {
                answers: k,
                stamp_ns: tick + 200_000,
                received_ns: tick + 100_000,
                controller_id: 3,
                dof: 2,
                flags: 0,
                u: [u[0], u[1], 0.0, 0.0, 0.0, 0.0, 0.0],
            },
            seen_ns: tick + 200_000,
        }),
        unmatched: Default::default(),
        plant_stall_ns: 0,
    }
}

fn node(seen: &mut Seen) -> RobotNode<Callbacks> {
    let callbacks = Callbacks {
        user: (seen as *mut Seen).cast(),
        read_state: read,
        write_torque: write,
        dof: 2,
    };
    RobotNode::from_scenario(callbacks, &scenario())
}

/// The C robot is told each decision with its torques, instants and brake as
/// `hil_robot_command_t` says, its state is what it measured, and of its truth only
/// what it marked known, for its joints, is kept.
#[test]
fn the_c_robot_is_told_each_decision_and_its_truth_is_kept_as_marked() {
    let mut seen = Seen::default();
    let mut node = node(&mut seen);
    let mut truths = Vec::new();
    for (k, u) in [(0, Some([1e6, 1.0])), (1, None), (2, None), (3, None)] {
        let state = node.state(k, k * 1_000_000);
        assert_eq!(
            (state.q[..3].to_vec(), state.dq[1]),
            (vec![k as f64, k as f64, 0.0], -1.0)
        );
        let closed = node.finish(&cycle(k, u));
        assert_eq!(closed.stop, None);
        truths.push(closed.truth);
    }
    drop(node);
    assert_eq!(seen.reads, 4);
    let c = &seen.commands;
    let decisions: Vec<u32> = c.iter().map(|c| c.decision).collect();
    assert_eq!(
        decisions,
        [
            HIL_DECISION_APPLY,
            HIL_DECISION_HOLD,
            HIL_DECISION_ENGAGE_BRAKE,
            HIL_DECISION_STAY_BRAKED
        ]
    );
    let limit = scenario().plant.torque_limit[0];
    assert_eq!((c[0].saturated, c[0].u[0], c[0].u[1]), (1, limit, 1.0));
    assert_eq!((c[0].locked_before, c[0].locked, c[0].at_s), (0, 0, 2e-4));
    assert_eq!((c[1].u, c[1].at_s, c[1].locked), (c[0].u, 0.0, 0));
    assert_eq!((c[2].u_before, c[2].locked_before), (c[0].u, 0));
    assert_eq!((c[2].u, c[2].locked, c[2].at_s), ([0.0; MAX_DOF], 1, 1e-3));
    assert_eq!((c[3].locked_before, c[3].locked), (1, 1));
    assert!(c.iter().all(|c| c.dof == 2 && c.k as f64 / 1000.0 == c.t));
    assert_eq!(&truths[0].qdd[..3], &[1.5, 1.5, 0.0]);
    assert_eq!(truths[0].disturbance, [0.0; MAX_DOF], "not marked known");
}

/// A callback returning non-zero stops the run at that cycle, saying which and what it
/// returned; no call is made after it.
#[test]
fn a_callback_returning_non_zero_stops_the_run_saying_so() {
    let mut seen = Seen {
        fail_write_at: Some(1),
        ..Seen::default()
    };
    let mut node = node(&mut seen);
    node.state(0, 0);
    assert_eq!(node.finish(&cycle(0, Some([0.0, 0.0]))).stop, None);
    node.state(1, 1_000_000);
    assert!(node.finish(&cycle(1, Some([0.0, 0.0]))).stop.is_some());
    assert_eq!(
        node.failure().unwrap(),
        "write_torque failed at cycle 1: it returned 7"
    );
    node.state(2, 2_000_000);
    node.finish(&cycle(2, Some([0.0, 0.0])));
    drop(node);
    assert_eq!((seen.reads, seen.commands.len()), (2, 2));
}

fn last_error() -> String {
    // SAFETY: hil_last_error returns a NUL-terminated string, never null.
    unsafe { CStr::from_ptr(crate::status::hil_last_error()) }
        .to_string_lossy()
        .into_owned()
}

/// A missing robot or callback, and a scenario that does not load, are refused before
/// the run starts, each with its status and message.
#[test]
fn a_bad_robot_or_scenario_is_refused_before_the_run() {
    // SAFETY: null and valid strings and robots, as the contract allows.
    unsafe {
        let code = hil_plant_run(std::ptr::null(), std::ptr::null(), std::ptr::null());
        assert_eq!(code, HilStatus::HIL_INVALID_ARGUMENT as c_int);
        assert_eq!(last_error(), "`robot` is NULL");
        let mut seen = Seen::default();
        let mut robot = HilRobot {
            user: (&mut seen as *mut Seen).cast(),
            read_state: Some(read),
            write_torque: None,
        };
        let code = hil_plant_run(c"r-1".as_ptr(), c"/no/such.toml".as_ptr(), &robot);
        assert_eq!(code, HilStatus::HIL_INVALID_ARGUMENT as c_int);
        assert!(
            last_error().contains("must both be set"),
            "{}",
            last_error()
        );
        robot.write_torque = Some(write);
        let code = hil_plant_run(c"r-1".as_ptr(), c"/no/such.toml".as_ptr(), &robot);
        assert_eq!(code, HilStatus::HIL_SCENARIO as c_int);
        assert!(last_error().contains("/no/such.toml"), "{}", last_error());
        assert_eq!((seen.reads, seen.commands.len()), (0, 0));
    }
}
