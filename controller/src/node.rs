//! The controller's side of a control cycle: a state in, a torque and its telemetry
//! out, whatever transport carried the state. The observer is kept honest about what
//! the samples mean:
//! - joining a running plant (a restart), it starts from the measurement: bumpless;
//! - while the plant is braked the joints are locked and nothing is there to observe,
//!   so the observer restarts from the measurement every braked cycle instead of
//!   running its model against locked joints (no wind-up), and the torque that re-arms
//!   the plant continues the ones that qualified it;
//! - after a gap in the states (a stall lost some), it keeps its estimate but
//!   re-synchronises with the measurement rather than integrating the gap as one step.

use crate::Controller;
use ipc_types::messages::{State, plant_flags};
use runtime::node::{ControllerCycle, ControllerReply, LawClaims};

pub struct ControllerNode {
    controller: Controller,
    /// This incarnation (pid and start time); a new value tells the plant a fresh
    /// controller took over.
    instance_id: u64,
    answered: u64,
    last_seq: Option<u64>,
    /// The last state answered: what [`ControllerCycle::warm`] rehearses the next from.
    last_state: Option<State>,
}

impl ControllerNode {
    pub fn new(controller: Controller, instance_id: u64) -> Self {
        ControllerNode {
            controller,
            instance_id,
            answered: 0,
            last_seq: None,
            last_state: None,
        }
    }

    pub fn controller(&self) -> &Controller {
        &self.controller
    }

    /// States answered so far.
    pub fn answered(&self) -> u64 {
        self.answered
    }

    /// Restarts or re-synchronises the observer for what `state` says about the samples.
    fn observe(&mut self, state: &State) {
        let braked = state.flags & plant_flags::BRAKED != 0;
        match self.last_seq {
            None if state.seq > 0 => self.controller.reset_observer(&state.dq),
            _ if braked => self.controller.reset_observer(&state.dq),
            Some(last) if state.seq != last + 1 => self.controller.resync_observer(&state.dq),
            _ => {}
        }
        self.last_seq = Some(state.seq);
    }
}

impl ControllerCycle for ControllerNode {
    fn answer(&mut self, state: &State, received_ns: u64) -> ControllerReply {
        self.observe(state);
        let out = self.controller.step(state.t, &state.q, &state.dq);
        let dof = self.controller.dof() as u32;
        let claims = LawClaims {
            u: out.u,
            qd: out.qd,
            e1: out.e1,
            dhat: out.dhat,
            xhat: out.xhat,
            nominal_acc: out.nominal_acc,
        };
        let answered = ControllerReply::answering(
            state,
            received_ns,
            self.instance_id,
            self.answered,
            dof,
            &claims,
        );
        self.answered += 1;
        self.last_state = Some(*state);
        answered
    }

    fn warm(&self) {
        if let Some(last) = &self.last_state {
            self.controller.warm(last.t, &last.q, &last.dq);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testkit::*;

    fn node(name: &str) -> ControllerNode {
        ControllerNode::new(
            Controller::from_scenario(&paper_scenario(true), name).unwrap(),
            9,
        )
    }

    fn state(seq: u64, q: &[f64], dq: &[f64], braked: bool) -> State {
        State {
            seq,
            t: seq as f64 * 1e-3,
            dof: 2,
            flags: if braked { plant_flags::BRAKED } else { 0 },
            q: joints(q),
            dq: joints(dq),
            ..Default::default()
        }
    }

    /// A plant braked for 200 ms, then re-armed: the torque that re-arms it continues
    /// the ones that qualified it (it changes by about the law's own change per sample as
    /// the reference moves), whereas an observer left running against the locked joints
    /// winds its estimate up and the re-arming torque carries that wind-up (several N m).
    #[test]
    fn the_torque_is_continuous_across_a_rearm_for_every_observer() {
        let locked = |seq, braked| state(seq, &[0.1, 0.3], &[0.0, 0.0], braked);
        let rearm_torque = |name: &str, flagged: bool| {
            let mut n = node(name);
            let mut u = Vec::new();
            for k in 0..200 {
                u.push(n.answer(&locked(k, flagged), 0).torque.u);
            }
            (n.answer(&locked(200, false), 0).torque.u, u)
        };
        let max_diff =
            |a: &[f64], b: &[f64]| (0..2).map(|j| (a[j] - b[j]).abs()).fold(0.0, f64::max);
        for name in crate::registry::names() {
            let (rearmed, u) = rearm_torque(name, true);
            let step = max_diff(&rearmed, &u[199]);
            let per_sample = max_diff(&u[199], &u[198]);
            println!("{name}: step at re-arm {step:.2e} N m, per sample before {per_sample:.2e}");
            assert!(
                step <= 2.0 * per_sample + 1e-6,
                "{name}: torque step {step} N m at the re-arm (per sample before: {per_sample})"
            );
        }
        // Without the braked flag the same samples wind the SMDOB up: the check can fail.
        let (clean, _) = rearm_torque("smdob", true);
        let (wound, _) = rearm_torque("smdob", false);
        let offset = max_diff(&wound, &clean);
        println!("smdob wind-up offset at the re-arm: {offset:.2} N m");
        assert!(offset > 0.1, "no wind-up to compare with: {offset}");
    }

    /// Warming between states changes nothing: every controller answers the same states
    /// with the same torques and telemetry, bit for bit, warmed or not.
    #[test]
    fn warming_between_states_changes_no_answer() {
        for name in crate::registry::names() {
            let (mut plain, mut warmed) = (node(name), node(name));
            warmed.warm(); // before any state: nothing to rehearse
            for k in 0..300 {
                let t = k as f64 * 1e-3;
                let s = state(k, &[0.3 * t.sin(), 0.1 + t], &[0.3 * t.cos(), 1.0], false);
                warmed.warm();
                warmed.warm();
                let (a, b) = (plain.answer(&s, k), warmed.answer(&s, k));
                assert_eq!(a.torque, b.torque, "{name}: torque of state {k}");
                assert_eq!(a.telemetry, b.telemetry, "{name}: telemetry of state {k}");
            }
        }
    }

    /// A gap in the states keeps the disturbance estimate and re-synchronises the
    /// velocity estimate with the measurement.
    #[test]
    fn a_gap_in_the_states_resynchronises_the_observer_and_keeps_its_estimate() {
        let mut n = node("smdob");
        for k in 0..500 {
            let t = k as f64 * 1e-3;
            n.answer(&state(k, &[0.2 * t, 0.4], &[0.2, 0.0], false), 0);
        }
        let dhat = *n.controller().observer_estimate();
        let out = n.answer(&state(600, &[0.12, 0.4], &[1.5, -2.0], false), 0);
        assert_eq!(
            out.telemetry.dhat, dhat,
            "the estimate used after the gap is kept"
        );
        let xhat = *n.controller().observer_velocity();
        // After one step from xhat = dq the velocity estimate is within a step of dq.
        assert!(
            (xhat[0] - 1.5).abs() < 0.05 && (xhat[1] + 2.0).abs() < 0.05,
            "{xhat:?}"
        );
    }
}
