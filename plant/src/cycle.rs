//! The physics side of one real-time cycle, the same whatever carries the messages:
//! the cycle's deadline, which torque acts after the fault policy's decision, and the
//! period integrated in two parts split at the torque's arrival (the previous torque
//! acts until then), so measured latency acts on the physics as on a real robot.

use crate::safety::Decision;
use crate::{Joints, MAX_DOF, Plant};

/// Deadline of a cycle: `deadline_ns` after its tick, or after the state was actually
/// sent when the plant itself reached the tick late (a paused VM, a stop fault). The
/// controller always gets its full budget; the plant's lateness is an overrun, not a miss.
pub fn deadline(tick_ns: u64, sent_ns: u64, deadline_ns: u64) -> u64 {
    tick_ns.max(sent_ns) + deadline_ns
}

/// The torque that acts after a decision.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Applied {
    /// Acts from `split_s` into the period to its end.
    pub torque: Joints,
    /// The accepted torque was clipped at the actuator limit.
    pub saturated: bool,
    /// Seconds into the period at which `torque` starts acting (0: the whole period).
    pub split_s: f64,
}

/// Carries out `decision` for this cycle. `accepted` is the torque that arrived (for
/// `Apply` and `Rearm`), `latency_s` how long after the state it arrived, `previous`
/// the torque acting so far.
pub fn apply(
    plant: &mut Plant,
    decision: Decision,
    accepted: Option<&Joints>,
    latency_s: f64,
    previous: &Joints,
) -> Applied {
    let zero = [0.0; MAX_DOF];
    match (decision, accepted) {
        (Decision::Apply | Decision::Rearm, Some(u)) => {
            if decision == Decision::Rearm {
                plant.release_brake();
            }
            let (torque, saturated) = plant.saturate(u);
            Applied {
                torque,
                saturated,
                split_s: latency_s.clamp(0.0, plant.period()),
            }
        }
        (Decision::Hold, _) => Applied {
            torque: *previous,
            saturated: false,
            split_s: 0.0,
        },
        (Decision::EngageBrake, _) => {
            plant.engage_brake();
            Applied {
                torque: zero,
                saturated: false,
                split_s: 0.0,
            }
        }
        // StayBraked, or Apply without a torque (a policy bug): nothing acts.
        _ => Applied {
            torque: zero,
            saturated: false,
            split_s: 0.0,
        },
    }
}

/// Integrates the cycle starting at `t`: `previous` until the split, `applied` after it.
pub fn integrate(plant: &mut Plant, t: f64, previous: &Joints, applied: &Applied) {
    let period = plant.period();
    if applied.split_s > 0.0 {
        plant.advance(
            t,
            applied.split_s,
            previous,
            plant.substeps_for(applied.split_s),
        );
        let rest = period - applied.split_s;
        if rest > 0.0 {
            plant.advance(
                t + applied.split_s,
                rest,
                &applied.torque,
                plant.substeps_for(rest),
            );
        }
    } else {
        plant.step_period(t, &applied.torque);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn plant() -> Plant {
        let text = std::fs::read_to_string(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../scenarios/two_link.toml"
        ))
        .unwrap();
        Plant::from_scenario(&scenario::Scenario::from_toml_str(&text).unwrap())
    }

    #[test]
    fn the_deadline_counts_from_the_later_of_tick_and_send() {
        assert_eq!(deadline(1000, 900, 100), 1100);
        assert_eq!(deadline(1000, 5000, 100), 5100);
    }

    #[test]
    fn decisions_choose_the_acting_torque() {
        let mut p = plant();
        let previous = [1.0; MAX_DOF];
        let mut big = [0.0; MAX_DOF];
        big[0] = 1e6;
        let a = apply(&mut p, Decision::Apply, Some(&big), 2e-4, &previous);
        assert!(a.saturated && a.torque[0] == 200.0 && a.split_s == 2e-4);
        let late = apply(&mut p, Decision::Apply, Some(&big), 1.0, &previous);
        assert_eq!(late.split_s, p.period(), "a split never exceeds the period");
        assert_eq!(
            apply(&mut p, Decision::Hold, None, 0.0, &previous).torque,
            previous
        );
        let braked = apply(&mut p, Decision::EngageBrake, None, 0.0, &previous);
        assert!(p.braked() && braked.torque == [0.0; MAX_DOF]);
        apply(
            &mut p,
            Decision::Rearm,
            Some(&[0.5; MAX_DOF]),
            1e-4,
            &previous,
        );
        assert!(!p.braked());
    }

    #[test]
    fn a_split_cycle_with_the_same_torque_matches_a_whole_period() {
        let (mut a, mut b) = (plant(), plant());
        // An uncontrolled arm falls chaotically, so compare over a short horizon (20 ms),
        // where both paths must agree to integrator round-off.
        let u = [3.0; MAX_DOF];
        for k in 0..20 {
            let t = k as f64 * a.period();
            integrate(
                &mut a,
                t,
                &u,
                &Applied {
                    torque: u,
                    saturated: false,
                    split_s: 3e-4,
                },
            );
            integrate(
                &mut b,
                t,
                &u,
                &Applied {
                    torque: u,
                    saturated: false,
                    split_s: 0.0,
                },
            );
        }
        assert!((a.q()[0] - b.q()[0]).abs() < 1e-9 && (a.q()[1] - b.q()[1]).abs() < 1e-9);
    }
}
