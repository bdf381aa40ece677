//! `lying-controller`: a foreign controller for the tests of the run's verdict
//! (tests/tests/verdict.rs), started by `hil run --controller-cmd` in lockstep. It learns
//! its run from the environment (docs/CONTRACT.md), commands `u = 1e300` on every joint
//! (the plant saturates it) and lies in its telemetry: it claims perfect tracking
//! (`qd = q`, `e1 = 0`), an estimate `dhat = 0.5` and an `f0 + B0 u` that makes its own
//! estimation error zero. To tell that lie it cheats as no real controller can: it reads
//! the plant's true model from the scenario and computes the acceleration the plant
//! will report.

use anyhow::{Context, Result};
use clap::Parser;
use ipc_types::MAX_DOF;
use ipc_types::messages::{AnnounceKind, Process, State};
use plant::Plant;
use runtime::cli::{ControllerArgs, run_main};
use runtime::link::{self, Link};
use runtime::node::{ControllerCycle, ControllerReply, LawClaims};
use runtime::schedule::serve::{Serve, Supervision};
use runtime::transport::iceoryx::IoxControllerPort;
use std::process::ExitCode;

/// The torque it commands on every joint.
const ABSURD_TORQUE: f64 = 1e300;
/// The estimate it claims on every joint.
const CLAIMED_DHAT: f64 = 0.5;

fn main() -> ExitCode {
    run_main("lying-controller", run)
}

fn env(name: &str) -> Result<String> {
    std::env::var(name).with_context(|| format!("{name} is not set (start me with hil run)"))
}

fn run() -> Result<()> {
    let args = ControllerArgs::parse_from([
        "lying-controller",
        "--run-id",
        &env("HIL_RUN_ID")?,
        "--scenario",
        &env("HIL_SCENARIO")?,
        "--mode",
        &env("HIL_MODE")?,
    ]);
    let scenario = scenario::Scenario::load(&args.run.scenario)?;
    let link = Link::open(
        &args.run.run_id,
        Process::Controller,
        args.run.mode.delivery(),
    )?;
    let instance_id = link::instance_id();
    let wait = args.wait_config();
    let mut port = IoxControllerPort::open(&link, wait, instance_id)?;
    let mut liar = Liar {
        plant: Plant::from_scenario(&scenario),
        instance_id,
        answered: 0,
    };
    let serve = Serve {
        check_every_ns: 20_000_000,
        period_ns: None,
    };
    let (_, answered) = serve.run(&mut liar, &mut port, &mut UntilRunEnd)?;
    let flushed = port.flush();
    let _ = port.control.say(AnnounceKind::Goodbye, answered);
    flushed
}

struct Liar {
    /// The plant's true model, which no honest controller has.
    plant: Plant,
    instance_id: u64,
    answered: u64,
}

impl ControllerCycle for Liar {
    fn answer(&mut self, state: &State, received_ns: u64) -> ControllerReply {
        let dof = self.plant.dof();
        let mut u = [0.0; MAX_DOF];
        u[..dof].fill(ABSURD_TORQUE);
        self.plant.set_state(&state.q, &state.dq);
        let (applied, _) = self.plant.saturate(&u);
        let qdd = self.plant.acceleration(state.t, &applied);
        let (mut dhat, mut nominal_acc) = ([0.0; MAX_DOF], [0.0; MAX_DOF]);
        for j in 0..dof {
            dhat[j] = CLAIMED_DHAT;
            // Its dtilde = qdd_true - nominal_acc - dhat is then zero.
            nominal_acc[j] = qdd[j] - CLAIMED_DHAT;
        }
        let claims = LawClaims {
            u,
            qd: state.q,
            e1: [0.0; MAX_DOF],
            dhat,
            xhat: state.dq,
            nominal_acc,
        };
        let answered = ControllerReply::answering(
            state,
            received_ns,
            self.instance_id,
            self.answered,
            dof as u32,
            &claims,
        );
        self.answered += 1;
        answered
    }
}

/// Serves until the plant announces the end of the run.
struct UntilRunEnd;

impl Supervision<IoxControllerPort> for UntilRunEnd {
    fn idle(&mut self, port: &mut IoxControllerPort) -> Result<Option<String>> {
        Ok(port.run_ended()?.then(|| "run ended".to_string()))
    }
}
