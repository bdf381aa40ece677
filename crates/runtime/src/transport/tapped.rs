//! Any plant port, watched: every state, answer, truth and event that passes through it is
//! also shown to a [`Tap`]. How a recorder sees a loop over a transport that does not
//! carry the monitoring streams (the socket), and how tests compare transports.

use super::{PlantPort, Tap};
use crate::node::{Answer, AnswerWait};
use crate::wait::WaitOutcome;
use anyhow::Result;
use ipc_types::messages::{Event, State, Truth};

pub struct TappedPort<P, T> {
    pub port: P,
    pub tap: T,
}

impl<P: PlantPort, T: Tap> PlantPort for TappedPort<P, T> {
    fn prepare(&mut self) -> Result<()> {
        self.port.prepare()
    }

    fn send_state(&mut self, state: State) -> Result<()> {
        self.tap.state(&state);
        self.port.send_state(state)
    }

    fn wait_answer(&mut self, wait: AnswerWait<'_>) -> Result<WaitOutcome<Answer>> {
        let waited = self.port.wait_answer(wait)?;
        if let WaitOutcome::Ready(answer) = &waited {
            self.tap.torque(&answer.torque);
        }
        Ok(waited)
    }

    fn send_truth(&mut self, truth: &Truth) -> Result<()> {
        self.tap.truth(truth);
        self.port.send_truth(truth)
    }

    fn send_event(&mut self, event: &Event) -> Result<()> {
        self.tap.event(event);
        self.port.send_event(event)
    }

    fn take_stall_ns(&mut self) -> u64 {
        self.port.take_stall_ns()
    }

    fn poll_announced(&mut self, hello: &mut dyn FnMut(u64)) -> Result<()> {
        self.port.poll_announced(hello)
    }

    fn started(&mut self, t0_ns: u64) -> Result<()> {
        self.port.started(t0_ns)
    }
}
