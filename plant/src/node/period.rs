//! What acts on the joints over one period once the cycle is decided, and its
//! integration in two parts split at the decision's instant.

use crate::safety::Decision;
use crate::{Joints, MAX_DOF, Plant};

/// What holds the joints over part of a period.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) enum Phase {
    /// This (saturated) actuator torque acts.
    Torque(Joints),
    /// The brake locks the joints.
    Locked,
}

impl Phase {
    pub(super) fn torque(self) -> Joints {
        match self {
            Phase::Torque(u) => u,
            Phase::Locked => [0.0; MAX_DOF],
        }
    }
}

/// How a period is spent: `before` from its start to `at_s`, `after` from there to its end.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Period {
    pub(super) at_s: f64,
    pub(super) before: Phase,
    pub(super) after: Phase,
    /// The accepted torque was clipped at the actuator limit.
    pub(super) saturated: bool,
}

impl Period {
    /// The torque this cycle stands for: what acts after the decision, or before it when
    /// the decision comes at the very end (a brake at the deadline of the next tick).
    pub(super) fn acting(&self) -> Joints {
        if self.at_s > 0.0 && self.after == Phase::Locked && self.before != Phase::Locked {
            self.before.torque()
        } else {
            self.after.torque()
        }
    }
}

/// The period a decision gives: `accepted` is the torque that arrived (for `Apply` and
/// `Rearm`), acting from `at_s`; `previous` the torque acting so far.
pub(super) fn plan(
    plant: &Plant,
    decision: Decision,
    accepted: Option<Joints>,
    at_s: f64,
    previous: &Joints,
) -> Period {
    let at_s = at_s.clamp(0.0, plant.period());
    let whole = |phase| Period {
        at_s: 0.0,
        before: phase,
        after: phase,
        saturated: false,
    };
    match (decision, accepted) {
        (Decision::Apply | Decision::Rearm, Some(u)) => {
            let (torque, saturated) = plant.saturate(&u);
            Period {
                at_s,
                before: if decision == Decision::Rearm {
                    Phase::Locked
                } else {
                    Phase::Torque(*previous)
                },
                after: Phase::Torque(torque),
                saturated,
            }
        }
        (Decision::Hold, _) => whole(Phase::Torque(*previous)),
        (Decision::EngageBrake, _) => Period {
            at_s,
            before: Phase::Torque(*previous),
            after: Phase::Locked,
            saturated: false,
        },
        // StayBraked, or a torque decision without a torque (a policy bug): nothing acts.
        _ => whole(Phase::Locked),
    }
}

/// Integrates the period starting at `t`; the brake engages or releases at `at_s`.
pub(super) fn integrate(plant: &mut Plant, t: f64, period: &Period) {
    let length = plant.period();
    let run = |plant: &mut Plant, from: f64, dt: f64, phase: Phase| {
        if let Phase::Torque(u) = phase {
            plant.advance(from, dt, &u, plant.substeps_for(dt));
        }
    };
    if period.at_s > 0.0 {
        run(plant, t, period.at_s, period.before);
    }
    match (period.after, plant.braked()) {
        (Phase::Locked, false) => plant.engage_brake(),
        (Phase::Torque(_), true) => plant.release_brake(),
        _ => {}
    }
    let rest = length - period.at_s;
    match period.after {
        // A whole period keeps the scenario's substeps exactly (the lockstep path).
        Phase::Torque(u) if period.at_s == 0.0 => plant.step_period(t, &u),
        phase if rest > 0.0 => run(plant, t + period.at_s, rest, phase),
        _ => {}
    }
}
