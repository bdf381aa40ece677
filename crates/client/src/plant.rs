//! The plant's side of a run for C: a robot (a vendor SDK's arm, another simulator)
//! behind two callbacks, run as the run's plant by one call. The library owns the loop
//! the built-in plant owns (ticks, deadlines, the judgement of every torque, the
//! hold-then-brake policy, events, truth and the plant's report) through
//! `plant::RobotNode` under `runtime::deploy::run_plant`; the robot only measures its
//! state and acts on what it is told.

use crate::status::{Failure, HilStatus, OrStatus, guard, non_null, optional_str};
use controller::ControllerNode;
use ipc_types::MAX_DOF;
use plant::safety::Decision;
use plant::{Joints, Robot, RobotCommand, RobotNode, RobotTruth};
use runtime::deploy::{PlantSetup, Transport, run_plant};
use runtime::external_env;
use runtime::mode::Mode;
use scenario::Scenario;
use std::ffi::{c_char, c_int, c_void};

/// `hil_robot_command_t.decision`: the torque that arrived acts.
pub const HIL_DECISION_APPLY: u32 = 0;
/// A tolerated miss: the last accepted torque keeps acting.
pub const HIL_DECISION_HOLD: u32 = 1;
/// Too many misses: engage the brake at `at_s` (the held torque acts until then).
pub const HIL_DECISION_ENGAGE_BRAKE: u32 = 2;
/// The brake stays engaged.
pub const HIL_DECISION_STAY_BRAKED: u32 = 3;
/// An announced controller proved itself: release the brake at `at_s` and apply `u`.
pub const HIL_DECISION_REARM: u32 = 4;

/// `hil_robot_truth_t.known`: `qdd` holds the joints' acceleration.
pub const HIL_TRUTH_QDD: u32 = 1;
/// `hil_robot_truth_t.known`: `disturbance` holds the external disturbance.
pub const HIL_TRUTH_DISTURBANCE: u32 = 2;

/// What the robot does over cycle `k`'s period, once the library has judged the
/// cycle's torque exactly as the built-in plant judges it. A real arm applies `u` (or
/// locks its brake) on receipt; a simulator splits the period at `at_s`, `u_before`
/// (or the lock) acting until then. Torques are saturated at the scenario's limits;
/// entries beyond `dof` are 0.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HilRobotCommand {
    /// The cycle.
    pub k: u64,
    /// Its time (s).
    pub t: f64,
    pub dof: u32,
    /// `HIL_DECISION_*`.
    pub decision: u32,
    /// The instant the decision acts at, seconds into the period (0: from its start).
    pub at_s: f64,
    /// 1: the joints are locked (braked) until `at_s`; `u_before` is then 0.
    pub locked_before: u32,
    /// 1: the joints are locked from `at_s` on; `u` is then 0.
    pub locked: u32,
    /// 1: the accepted torque was clipped at the actuator limit.
    pub saturated: u32,
    pub _reserved: u32,
    /// The torque acting until `at_s`.
    pub u_before: [f64; MAX_DOF],
    /// The torque acting from `at_s` to the end of the period.
    pub u: [f64; MAX_DOF],
}

/// What the robot may know of a cycle besides its encoders, for the monitor's ground
/// truth: set `known` to the `HIL_TRUTH_*` bits of the arrays it filled (zeroed before
/// the call; what is not known is recorded as zeros).
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HilRobotTruth {
    pub known: u32,
    pub _reserved: u32,
    /// The joints' acceleration at the cycle's state.
    pub qdd: [f64; MAX_DOF],
    /// The external disturbance at the cycle's time.
    pub disturbance: [f64; MAX_DOF],
}

/// `hil_robot_t.read_state`.
type ReadState = unsafe extern "C" fn(*mut c_void, u64, f64, u32, *mut f64, *mut f64) -> c_int;

/// `hil_robot_t.write_torque`.
type WriteTorque =
    unsafe extern "C" fn(*mut c_void, *const HilRobotCommand, *mut HilRobotTruth) -> c_int;

/// A robot's driver: its two callbacks and the pointer they are given. Both run in the
/// loop's thread, on the cycle's path: neither may block for long, and neither may
/// throw or unwind.
#[repr(C)]
pub struct HilRobot {
    pub user: *mut c_void,
    /// The measured state at tick `k` (time `t`): `dof` entries of `q` and `dq` (arrays
    /// of `HIL_MAX_DOF`, zeroed). 0 on success; anything else ends the run.
    pub read_state: Option<
        unsafe extern "C" fn(
            user: *mut c_void,
            k: u64,
            t: f64,
            dof: u32,
            q: *mut f64,
            dq: *mut f64,
        ) -> c_int,
    >,
    /// Acts on cycle `command->k`'s decision; may fill `truth`. 0 on success; anything
    /// else ends the run.
    pub write_torque: Option<
        unsafe extern "C" fn(
            user: *mut c_void,
            command: *const HilRobotCommand,
            truth: *mut HilRobotTruth,
        ) -> c_int,
    >,
}

/// The C robot behind `plant::Robot`.
struct Callbacks {
    user: *mut c_void,
    read_state: ReadState,
    write_torque: WriteTorque,
    dof: u32,
}

fn decision_code(decision: Decision) -> u32 {
    match decision {
        Decision::Apply => HIL_DECISION_APPLY,
        Decision::Hold => HIL_DECISION_HOLD,
        Decision::EngageBrake => HIL_DECISION_ENGAGE_BRAKE,
        Decision::StayBraked => HIL_DECISION_STAY_BRAKED,
        Decision::Rearm => HIL_DECISION_REARM,
    }
}

fn returned(code: c_int) -> Result<(), String> {
    if code == 0 {
        Ok(())
    } else {
        Err(format!("it returned {code}"))
    }
}

impl Robot for Callbacks {
    fn read_state(
        &mut self,
        k: u64,
        t: f64,
        q: &mut Joints,
        dq: &mut Joints,
    ) -> Result<(), String> {
        // SAFETY: the caller of `hil_plant_run` vouches for the callback and its `user`;
        // both arrays hold MAX_DOF doubles.
        returned(unsafe {
            (self.read_state)(self.user, k, t, self.dof, q.as_mut_ptr(), dq.as_mut_ptr())
        })
    }

    fn write_torque(&mut self, c: &RobotCommand) -> Result<RobotTruth, String> {
        let command = HilRobotCommand {
            k: c.k,
            t: c.t,
            dof: self.dof,
            decision: decision_code(c.decision),
            at_s: c.at_s,
            locked_before: u32::from(c.before.is_none()),
            locked: u32::from(c.after.is_none()),
            saturated: u32::from(c.saturated),
            _reserved: 0,
            u_before: c.before.unwrap_or([0.0; MAX_DOF]),
            u: c.after.unwrap_or([0.0; MAX_DOF]),
        };
        let mut truth = HilRobotTruth {
            known: 0,
            _reserved: 0,
            qdd: [0.0; MAX_DOF],
            disturbance: [0.0; MAX_DOF],
        };
        // SAFETY: as for `read_state`; both pointers are valid for the call.
        returned(unsafe { (self.write_torque)(self.user, &command, &mut truth) })?;
        let dof = self.dof as usize;
        let known = |bit: u32, values: &Joints| {
            (truth.known & bit != 0).then(|| {
                let mut out = [0.0; MAX_DOF];
                out[..dof].copy_from_slice(&values[..dof]);
                out
            })
        };
        Ok(RobotTruth {
            qdd: known(HIL_TRUTH_QDD, &truth.qdd),
            disturbance: known(HIL_TRUTH_DISTURBANCE, &truth.disturbance),
        })
    }
}

/// Runs the robot as the run's plant, from its first cycle to its end.
fn run(run_id: Option<&str>, scenario: Option<&str>, robot: &HilRobot) -> Result<(), Failure> {
    let (Some(read_state), Some(write_torque)) = (robot.read_state, robot.write_torque) else {
        return Err(Failure::fixed(
            HilStatus::HIL_INVALID_ARGUMENT,
            c"the robot's read_state and write_torque must both be set",
        ));
    };
    let args = external_env::plant_args(run_id, scenario, |name| std::env::var(name).ok())
        .or_status(HilStatus::HIL_ENVIRONMENT)?;
    let s = Scenario::load(&args.run.scenario)
        .map_err(|e| Failure::new(HilStatus::HIL_SCENARIO, e.to_string().replace('\n', " ")))?;
    if args.looping.transport == Transport::Local {
        return Err(Failure::fixed(
            HilStatus::HIL_ENVIRONMENT,
            c"HIL_TRANSPORT=local calls the built-in controller in the built-in plant; a robot's plant needs iceoryx2 or uds",
        ));
    }
    if args.latency.is_some() && args.run.mode != Mode::Lockstep {
        return Err(Failure::fixed(
            HilStatus::HIL_ENVIRONMENT,
            c"HIL_LATENCY is a lockstep latency model; in real time the latency is measured",
        ));
    }
    if let Some(dir) = &args.run.out {
        runtime::out_file::check_writable_dir(dir).or_status(HilStatus::HIL_ENVIRONMENT)?;
    }
    runtime::cli::join_as_run_process();
    let callbacks = Callbacks {
        user: robot.user,
        read_state,
        write_torque,
        dof: s.dof() as u32,
    };
    let mut node = RobotNode::from_scenario(callbacks, &s)
        .with_lockstep_latency(args.latency.unwrap_or_default().0);
    let setup = PlantSetup::from_args(&args);
    let ran = run_plant(
        &setup,
        &mut node,
        None::<(ControllerNode, u64)>,
        |node, run| {
            run.write_timing(args.run.out.as_deref(), |realtime, cpu_share, wall_s| {
                node.report(args.run.mode, realtime, cpu_share, wall_s)
            })
        },
    );
    if let Some(why) = node.failure() {
        return Err(Failure::new(
            HilStatus::HIL_ROBOT,
            format!("the run stopped: the robot's {why}"),
        ));
    }
    let end = ran.or_status(HilStatus::HIL_TRANSPORT)?.end;
    if end.interrupted {
        return Err(Failure::new(
            HilStatus::HIL_INTERRUPTED,
            format!("interrupted at cycle {}", end.cycles_run),
        ));
    }
    Ok(())
}

/// Runs the robot as the plant of the run `hil run --plant-cmd` started this process
/// for, and returns at the end of the run. `run_id` and `scenario` (NULL: `HIL_RUN_ID`
/// and `HIL_SCENARIO`), the rest from the environment (`HIL_MODE`, `HIL_CPU`,
/// `HIL_FIFO`, `HIL_OUT`, ...: docs/CONTRACT.md; unset, the built-in plant's
/// defaults). Like the built-in plant it pins itself and takes SCHED_FIFO as asked,
/// handles SIGINT, SIGTERM and SIGHUP, dies with the run's supervisor, waits for the
/// controller (and monitor), ticks every cycle, judges every torque, holds and brakes,
/// publishes the truth and the events, and writes `plant_timing.json` under `HIL_OUT`.
///
/// `HIL_OK` at the end of the run; `HIL_ROBOT` when a callback returned non-zero or
/// measured a state that is not finite (no callback is made after that: the robot's
/// own safety takes over); `HIL_INTERRUPTED`; `HIL_ENVIRONMENT`, `HIL_SCENARIO`,
/// `HIL_TRANSPORT` (no controller in time, a live plant already) before or during the
/// run. `hil_last_error()` says what happened.
///
/// # Safety
/// `run_id` and `scenario` are null or NUL-terminated strings; `robot` points to a
/// valid `hil_robot_t` whose callbacks may be called with its `user` until the call
/// returns.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn hil_plant_run(
    run_id: *const c_char,
    scenario: *const c_char,
    robot: *const HilRobot,
) -> c_int {
    guard(|| {
        non_null(robot, "robot")?;
        // SAFETY: the caller's contract for both strings and the robot.
        let (run_id, scenario, robot) = unsafe {
            (
                optional_str(run_id, "run_id")?,
                optional_str(scenario, "scenario")?,
                &*robot,
            )
        };
        run(run_id, scenario, robot)
    })
}

#[cfg(test)]
mod tests;
