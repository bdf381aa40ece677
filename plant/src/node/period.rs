//! What acts on the joints over one period once the cycle is decided, and its
//! integration in two parts split at the decision's instant.

use crate::safety::Decision;
use crate::{Joints, MAX_DOF, Plant};

/// What a period's plan needs of the actuators: their limit and the period's length.
pub(crate) trait Actuators {
    /// Clips each joint to its limit; the flag says whether any joint was clipped.
    fn saturate(&self, u: &Joints) -> (Joints, bool);
    /// The control period (s).
    fn period(&self) -> f64;
}

impl Actuators for Plant {
    fn saturate(&self, u: &Joints) -> (Joints, bool) {
        Plant::saturate(self, u)
    }

    fn period(&self) -> f64 {
        Plant::period(self)
    }
}

/// What holds the joints over part of a period.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum Phase {
    /// This (saturated) actuator torque acts.
    Torque(Joints),
    /// The brake locks the joints.
    Locked,
}

impl Phase {
    pub(crate) fn torque(self) -> Joints {
        match self {
            Phase::Torque(u) => u,
            Phase::Locked => [0.0; MAX_DOF],
        }
    }
}

/// How a period is spent: `before` from its start to `at_s`, `after` from there to its end.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Period {
    pub(crate) at_s: f64,
    pub(crate) before: Phase,
    pub(crate) after: Phase,
    /// The accepted torque was clipped at the actuator limit.
    pub(crate) saturated: bool,
}

impl Period {
    /// The torque this cycle stands for: what acts after the decision, or before it when
    /// the decision comes at the very end (a brake at the deadline of the next tick).
    pub(crate) fn acting(&self) -> Joints {
        if self.at_s > 0.0 && self.after == Phase::Locked && self.before != Phase::Locked {
            self.before.torque()
        } else {
            self.after.torque()
        }
    }
}

/// The period a decision gives: `accepted` is the torque that arrived (for `Apply` and
/// `Rearm`), acting from `at_s`; `previous` the torque acting so far.
pub(crate) fn plan(
    plant: &impl Actuators,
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
pub(crate) fn integrate(plant: &mut Plant, t: f64, period: &Period) {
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
