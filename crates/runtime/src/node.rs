//! What a node is to the runtime: the plant's side of a control cycle ([`PlantCycle`])
//! and the controller's answer to a state ([`ControllerCycle`]). Nodes hold the logic
//! and no IPC; a schedule ([`crate::schedule`]) drives them over a transport
//! ([`crate::transport`]). The framework's own nodes are `plant::PlantNode` and
//! `controller::ControllerNode`; a user's simulator or controller implements the same
//! trait and runs under the same schedules, deadlines and faults.

pub use crate::answer_match::{Answer, AnswerWait, StaleTorques, UnmatchedTorques};
use ipc_types::MAX_DOF;
use ipc_types::messages::{Event, State, Telemetry, Torque, Truth};

/// Everything the schedule knows about cycle `k` when it hands it to the plant node.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CycleInput {
    pub k: u64,
    /// When cycle `k` was due to start (lockstep: when it did).
    pub tick_ns: u64,
    /// When state `k` was sent.
    pub sent_ns: u64,
    /// The cycle's deadline; `None` in lockstep, which waits however long it takes.
    pub deadline_ns: Option<u64>,
    /// The torque answering `k` that arrived in time, if any (the node still checks it).
    pub answer: Option<Answer>,
    /// Torques that did not answer `k` (earlier or future cycles), drained and dropped
    /// while waiting.
    pub unmatched: UnmatchedTorques,
    /// The longest stall the plant noticed while waiting for the answer (ns; 0: none).
    pub plant_stall_ns: u64,
}

/// What closing a cycle produced: the ground truth and the events to publish, and
/// whether the node stops the run (and why).
#[derive(Debug)]
pub struct CycleOutcome<'a> {
    pub truth: Truth,
    pub events: &'a [Event],
    pub stop: Option<&'static str>,
}

/// The plant's side of a control cycle: the state it publishes at the tick, and the
/// decision and integration once the answer (or its absence) is known.
pub trait PlantCycle {
    /// Cycles in the run.
    fn cycles(&self) -> u64;
    /// Control period (ns), the spacing of a clocked schedule's ticks.
    fn period_ns(&self) -> u64;
    /// The measured state at the start of cycle `k`, sent at `stamp_ns`.
    fn state(&self, k: u64, stamp_ns: u64) -> State;
    /// The deadline of a cycle that ticked at `tick_ns` and sent its state at `sent_ns`.
    fn deadline(&self, tick_ns: u64, sent_ns: u64) -> u64;
    /// Closes the cycle: judges the answer, decides (apply, hold, brake, re-arm),
    /// integrates the period and returns what to publish.
    fn finish(&mut self, input: &CycleInput) -> CycleOutcome<'_>;
    /// A controller announced itself (hello) with this instance id.
    fn controller_announced(&mut self, controller_id: u64);
    /// The plant itself reached a tick more than a period late (it was stalled).
    fn overrun(&mut self);
}

/// A torque and the telemetry that explains it, answering one state. The port stamps
/// both (`stamp_ns`) when it sends them.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ControllerReply {
    pub torque: Torque,
    pub telemetry: Telemetry,
}

/// What a control law says about one state: the torque and the claims that explain it
/// (the telemetry's payload).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LawClaims {
    pub u: [f64; MAX_DOF],
    pub qd: [f64; MAX_DOF],
    pub e1: [f64; MAX_DOF],
    pub dhat: [f64; MAX_DOF],
    pub xhat: [f64; MAX_DOF],
    pub nominal_acc: [f64; MAX_DOF],
}

impl ControllerReply {
    /// The `count`-th reply of controller `controller_id` (of `dof` joints) to `state`,
    /// received at `received_ns`; the port stamps it when it sends it. Inlined: it is on
    /// every cycle's path from state to torque, and called from other crates.
    #[inline]
    pub fn answering(
        state: &State,
        received_ns: u64,
        controller_id: u64,
        count: u64,
        dof: u32,
        claims: &LawClaims,
    ) -> Self {
        ControllerReply {
            torque: Torque {
                answers: state.seq,
                stamp_ns: 0,
                received_ns,
                controller_id,
                dof,
                flags: 0,
                u: claims.u,
            },
            telemetry: Telemetry {
                seq: state.seq,
                stamp_ns: 0,
                t: state.t,
                count,
                controller_id,
                dof,
                _reserved: 0,
                qd: claims.qd,
                e1: claims.e1,
                dhat: claims.dhat,
                xhat: claims.xhat,
                nominal_acc: claims.nominal_acc,
                u: claims.u,
            },
        }
    }
}

/// The controller's side of a control cycle: one answer per state.
pub trait ControllerCycle {
    /// Answers `state`, which the port received at `received_ns`.
    fn answer(&mut self, state: &State, received_ns: u64) -> ControllerReply;
    /// Computes what the next answer will need and changes nothing: called when a
    /// hybrid wait stops sleeping shortly before a state is due, it brings the answer's
    /// code and data back into the caches an idle millisecond evicted them from.
    fn warm(&self) {}
}
