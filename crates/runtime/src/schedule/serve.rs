//! The controller's side of every schedule: wait for a state, answer it, repeat. What
//! the serving process does besides (watch the plant's liveness, notice the end of the
//! run, inject a delay before answering) is its [`Supervision`]; the loop itself is the
//! same for every controller and every transport.

use crate::clock::now_ns;
use crate::node::ControllerCycle;
use crate::transport::ControllerPort;
use crate::wait::WaitOutcome;
use anyhow::Result;
use ipc_types::messages::State;

/// What the serving process does around the answers, with its port `P` at hand.
pub trait Supervision<P> {
    /// Just before an answer is sent (a delay injector waits here).
    fn before_send(&mut self) {}
    /// After an answer to `state` was sent.
    fn answered(&mut self, _port: &mut P, _state: &State) {}
    /// No state came for a while: `Some(reason)` ends the loop cleanly, an error fails it.
    fn idle(&mut self, _port: &mut P) -> Result<Option<String>> {
        Ok(None)
    }
}

/// Serves without supervision (a benchmark's peer: the stream's end ends it).
impl<P> Supervision<P> for () {}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Serve {
    /// How long a wait may last before [`Supervision::idle`] is asked.
    pub check_every_ns: u64,
    /// The control period when states come on a clock: the next one is expected one
    /// period after the last one's stamp (hybrid waits sleep until just before it).
    pub period_ns: Option<u64>,
}

/// Why serving ended.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum ServeEnd {
    /// The supervision ended it, for this reason.
    Stopped(String),
    /// The plant closed the stream.
    PeerClosed,
    /// SIGINT/SIGTERM.
    Interrupted,
}

impl Serve {
    /// Answers states until the supervision, the transport or a signal ends it; returns
    /// why, and how many states were answered.
    pub fn run<P: ControllerPort>(
        &self,
        controller: &mut impl ControllerCycle,
        port: &mut P,
        supervision: &mut impl Supervision<P>,
    ) -> Result<(ServeEnd, u64)> {
        let mut answered = 0;
        let mut expected_ns = None;
        loop {
            port.prepare()?;
            let until_ns = now_ns() + self.check_every_ns;
            match port.wait_state_warming(expected_ns, until_ns, &mut || controller.warm())? {
                WaitOutcome::Ready((state, received_ns)) => {
                    let mut answer = controller.answer(&state, received_ns);
                    supervision.before_send();
                    port.send_answer(&mut answer)?;
                    supervision.answered(port, &state);
                    answered += 1;
                    expected_ns = self.period_ns.map(|p| state.stamp_ns + p);
                }
                WaitOutcome::TimedOut => {
                    if let Some(reason) = supervision.idle(port)? {
                        return Ok((ServeEnd::Stopped(reason), answered));
                    }
                }
                WaitOutcome::PeerClosed => return Ok((ServeEnd::PeerClosed, answered)),
                WaitOutcome::Interrupted => return Ok((ServeEnd::Interrupted, answered)),
            }
        }
    }
}
