//! The cost of the algorithms on one chain, a product figure of `hil model --bench`
//! (nothing here asserts a time). Each figure is per call: calls are timed in batches of [`BATCH`] on a fixed,
//! varied set of states, and the median and 99th percentile are taken over the batches.

use crate::robot::{Joints, MAX_DOF, Robot};
use std::hint::black_box;
use std::time::Instant;

/// Calls per timed batch (amortises the clock read over many calls).
pub const BATCH: usize = 16;

/// Median and 99th percentile of one operation, in nanoseconds per call.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Timing {
    pub median_ns: f64,
    pub p99_ns: f64,
}

impl Timing {
    /// Median and 99th percentile of per-call samples (ns); NaN for none.
    pub fn of(mut ns: Vec<f64>) -> Timing {
        if ns.is_empty() {
            return Timing {
                median_ns: f64::NAN,
                p99_ns: f64::NAN,
            };
        }
        ns.sort_by(f64::total_cmp);
        let at = |p: f64| ns[((ns.len() - 1) as f64 * p).round() as usize];
        Timing {
            median_ns: at(0.5),
            p99_ns: at(0.99),
        }
    }
}

/// The algorithms of one chain.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct AlgorithmTimes {
    pub robot: String,
    pub dof: usize,
    pub batches: usize,
    pub batch: usize,
    /// `h(q, dq)` by RNEA.
    pub bias_rnea: Timing,
    /// `M(q)` by CRBA.
    pub mass_matrix_crba: Timing,
    /// Forward dynamics by CRBA + RNEA + Cholesky.
    pub forward_crba_cholesky: Timing,
    /// Forward dynamics by the articulated-body algorithm.
    pub forward_aba: Timing,
}

/// Deterministic varied states (a small LCG), so that every run times the same work.
pub fn states(dof: usize, count: usize) -> Vec<(Joints, Joints, Joints)> {
    let mut seed = 0x2545_f491_4f6c_dd1du64;
    let mut next = move || {
        seed = seed
            .wrapping_mul(6_364_136_223_846_793_005)
            .wrapping_add(1_442_695_040_888_963_407);
        ((seed >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
    };
    (0..count)
        .map(|_| {
            let (mut q, mut dq, mut u) = ([0.0; MAX_DOF], [0.0; MAX_DOF], [0.0; MAX_DOF]);
            for j in 0..dof {
                q[j] = 2.0 * next();
                dq[j] = next();
                u[j] = 5.0 * next();
            }
            (q, dq, u)
        })
        .collect()
}

/// Times `f` over `batches` batches of [`BATCH`] calls cycling through `states`.
pub fn time<S, R>(batches: usize, states: &[S], mut f: impl FnMut(&S) -> R) -> Timing {
    let mut per_call = Vec::with_capacity(batches);
    let mut k = 0;
    // Warm-up: caches, branch predictors, frequency.
    for s in states.iter().cycle().take(states.len().max(256)) {
        black_box(f(black_box(s)));
    }
    for _ in 0..batches {
        let start = Instant::now();
        for _ in 0..BATCH {
            black_box(f(black_box(&states[k])));
            k = (k + 1) % states.len();
        }
        per_call.push(start.elapsed().as_nanos() as f64 / BATCH as f64);
    }
    Timing::of(per_call)
}

/// Times every algorithm of `robot` with `batches` batches each.
pub fn measure(robot: &Robot, batches: usize) -> AlgorithmTimes {
    let s = states(robot.dof(), 64);
    AlgorithmTimes {
        robot: robot.name().to_string(),
        dof: robot.dof(),
        batches,
        batch: BATCH,
        bias_rnea: time(batches, &s, |(q, dq, _)| robot.bias(q, dq)),
        mass_matrix_crba: time(batches, &s, |(q, _, _)| robot.mass_matrix(q)),
        forward_crba_cholesky: time(batches, &s, |(q, dq, u)| {
            robot.forward_dynamics_crba(q, dq, u)
        }),
        forward_aba: time(batches, &s, |(q, dq, u)| {
            robot.forward_dynamics_aba(q, dq, u)
        }),
    }
}
