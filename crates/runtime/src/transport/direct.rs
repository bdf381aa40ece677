//! The controller called in place: the state goes straight into the controller node
//! and its answer straight back, in the plant's thread, with every message shown to a
//! [`Tap`] (the monitor's recorder) in the order a monitor process would see them.
//! No time passes between send and answer: the answer carries the state's stamp, so
//! the run is a pure function of the scenario. Under the lockstep schedule this is the
//! in-process runner, which a three-process lockstep run equals by construction: the
//! same nodes, the same schedule, the same recorder.

use super::{PlantPort, Tap, stamp};
use crate::node::{Answer, AnswerWait, ControllerCycle};
use crate::wait::WaitOutcome;
use anyhow::Result;
use ipc_types::messages::{Event, State, Truth};

pub struct Direct<C, T = ()> {
    pub controller: C,
    pub tap: T,
    pending: Option<Answer>,
}

impl<C: ControllerCycle, T: Tap> Direct<C, T> {
    pub fn new(controller: C, tap: T) -> Self {
        Direct {
            controller,
            tap,
            pending: None,
        }
    }
}

impl<C: ControllerCycle, T: Tap> PlantPort for Direct<C, T> {
    fn send_state(&mut self, state: State) -> Result<()> {
        self.tap.state(&state);
        let mut answered = self.controller.answer(&state, state.stamp_ns);
        stamp(&mut answered, state.stamp_ns);
        self.tap.torque(&answered.torque);
        self.tap.telemetry(&answered.telemetry);
        self.pending = Some(Answer {
            torque: answered.torque,
            seen_ns: state.stamp_ns,
        });
        Ok(())
    }

    fn wait_answer(&mut self, mut wait: AnswerWait<'_>) -> Result<WaitOutcome<Answer>> {
        Ok(match self.pending.take() {
            Some(answer) => match wait.offer(answer) {
                Some(answer) => WaitOutcome::Ready(answer),
                None => WaitOutcome::TimedOut,
            },
            None => WaitOutcome::TimedOut,
        })
    }

    fn send_truth(&mut self, truth: &Truth) -> Result<()> {
        self.tap.truth(truth);
        Ok(())
    }

    fn send_event(&mut self, event: &Event) -> Result<()> {
        self.tap.event(event);
        Ok(())
    }
}
