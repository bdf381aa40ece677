//! The cost of one controller step, a product figure: `hil model --bench` prints it
//! beside the plant's period (nothing asserts a time).

use crate::registry::ControllerError;
use crate::{Controller, MAX_DOF, Reference};
use dynamics::cost::Timing;
use scenario::Scenario;
use std::hint::black_box;
use std::time::Instant;

/// `Controller::step` (reference, nominal model, law and observer for one sample) of
/// controller `name` on the scenario, timed call by call (the clock read
/// included) over `samples` consecutive samples, at measured states near the reference
/// (within 0.05 rad and 0.2 rad/s, varied deterministically).
pub fn controller_step(
    scenario: &Scenario,
    name: &str,
    samples: usize,
) -> Result<Timing, ControllerError> {
    let mut c = Controller::from_scenario(scenario, name)?;
    let reference = Reference::new(&scenario.controller.reference);
    let dof = c.dof();
    let noise = dynamics::cost::states(dof, 256);
    let h = scenario.period_s();
    let mut ns = Vec::with_capacity(samples);
    for k in 0..samples + 256 {
        let t = k as f64 * h;
        let (qd, dqd, _) = reference.at(t);
        let (nq, ndq, _) = &noise[k % noise.len()];
        let (mut q, mut dq) = ([0.0; MAX_DOF], [0.0; MAX_DOF]);
        for j in 0..dof {
            q[j] = qd[j] + 0.025 * nq[j];
            dq[j] = dqd[j] + 0.2 * ndq[j];
        }
        let start = Instant::now();
        let out = c.step(t, black_box(&q), black_box(&dq));
        let elapsed = start.elapsed().as_nanos() as f64;
        black_box(out);
        // The first 256 samples warm caches and let the observer settle.
        if k >= 256 {
            ns.push(elapsed);
        }
    }
    Ok(Timing::of(ns))
}
