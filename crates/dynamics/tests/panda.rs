//! The 7-joint arm (robots/panda.urdf): the structural properties every correct
//! rigid-body model has, on random states. Each check compares two different routes to
//! the same quantity (CRBA against RNEA, ABA against a Cholesky solve, velocities against
//! the mass matrix, finite differences of the energy and of `M` against RNEA), so an error
//! in one algorithm shows.

mod common;

use common::*;
use dynamics::{Joints, MAX_DOF, MassMatrix, Robot, mass_times};
use proptest::prelude::*;

fn state() -> impl Strategy<Value = (Joints, Joints, Joints)> {
    (
        proptest::array::uniform7(-2.8f64..2.8),
        proptest::array::uniform7(-2.0f64..2.0),
        proptest::array::uniform7(-8.0f64..8.0),
    )
}

fn robot() -> &'static Robot {
    static R: std::sync::OnceLock<Robot> = std::sync::OnceLock::new();
    R.get_or_init(panda)
}

/// `dM/dq_k` by central differences.
fn dm_dq(r: &Robot, q: &Joints, k: usize, eps: f64) -> MassMatrix {
    let (mut qp, mut qm) = (*q, *q);
    qp[k] += eps;
    qm[k] -= eps;
    (r.mass_matrix(&qp) - r.mass_matrix(&qm)) / (2.0 * eps)
}

/// The Coriolis matrix from the Christoffel symbols of `M`:
/// `C_ij = sum_k 1/2 (dM_ij/dq_k + dM_ik/dq_j - dM_jk/dq_i) dq_k`, and `dM/dt`.
fn christoffel(r: &Robot, q: &Joints, dq: &Joints) -> (MassMatrix, MassMatrix) {
    let n = r.dof();
    let d: Vec<MassMatrix> = (0..n).map(|k| dm_dq(r, q, k, 1e-6)).collect();
    let mut c = MassMatrix::zeros();
    let mut mdot = MassMatrix::zeros();
    for i in 0..n {
        for j in 0..n {
            for k in 0..n {
                c[(i, j)] += 0.5 * (d[k][(i, j)] + d[j][(i, k)] - d[i][(j, k)]) * dq[k];
                mdot[(i, j)] += d[k][(i, j)] * dq[k];
            }
        }
    }
    (c, mdot)
}

#[test]
fn the_chain_has_seven_revolute_joints_and_the_published_masses() {
    let r = robot();
    assert_eq!(r.dof(), 7);
    let masses: Vec<f64> = r.joints().iter().map(|j| j.body.mass).collect();
    // Table VIII of the identification's supplementary material, column p-hat.
    let published = [
        4.970684, 0.646926, 3.228604, 3.587895, 1.225946, 1.666555, 0.735522,
    ];
    for (m, p) in masses.iter().zip(published) {
        assert!((m - p).abs() < 1e-12, "{masses:?}");
    }
    assert_eq!(r.joint_names()[6], "panda_joint7");
    assert_eq!(r.joints()[3].limits.effort, 87.0);
    assert_eq!(r.joints()[6].limits.effort, 12.0);
    assert_eq!(r.joints()[3].limits.upper, -0.0698);
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(200))]

    #[test]
    fn mass_matrix_is_symmetric_positive_definite((q, _, _) in state()) {
        let r = robot();
        let m = r.mass_matrix(&q);
        prop_assert!((m - m.transpose()).amax() <= 1e-14 * m.amax());
        let block = m.fixed_view::<7, 7>(0, 0).into_owned();
        let eig = nalgebra::SymmetricEigen::new(block).eigenvalues;
        prop_assert!(eig.min() > 1e-4, "eigenvalues {eig:?}");
    }

    #[test]
    fn rnea_equals_mass_matrix_times_qdd_plus_bias((q, dq, qdd) in state()) {
        let r = robot();
        let tau = r.inverse_dynamics(&q, &dq, &qdd);
        let mut expect = mass_times(&r.mass_matrix(&q), 7, &qdd);
        let h = r.bias(&q, &dq);
        for j in 0..7 {
            expect[j] += h[j];
        }
        prop_assert!(rel(&tau, &expect, 1.0) < 1e-12, "tau {tau:?} vs {expect:?}");
    }

    #[test]
    fn aba_equals_the_cholesky_solve_and_inverts_rnea((q, dq, u) in state()) {
        let r = robot();
        let a = r.forward_dynamics_aba(&q, &dq, &u);
        let c = r.forward_dynamics_crba(&q, &dq, &u);
        prop_assert!(rel(&a, &c, 1.0) < 1e-10, "aba {a:?} crba {c:?}");
        let back = r.inverse_dynamics(&q, &dq, &c);
        prop_assert!(rel(&back, &u, 1.0) < 1e-10, "{back:?} vs {u:?}");
        prop_assert!(a[7..].iter().all(|&x| x == 0.0) || MAX_DOF == 7);
    }

    #[test]
    fn kinetic_energy_from_body_velocities_is_half_dq_m_dq((q, dq, _) in state()) {
        let r = robot();
        let m = r.mass_matrix(&q);
        let md = mass_times(&m, 7, &dq);
        let t_m: f64 = 0.5 * (0..7).map(|j| dq[j] * md[j]).sum::<f64>();
        let t_v = r.kinetic_energy(&q, &dq);
        prop_assert!((t_m - t_v).abs() <= 1e-12 * t_m.abs().max(1.0), "{t_m} {t_v}");
    }

    #[test]
    fn gravity_torques_are_the_gradient_of_the_potential((q, _, _) in state()) {
        let r = robot();
        let g = r.gravity_torques(&q);
        let eps = 1e-6;
        let mut grad = [0.0; MAX_DOF];
        for k in 0..7 {
            let (mut qp, mut qm) = (q, q);
            qp[k] += eps;
            qm[k] -= eps;
            grad[k] = (r.potential_energy(&qp) - r.potential_energy(&qm)) / (2.0 * eps);
        }
        prop_assert!(rel(&g, &grad, 1.0) < 1e-7, "g {g:?} grad V {grad:?}");
    }

    /// `C dq` from the Christoffel symbols of the CRBA's `M` equals RNEA's `h - g`, and
    /// `dM/dt - 2C` is skew-symmetric (finite differences of `M`, step 1e-6).
    #[test]
    fn coriolis_from_christoffel_symbols_matches_rnea_and_mdot_minus_2c_is_skew(
        (q, dq, _) in state()
    ) {
        let r = robot();
        let (c, mdot) = christoffel(r, &q, &dq);
        let cdq = mass_times(&c, 7, &dq);
        let (h, g) = (r.bias(&q, &dq), r.gravity_torques(&q));
        let mut rnea_c = [0.0; MAX_DOF];
        for j in 0..7 {
            rnea_c[j] = h[j] - g[j];
        }
        prop_assert!(rel(&cdq, &rnea_c, 1.0) < 1e-7, "C dq {cdq:?} vs h - g {rnea_c:?}");
        let n = mdot - c * 2.0;
        let skew_error = (n + n.transpose()).amax();
        prop_assert!(skew_error <= 1e-7 * n.amax().max(1.0), "N + N^T = {skew_error}");
    }

    #[test]
    fn uniform_mass_and_inertia_scale_scales_m_and_h_and_keeps_qdd(
        (q, dq, u) in state(), s in 0.3f64..3.0
    ) {
        let r = robot();
        let scales = dynamics::Scales {
            mass: [s; MAX_DOF],
            inertia: [s; MAX_DOF],
            ..Default::default()
        };
        let scaled = r.scaled(&scales);
        let (m, ms) = (r.mass_matrix(&q), scaled.mass_matrix(&q));
        prop_assert!((ms - m * s).amax() <= 1e-13 * (m * s).amax());
        let (h, hs) = (r.bias(&q, &dq), scaled.bias(&q, &dq));
        let hs_expect = h.map(|x| x * s);
        prop_assert!(rel(&hs, &hs_expect, 1.0) < 1e-12);
        let mut us = u;
        for x in &mut us {
            *x *= s;
        }
        let (a, a_s) = (r.forward_dynamics(&q, &dq, &u), scaled.forward_dynamics(&q, &dq, &us));
        prop_assert!(rel(&a_s, &a, 1.0) < 1e-10);
    }
}

#[test]
fn a_mass_only_scale_changes_gravity_in_proportion_but_not_rotational_inertia() {
    let r = robot();
    let mut scales = dynamics::Scales::default();
    scales.mass[6] = 2.0;
    let s = r.scaled(&scales);
    let q = joints(&[0.1, -0.7, 0.3, -2.0, 0.4, 1.5, 0.6]);
    // Gravity on joint 7 comes from body 7 alone: it doubles.
    let (g, gs) = (r.gravity_torques(&q), s.gravity_torques(&q));
    assert!((gs[6] - 2.0 * g[6]).abs() < 1e-14, "{} {}", gs[6], g[6]);
    // M_77 = izz about the axis + m (cx^2 + cy^2): only the second part doubles.
    let b = &r.joints()[6].body;
    let c = b.com();
    let ic = b.inertia_about_com();
    let m77 = ic[(2, 2)] + b.mass * (c.x * c.x + c.y * c.y);
    let m77s = ic[(2, 2)] + 2.0 * b.mass * (c.x * c.x + c.y * c.y);
    assert!((r.mass_matrix(&q)[(6, 6)] - m77).abs() < 1e-15);
    assert!((s.mass_matrix(&q)[(6, 6)] - m77s).abs() < 1e-15);
}

/// RK4 without damping and torque, from a fast state (the wrist ends up spinning at tens
/// of rad/s): the energy error is the integrator's, of fourth order in the step (the test
/// prints it at 1 and 2 kHz). Bounds:
/// 1e-5 at 1 kHz, and halving the step must cut the drift at least 8x, which a model whose
/// forces do not derive from its energy cannot do (its drift does not vanish with h).
#[test]
fn rk4_conserves_energy_without_damping_and_torque() {
    let r = robot();
    let drift = |h: f64| {
        let (mut q, mut dq) = (
            joints(&[0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785]),
            joints(&[1.0, -0.8, 1.2, 0.9, -1.5, 1.1, 2.0]),
        );
        let e0 = r.energy(&q, &dq);
        let scale = r.kinetic_energy(&q, &dq) + r.potential_energy(&q).abs();
        let mut worst = 0.0f64;
        for _ in 0..(10.0 / h).round() as usize {
            rk4(&mut q, &mut dq, h, |q, dq| {
                r.forward_dynamics(q, dq, &[0.0; MAX_DOF])
            });
            worst = worst.max((r.energy(&q, &dq) - e0).abs());
        }
        // The motion is not trivial.
        assert!(max_abs(&dq) > 0.5);
        worst / scale
    };
    let (coarse, fine) = (drift(1e-3), drift(5e-4));
    eprintln!("energy drift over 10 s: {coarse:.3e} at 1 kHz, {fine:.3e} at 2 kHz");
    assert!(coarse < 1e-5, "relative energy drift {coarse}");
    assert!(coarse / fine > 8.0, "drift ratio {}", coarse / fine);
}

/// The same check catches a model whose bias forces do not match its mass matrix (here:
/// the Coriolis terms dropped), so the bound above is meaningful.
#[test]
fn energy_drifts_when_the_coriolis_terms_are_wrong() {
    let r = robot();
    let (mut q, mut dq) = (
        joints(&[0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785]),
        joints(&[1.0, -0.8, 1.2, 0.9, -1.5, 1.1, 2.0]),
    );
    let e0 = r.energy(&q, &dq);
    let scale = r.kinetic_energy(&q, &dq) + r.potential_energy(&q).abs();
    for _ in 0..2_000 {
        rk4(&mut q, &mut dq, 1e-3, |q, _dq| {
            // qdd = M^-1 (-g): gravity only, velocity terms missing.
            r.forward_dynamics(q, &[0.0; MAX_DOF], &[0.0; MAX_DOF])
        });
    }
    let drift = (r.energy(&q, &dq) - e0).abs() / scale;
    assert!(drift > 1e-3, "drift {drift}");
}

/// `u = g(q)` at every stage holds the arm still: its acceleration is exactly what
/// rounding leaves, and the state does not move over 10 s.
#[test]
fn gravity_compensation_holds_the_arm_still() {
    let r = robot();
    let q0 = joints(&[0.3, -0.5, 0.2, -1.8, 0.4, 1.9, -0.6]);
    let (mut q, mut dq) = (q0, [0.0; MAX_DOF]);
    let a0 = r.forward_dynamics(&q, &dq, &r.gravity_torques(&q));
    assert!(max_abs(&a0) < 1e-12, "{a0:?}");
    for _ in 0..10_000 {
        rk4(&mut q, &mut dq, 1e-3, |q, dq| {
            r.forward_dynamics(q, dq, &r.gravity_torques(q))
        });
    }
    assert!(diff(&q, &q0) < 1e-9, "moved {:e}", diff(&q, &q0));
    assert!(max_abs(&dq) < 1e-9);
    // Without the compensation it falls.
    let (mut q, mut dq) = (q0, [0.0; MAX_DOF]);
    for _ in 0..100 {
        rk4(&mut q, &mut dq, 1e-3, |q, dq| {
            r.forward_dynamics(q, dq, &[0.0; MAX_DOF])
        });
    }
    assert!(diff(&q, &q0) > 1e-3);
}

#[test]
fn outputs_beyond_dof_are_zero_and_inputs_beyond_dof_are_ignored() {
    let r = load("paper_two_link").robot;
    let mut q = joints(&[0.3, -0.4]);
    let mut dq = joints(&[1.0, 2.0]);
    let base = (
        r.bias(&q, &dq),
        r.mass_matrix(&q),
        r.forward_dynamics_aba(&q, &dq, &q),
    );
    for j in 2..MAX_DOF {
        q[j] = 123.0;
        dq[j] = -7.0;
    }
    let h = r.bias(&q, &dq);
    let m = r.mass_matrix(&q);
    assert_eq!(h, base.0);
    assert_eq!(m, base.1);
    assert!(h[2..].iter().all(|&x| x == 0.0));
    assert!((2..MAX_DOF).all(|i| (0..MAX_DOF).all(|j| m[(i, j)] == 0.0 && m[(j, i)] == 0.0)));
    let a = r.forward_dynamics_aba(&q, &dq, &joints(&[0.3, -0.4]));
    assert_eq!(a, base.2);
}

#[test]
fn deterministic_states_cover_all_joints() {
    // The benchmark's states are varied on every joint (a constant state would time a
    // best case).
    let s = dynamics::cost::states(7, 64);
    for j in 0..7 {
        let spread = s.iter().map(|x| x.0[j]).fold(f64::NEG_INFINITY, f64::max)
            - s.iter().map(|x| x.0[j]).fold(f64::INFINITY, f64::min);
        assert!(spread > 1.0, "joint {j}: {spread}");
    }
    let _ = lcg_states(7, 1, 1);
}
