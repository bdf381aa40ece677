//! Joins the plant's state and truth with the controller's telemetry into one
//! [`CycleRecord`] per cycle, in cycle order, and counts samples lost on the way
//! (gaps in each stream's sequence numbers; states come inside the truths, so a lost
//! truth is a lost state too and counts once).
//!
//! Every record's figures of merit (`qd`, `e1`, `f0 + B0 u`) come from the plant's
//! state and truth and the scenario ([`TruthModel`]), whether or not the telemetry came.
//! A cycle whose telemetry never comes (the controller was stalled or dead) is still
//! recorded once the plant is `lag` cycles further, flagged [`NO_TELEMETRY`]; it counts
//! for tracking and effort, not for the estimation error, which needs the controller's
//! estimate.

use crate::CycleRecord;
#[cfg(test)]
use crate::MAX_DOF;
use crate::truth::TruthModel;
use ipc_types::messages::{State, Telemetry, Truth};

pub use crate::record::NO_TELEMETRY;

const RING: usize = 1 << 16;

#[derive(Clone, Copy, Default)]
struct Slot {
    seq: u64,
    state: Option<State>,
    truth: Option<Truth>,
    telemetry: Option<Telemetry>,
}

/// Counts samples missing from one stream's contiguous sequence.
#[derive(Debug, Default, Clone, Copy)]
struct GapCounter {
    last: Option<u64>,
    lost: u64,
}

impl GapCounter {
    fn see(&mut self, seq: u64) {
        if let Some(last) = self.last
            && seq > last + 1
        {
            self.lost += seq - last - 1;
        }
        if self.last.is_none_or(|last| seq > last) {
            self.last = Some(seq);
        }
    }
}

pub struct Joiner {
    model: TruthModel,
    ring: Vec<Slot>,
    next: Option<u64>,
    /// Emit without telemetry once the plant's truth is this many cycles ahead
    /// (`u64::MAX`: wait until `flush`, as lockstep must).
    lag: u64,
    newest_truth: Option<u64>,
    truths: GapCounter,
    telemetry: GapCounter,
    telemetry_source: Option<u64>,
    without_telemetry: u64,
}

impl Joiner {
    pub fn new(model: TruthModel, lag: u64) -> Joiner {
        Joiner {
            model,
            ring: vec![
                Slot {
                    seq: u64::MAX,
                    ..Slot::default()
                };
                RING
            ],
            next: None,
            lag,
            newest_truth: None,
            truths: GapCounter::default(),
            telemetry: GapCounter::default(),
            telemetry_source: None,
            without_telemetry: 0,
        }
    }

    fn slot(&mut self, seq: u64) -> Option<&mut Slot> {
        // Older than what was already emitted: too late to join.
        if self.next.is_some_and(|n| seq < n) {
            return None;
        }
        let slot = &mut self.ring[seq as usize % RING];
        if slot.seq != seq {
            // Field by field: writing `None` sets a tag, a whole default slot is 1 KiB.
            slot.seq = seq;
            slot.state = None;
            slot.truth = None;
            slot.telemetry = None;
        }
        Some(slot)
    }

    pub fn on_state(&mut self, s: &State) {
        self.next.get_or_insert(s.seq);
        if let Some(slot) = self.slot(s.seq) {
            slot.state = Some(*s);
        }
    }

    pub fn on_truth(&mut self, t: &Truth) {
        self.truths.see(t.seq);
        self.newest_truth = Some(self.newest_truth.map_or(t.seq, |n| n.max(t.seq)));
        if let Some(slot) = self.slot(t.seq) {
            slot.truth = Some(*t);
        }
    }

    pub fn on_telemetry(&mut self, m: &Telemetry) {
        if self.telemetry_source != Some(m.controller_id) {
            // A new controller incarnation counts from 0 again.
            self.telemetry_source = Some(m.controller_id);
            self.telemetry.last = None;
        }
        self.telemetry.see(m.count);
        if let Some(slot) = self.slot(m.seq) {
            slot.telemetry = Some(*m);
        }
    }

    /// Samples lost in transport so far (gaps in any stream).
    pub fn lost(&self) -> u64 {
        self.truths.lost + self.telemetry.lost
    }

    /// Telemetry samples lost in transport so far.
    pub fn telemetry_lost(&self) -> u64 {
        self.telemetry.lost
    }

    /// Cycles recorded without the controller's telemetry.
    pub fn without_telemetry(&self) -> u64 {
        self.without_telemetry
    }

    /// The next cycle to emit.
    pub fn next_cycle(&self) -> Option<u64> {
        self.next
    }

    /// Emits, in order, every cycle that is complete or old enough to give up on its
    /// telemetry; when `flushing` (end of run, or the plant is gone), everything still
    /// pending. `emit(record, has_telemetry)`.
    pub fn emit(&mut self, flushing: bool, mut emit: impl FnMut(&CycleRecord, bool)) {
        let Some(newest) = self.newest_truth else {
            return;
        };
        while let Some(n) = self.next {
            if n > newest {
                return;
            }
            let give_up = flushing || newest.saturating_sub(n) >= self.lag;
            // By reference: a slot is 1 KiB, and this runs for every cycle.
            let slot = &self.ring[n as usize % RING];
            let here = slot.seq == n;
            let model = &self.model;
            match (
                here.then_some(slot.state.as_ref()).flatten(),
                here.then_some(slot.truth.as_ref()).flatten(),
                here.then_some(slot.telemetry.as_ref()).flatten(),
            ) {
                (Some(state), Some(truth), Some(telemetry)) => emit(
                    &CycleRecord::from_messages(state, truth, Some(telemetry), model),
                    true,
                ),
                (Some(state), Some(truth), None) if give_up => {
                    emit(
                        &CycleRecord::from_messages(state, truth, None, model),
                        false,
                    );
                    self.without_telemetry += 1;
                }
                // Lost state or truth (already counted as a gap): skip the cycle.
                (None, _, _) | (_, None, _) if give_up => {}
                _ => return,
            }
            self.next = Some(n + 1);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use scenario::{Shape, Signal};

    fn state(seq: u64) -> State {
        let mut q = [0.0; MAX_DOF];
        q[0] = seq as f64;
        let t = seq as f64 * 1e-3;
        State {
            seq,
            t,
            dof: 1,
            q,
            ..Default::default()
        }
    }
    fn truth(seq: u64) -> Truth {
        let t = seq as f64 * 1e-3;
        let (qdd, applied_u) = ([1.0; MAX_DOF], [2.0; MAX_DOF]);
        Truth {
            seq,
            t,
            dof: 1,
            latency_ns: 5,
            qdd,
            applied_u,
            ..Default::default()
        }
    }
    fn telemetry(seq: u64, count: u64) -> Telemetry {
        let (t, qd, e1, dhat) = (
            seq as f64 * 1e-3,
            [0.5; MAX_DOF],
            [0.25; MAX_DOF],
            [0.1; MAX_DOF],
        );
        let (nominal_acc, u) = ([0.9; MAX_DOF], [2.0; MAX_DOF]);
        let controller_id = 7;
        Telemetry {
            seq,
            t,
            count,
            controller_id,
            dof: 1,
            qd,
            e1,
            dhat,
            nominal_acc,
            u,
            ..Default::default()
        }
    }
    /// scenarios/one_link.toml with the reference `qd = 1`.
    fn model() -> TruthModel {
        let path = format!("{}/../scenarios/one_link.toml", env!("CARGO_MANIFEST_DIR"));
        let mut s = scenario::Scenario::load(path).unwrap();
        s.controller.reference = vec![Signal {
            offset: 1.0,
            amplitude: 0.0,
            omega: 0.0,
            shape: Shape::Constant,
        }];
        TruthModel::from_scenario(&s)
    }

    #[test]
    fn joins_out_of_order_arrivals_in_cycle_order() {
        let mut j = Joiner::new(model(), u64::MAX);
        for k in 0..10 {
            j.on_state(&state(k));
        }
        for k in (0..10).rev() {
            j.on_telemetry(&telemetry(k, k));
            j.on_truth(&truth(k));
        }
        let mut cycles = Vec::new();
        j.emit(false, |r, full| {
            assert!(full);
            cycles.push(r.cycle)
        });
        assert_eq!(cycles, (0..10).collect::<Vec<_>>());
        assert_eq!(j.lost(), 0);
    }

    #[test]
    fn waits_for_telemetry_then_gives_up_after_the_lag() {
        let mut j = Joiner::new(model(), 3);
        for k in 0..6 {
            j.on_state(&state(k));
            j.on_truth(&truth(k));
        }
        j.on_telemetry(&telemetry(0, 0));
        let mut got = Vec::new();
        j.emit(false, |r, full| {
            got.push((r.cycle, full, r.e1[0], r.claimed_e1[0]))
        });
        // Cycle 0 is complete; 1 and 2 are 3+ cycles old: recorded without telemetry.
        // Every e1 is the reference's (1.0 - q), whatever the telemetry claimed (0.25).
        assert_eq!(
            got,
            vec![
                (0, true, 1.0, 0.25),
                (1, false, 0.0, 0.0),
                (2, false, -1.0, 0.0)
            ]
        );
        assert_eq!(j.without_telemetry(), 2);
        let mut rest = Vec::new();
        j.emit(true, |r, _| rest.push(r.cycle));
        assert_eq!(rest, vec![3, 4, 5]);
    }

    #[test]
    fn gaps_in_each_stream_count_as_lost() {
        let mut j = Joiner::new(model(), u64::MAX);
        for k in [0, 1, 4, 5] {
            j.on_state(&state(k));
        }
        for k in [0, 1, 2, 3, 5] {
            j.on_truth(&truth(k));
        }
        for (k, count) in [(0, 0), (1, 1), (5, 5)] {
            j.on_telemetry(&telemetry(k, count));
        }
        // truth: 1 missing, telemetry: 3 missing; the states travel in the truths, so
        // their gaps are not counted again.
        assert_eq!(j.lost(), 4);
        let mut got = Vec::new();
        j.emit(true, |r, full| got.push((r.cycle, full)));
        assert_eq!(got, vec![(0, true), (1, true), (5, true)]);
    }

    #[test]
    fn a_new_controller_restarts_the_telemetry_count() {
        let mut j = Joiner::new(model(), u64::MAX);
        j.on_telemetry(&telemetry(0, 0));
        j.on_telemetry(&telemetry(1, 1));
        let mut restarted = telemetry(50, 0);
        restarted.controller_id = 8;
        j.on_telemetry(&restarted);
        assert_eq!(j.lost(), 0);
    }
}
