//! Properties of the rigid-body models of Eqs. (44) and (47)-(48).

mod common;

use common::*;
use plant::{Dynamics, Model, Plant, TwoLink};
use scenario::{ModelConfig, TwoLinkParams};
use std::f64::consts::PI;

fn paper_two_link_params() -> TwoLinkParams {
    match load("two_link").plant.model {
        ModelConfig::TwoLink(p) => p,
        _ => unreachable!(),
    }
}

fn grid(n: usize) -> impl Iterator<Item = (f64, f64)> {
    let at = move |i: usize| -PI + 2.0 * PI * i as f64 / (n - 1) as f64;
    (0..n).flat_map(move |i| (0..n).map(move |j| (at(i), at(j))))
}

/// Relative drift `max |E(t) - E(0)| / |E(0)|` over `cycles` unforced control periods.
fn energy_drift(s: &scenario::Scenario, cycles: u64) -> f64 {
    let mut plant = Plant::from_scenario(s);
    let e0 = plant.model().energy(plant.q(), plant.dq());
    let zero = [0.0; plant::MAX_DOF];
    let mut drift: f64 = 0.0;
    for k in 0..cycles {
        plant.step_period(s.time_of_cycle(k), &zero);
        let e = plant.model().energy(plant.q(), plant.dq());
        drift = drift.max((e - e0).abs() / e0.abs());
    }
    drift
}

#[test]
fn undamped_one_link_conserves_energy_over_20_s_at_1_khz() {
    let s = conservative_one_link(1.0);
    assert_eq!(s.run.duration_s, 20.0);
    assert_eq!(s.run.rate_hz, 1000.0);
    // RK4's energy error scales as (h w)^4 with h w ~ 2e-3 here (the test prints it);
    // 1e-8 is the required bound, far above that yet below what a wrong-stage or
    // lower-order defect gives.
    let drift = energy_drift(&s, s.cycles());
    println!("one-link relative energy drift over 20 s: {drift:e}");
    assert!(drift < 1e-8, "relative energy drift {drift:e}");
}

#[test]
fn undamped_one_link_actually_swings() {
    // Guards the energy test against a plant that simply does not move.
    let s = conservative_one_link(1.0);
    let mut plant = Plant::from_scenario(&s);
    let zero = [0.0; plant::MAX_DOF];
    let mut min_q = f64::INFINITY;
    for k in 0..2000 {
        plant.step_period(s.time_of_cycle(k), &zero);
        min_q = min_q.min(plant.q()[0]);
    }
    // Conservative swing from q = 1 reaches q = -1 (period ~3 s, so within 2 s).
    assert!((min_q + 1.0).abs() < 1e-6, "min q {min_q}");
}

#[test]
fn frictionless_two_link_conserves_energy_with_gravity_to_integrator_accuracy() {
    // 10 s of a (chaotic) double pendulum falling from 0.5 rad above horizontal; link 2
    // reaches ~65 rad/s, so h w ~ 0.065 at 1 kHz and RK4's drift is ~1e-5 there.
    let drift_at = |substeps| {
        let mut s = conservative_two_link([0.5, -0.3]);
        s.plant.substeps = substeps;
        energy_drift(&s, 10_000)
    };
    let (d1, d2, d4) = (drift_at(1), drift_at(2), drift_at(4));
    println!("two-link relative energy drift, 1/2/4 substeps: {d1:e} {d2:e} {d4:e}");
    assert!(
        d1 < 1e-4 && d4 < 1e-7,
        "relative energy drift {d1:e} (1 substep), {d4:e} (4)"
    );
    // A wrong C or G leaves a drift that does not shrink with the step; RK4's shrinks
    // ~16x per halving (the ratios printed above vary as the chaotic path shifts).
    assert!(
        d1 / d2 > 8.0 && d2 / d4 > 8.0,
        "drift does not converge: {d1:e} {d2:e} {d4:e}"
    );
}

#[test]
fn two_link_mass_matrix_is_symmetric_positive_definite_on_a_grid() {
    let m = TwoLink::new(&paper_two_link_params());
    for (q1, q2) in grid(50) {
        let mm = m.mass_matrix(&joints(&[q1, q2]));
        assert_eq!(mm[0][1], mm[1][0], "asymmetric at ({q1}, {q2})");
        // Sylvester's criterion for a 2x2 symmetric matrix.
        let det = mm[0][0] * mm[1][1] - mm[0][1] * mm[1][0];
        assert!(
            mm[0][0] > 0.0 && det > 0.0,
            "not PD at ({q1}, {q2}): {mm:?}"
        );
    }
}

#[test]
fn two_link_mdot_minus_2c_is_skew_symmetric_on_a_grid() {
    let m = TwoLink::new(&paper_two_link_params());
    let eps = 1e-6;
    for (q1, q2) in grid(25) {
        for dq in [[1.0, 0.0], [0.0, 1.0], [0.7, -1.3], [-2.0, 0.5]] {
            let q = joints(&[q1, q2]);
            let dqj = joints(&dq);
            // M_dot = dM/dq . dq, by a central difference along dq.
            let plus = m.mass_matrix(&joints(&[q1 + eps * dq[0], q2 + eps * dq[1]]));
            let minus = m.mass_matrix(&joints(&[q1 - eps * dq[0], q2 - eps * dq[1]]));
            let c = m.coriolis(&q, &dqj);
            let mut n = [[0.0; 2]; 2];
            for i in 0..2 {
                for j in 0..2 {
                    n[i][j] = (plus[i][j] - minus[i][j]) / (2.0 * eps) - 2.0 * c[i][j];
                }
            }
            // The entries are O(m2 l1 lc2 |dq|) ~ 1; central differences are good to ~1e-9.
            let tol = 1e-7;
            assert!(
                n[0][0].abs() < tol && n[1][1].abs() < tol,
                "diag at {q:?} {dq:?}: {n:?}"
            );
            assert!(
                (n[0][1] + n[1][0]).abs() < tol,
                "not skew at {q:?} {dq:?}: {n:?}"
            );
        }
    }
}

#[test]
fn two_link_terms_match_a_literal_transcription_of_eq_48() {
    let p = paper_two_link_params();
    let model = TwoLink::new(&p);
    let (m1, m2, l1, lc1, lc2, g) = (p.m1, p.m2, p.l1, p.lc1, p.lc2, p.gravity);
    for (q1, q2) in grid(9) {
        let (dq1, dq2) = (0.3 * q1 - 1.0, 0.8 * q2 + 0.5);
        let q = joints(&[q1, q2]);
        let dq = joints(&[dq1, dq2]);
        let m11 = m1 * lc1 * lc1 + m2 * (l1 * l1 + lc2 * lc2 + 2.0 * l1 * lc2 * q2.cos());
        let m12 = m2 * l1 * lc2 * q2.cos() + m2 * lc2 * lc2;
        let m22 = m2 * lc2 * lc2;
        let c = [
            [
                -m2 * l1 * lc2 * dq2 * q2.sin(),
                -m2 * l1 * lc2 * (dq1 + dq2) * q2.sin(),
            ],
            [m2 * l1 * lc2 * dq1 * q2.sin(), 0.0],
        ];
        let gv = [
            m1 * lc1 * g * q1.cos() + m2 * g * (lc2 * (q1 + q2).cos() + l1 * q1.cos()),
            m2 * g * lc2 * (q1 + q2).cos(),
        ];
        let close = |a: f64, b: f64| (a - b).abs() <= 1e-12 * (1.0 + b.abs());
        let mm = model.mass_matrix(&q);
        let cm = model.coriolis(&q, &dq);
        let gm = model.gravity(&q);
        let expected_m = [[m11, m12], [m12, m22]];
        for i in 0..2 {
            assert!(
                close(gm[i], gv[i]),
                "G[{i}] at {q:?}: {} vs {}",
                gm[i],
                gv[i]
            );
            for j in 0..2 {
                assert!(close(mm[i][j], expected_m[i][j]), "M[{i}][{j}] at {q:?}");
                assert!(close(cm[i][j], c[i][j]), "C[{i}][{j}] at {q:?}");
            }
        }
        // And the forward dynamics solves Eq. (47): M qdd = tau - C dq - G - D dq.
        let tau = joints(&[1.5, -0.7]);
        let qdd = model.forward_dynamics(&q, &dq, &tau);
        for i in 0..2 {
            let lhs = expected_m[i][0] * qdd[0] + expected_m[i][1] * qdd[1];
            let rhs = tau[i] - (c[i][0] * dq1 + c[i][1] * dq2) - gv[i] - p.friction[i] * dq[i];
            assert!(
                (lhs - rhs).abs() < 1e-10 * (1.0 + rhs.abs()),
                "Eq. 47 row {i} at {q:?}"
            );
        }
    }
}

#[test]
fn one_link_acceleration_solves_eq_44() {
    let s = load("one_link");
    let ModelConfig::OneLink(p) = &s.plant.model else {
        unreachable!()
    };
    let model = plant::build(&s.plant.model);
    assert!(matches!(model, Model::OneLink(_)));
    assert_eq!(model.dof(), 1);
    for (q, dq, tau) in [(0.0, 0.0, 0.0), (1.0, -0.5, 2.0), (-2.5, 3.0, -1.0)] {
        let out = model.forward_dynamics(&joints(&[q]), &joints(&[dq]), &joints(&[tau]));
        let residual =
            p.inertia * out[0] + 0.5 * p.mass * p.gravity * p.length * q.sin() + p.damping * dq
                - tau;
        assert!(residual.abs() < 1e-12, "residual {residual} at q {q}");
        assert!(out[1..].iter().all(|&x| x == 0.0));
    }
}
