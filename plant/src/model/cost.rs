//! The cost of one plant control period, a product figure: `hil model --bench` prints it
//! beside the controller's step (nothing asserts a time).

use crate::{MAX_DOF, Plant};
use dynamics::cost::Timing;
use scenario::Scenario;
use std::hint::black_box;
use std::time::Instant;

/// `Plant::step_period` (one control period: `substeps` RK4 steps, the disturbance
/// sampled at the stage times) of the scenario's plant, timed call by call (the clock
/// read included) from `samples` varied states: positions within 1 rad of the
/// initial ones, velocities within 1 rad/s, torques within a tenth of the limits. The
/// RK4 cost hardly depends on the state; varying it keeps caches and branches honest.
pub fn plant_period(scenario: &Scenario, samples: usize) -> Timing {
    let mut plant = Plant::from_scenario(scenario);
    let dof = plant.dof();
    let states = dynamics::cost::states(dof, 256);
    let (q0, limit) = (*plant.q(), *plant.torque_limit());
    let mut ns = Vec::with_capacity(samples);
    for k in 0..samples + 256 {
        let (dq_q, dq, u_unit) = &states[k % states.len()];
        let (mut q, mut u) = ([0.0; MAX_DOF], [0.0; MAX_DOF]);
        for j in 0..dof {
            q[j] = q0[j] + 0.5 * dq_q[j];
            u[j] = 0.02 * limit[j] * u_unit[j];
        }
        plant.set_state(&q, dq);
        let t = k as f64 * plant.period();
        let start = Instant::now();
        plant.step_period(t, black_box(&u));
        let elapsed = start.elapsed().as_nanos() as f64;
        // The first 256 calls warm caches and branch predictors.
        if k >= 256 {
            ns.push(elapsed);
        }
        black_box(plant.q());
    }
    Timing::of(ns)
}
