//! Property tests: the physics stays finite on finite bounded inputs, saturation stays
//! within limits.

mod common;

use common::*;
use plant::{MAX_DOF, Plant};
use proptest::prelude::*;

fn plants() -> [Plant; 2] {
    [
        Plant::from_scenario(&load("one_link")),
        Plant::from_scenario(&load("two_link")),
    ]
}

fn joint_values(bound: f64) -> impl Strategy<Value = [f64; 2]> {
    [-bound..bound, -bound..bound]
}

proptest! {
    #[test]
    fn acceleration_and_one_period_are_finite_for_bounded_inputs(
        q in joint_values(20.0),
        dq in joint_values(50.0),
        u in joint_values(1e3),
        t in 0.0..1e4f64,
    ) {
        for mut p in plants() {
            let dof = p.dof();
            p.set_state(&joints(&q[..dof]), &joints(&dq[..dof]));
            let uj = joints(&u[..dof]);
            let qdd = p.acceleration(t, &uj);
            prop_assert!(qdd.iter().all(|x| x.is_finite()), "qdd {:?}", qdd);
            prop_assert!(qdd[dof..].iter().all(|&x| x == 0.0));
            p.step_period(t, &uj);
            prop_assert!(p.q().iter().chain(p.dq()).all(|x| x.is_finite()));
        }
    }

    #[test]
    fn saturate_output_lies_within_limits_and_flags_exactly_the_clipped_cases(
        u in proptest::array::uniform7(-1e9..1e9f64),
        limit in proptest::array::uniform2(1e-3..1e4f64),
    ) {
        let mut s = load("two_link");
        s.plant.torque_limit = limit.to_vec();
        let p = Plant::from_scenario(&s);
        let (out, clipped) = p.saturate(&u);
        let mut any = false;
        for j in 0..MAX_DOF {
            if j < 2 {
                prop_assert!(out[j].abs() <= limit[j]);
                if u[j].abs() <= limit[j] {
                    prop_assert_eq!(out[j], u[j]);
                } else {
                    any = true;
                    prop_assert_eq!(out[j], limit[j].copysign(u[j]));
                }
            } else {
                prop_assert_eq!(out[j], 0.0);
            }
        }
        prop_assert_eq!(clipped, any);
    }
}
