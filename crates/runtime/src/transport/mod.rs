//! How the messages of a cycle travel. A transport has two ends: the plant's
//! ([`PlantPort`], driven by a schedule) and the controller's ([`ControllerPort`],
//! driven by [`crate::schedule::serve`]). Anything that watches a run without taking
//! part in it (the monitor) sees it through a [`Tap`].
//!
//! - [`iceoryx`]: iceoryx2 zero-copy services, between processes (what runs use) or
//!   between threads of one process.
//! - [`direct`]: the controller called in place, in the plant's thread: the in-process
//!   runner, equal to a three-process lockstep run by construction.
//! - [`uds`]: a Unix-domain socket carrying the messages' bytes (a baseline).
//! - [`monitoring`]: the truth and telemetry streams over iceoryx2, one by one or batched.
//! - [`tapped`]: any plant port, with a [`Tap`] watching what passes through it.

pub mod direct;
pub mod iceoryx;
pub mod monitoring;
pub mod tapped;
pub mod uds;

use crate::node::{Answer, AnswerWait, ControllerReply};
use crate::wait::WaitOutcome;
use anyhow::Result;
use ipc_types::messages::{Event, State, Telemetry, Torque, Truth};

/// The plant's end: what a schedule needs to carry one cycle.
pub trait PlantPort {
    /// Called before the wait for the next tick, off the critical path: a port may
    /// prepare the state sample here, so that publishing at the tick is only the send.
    fn prepare(&mut self) -> Result<()> {
        Ok(())
    }
    /// Publishes state `k` and wakes whoever waits for it.
    fn send_state(&mut self, state: State) -> Result<()>;
    /// Waits until `wait.until_ns` for the torque answering `wait.seq`. Every torque
    /// received goes through [`AnswerWait::offer`] (the one matching rule): those
    /// answering another cycle are drained and counted. A transport that carries
    /// nothing else may return `Closed` when the peer has gone.
    fn wait_answer(&mut self, wait: AnswerWait<'_>) -> Result<WaitOutcome<Answer>>;
    /// The longest stall this end noticed (its clock jumping while it spun) since the
    /// last call; 0 if none, or if it cannot tell.
    fn take_stall_ns(&mut self) -> u64 {
        0
    }
    /// Publishes the ground truth of a cycle (for the monitor only).
    fn send_truth(&mut self, truth: &Truth) -> Result<()>;
    fn send_event(&mut self, event: &Event) -> Result<()>;
    /// Calls `hello` with the instance id of every controller that announced itself
    /// since the last call.
    fn poll_announced(&mut self, _hello: &mut dyn FnMut(u64)) -> Result<()> {
        Ok(())
    }
    /// Cycle 0 runs at `t0_ns`: run time starts there.
    fn started(&mut self, _t0_ns: u64) -> Result<()> {
        Ok(())
    }
}

/// The controller's end.
pub trait ControllerPort {
    /// Called before waiting for a state: a port may prepare the answer's sample here.
    fn prepare(&mut self) -> Result<()> {
        Ok(())
    }
    /// Waits until `until_ns` for the next state, which is due at `expected_ns` if known,
    /// calling `warm` once if the wait stops sleeping before the state is due (see
    /// [`crate::node::ControllerCycle::warm`]; a port that never sleeps may ignore it).
    /// Returns the state with the time it was received.
    fn wait_state_warming(
        &mut self,
        expected_ns: Option<u64>,
        until_ns: u64,
        warm: &mut dyn FnMut(),
    ) -> Result<WaitOutcome<(State, u64)>>;
    /// [`ControllerPort::wait_state_warming`] with nothing to warm.
    fn wait_state(
        &mut self,
        expected_ns: Option<u64>,
        until_ns: u64,
    ) -> Result<WaitOutcome<(State, u64)>> {
        self.wait_state_warming(expected_ns, until_ns, &mut || {})
    }
    /// Stamps and sends an answer (the torque first: it is on the critical path).
    fn send_answer(&mut self, answered: &mut ControllerReply) -> Result<()>;
}

/// A watcher of a run's messages (the monitor), fed by a transport or a recorder.
pub trait Tap {
    fn state(&mut self, _state: &State) {}
    fn torque(&mut self, _torque: &Torque) {}
    fn truth(&mut self, _truth: &Truth) {}
    fn telemetry(&mut self, _telemetry: &Telemetry) {}
    fn event(&mut self, _event: &Event) {}
}

/// Watches nothing.
impl Tap for () {}

/// Sets the send stamp of an answer: the torque's and its telemetry's are the same instant.
#[inline]
pub fn stamp(answered: &mut ControllerReply, now_ns: u64) {
    answered.torque.stamp_ns = now_ns;
    answered.telemetry.stamp_ns = now_ns;
}
