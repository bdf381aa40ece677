//! The URDF model against the hand-coded paper models (the independent check): the
//! paper's one-link and two-link URDFs give the same `M`, `h` and `qdd` to 1e-12 relative
//! on random states, the same energy, and the same trajectories; the 7-joint arm in the
//! plant holds still under gravity compensation and steps without allocating.

mod common;

use common::*;
use dynamics::alloc_count::{CountingAlloc, allocations};
use plant::{Dynamics, Joints, MAX_DOF, Model, OneLink, Plant, TwoLink};
use proptest::prelude::*;
use scenario::{ModelConfig, Scenario};

fn urdf_of(s: &Scenario) -> dynamics::Robot {
    match &s.plant.model {
        ModelConfig::Urdf(u) => u.robot(),
        _ => panic!("{} is not a URDF scenario", s.name),
    }
}

fn hand_one_link() -> OneLink {
    let ModelConfig::OneLink(p) = &load("one_link").plant.model else {
        unreachable!()
    };
    OneLink::new(p)
}

fn hand_two_link() -> TwoLink {
    let ModelConfig::TwoLink(p) = &load("two_link").plant.model else {
        unreachable!()
    };
    TwoLink::new(p)
}

fn qdd(m: &impl Dynamics, q: &Joints, dq: &Joints, tau: &Joints) -> Joints {
    m.forward_dynamics(q, dq, tau)
}

fn rel_err(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs().max(1.0)
}

fn state(dof: usize) -> impl Strategy<Value = (Joints, Joints, Joints)> {
    let v =
        move |bound: f64| proptest::collection::vec(-bound..bound, dof).prop_map(|v| joints(&v));
    (v(6.0), v(10.0), v(100.0))
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(500))]

    /// Eq. (44): `M` and `h` recovered from the hand-coded acceleration
    /// (`qdd = (tau - h) / M`, at tau = 0 and 1) against the URDF model's.
    #[test]
    fn one_link_urdf_reproduces_eq_44((q, dq, tau) in state(1)) {
        let (hand, urdf) = (hand_one_link(), urdf_of(&load("one_link_urdf")));
        let r = &urdf;
        let (a0, a1) = (qdd(&hand, &q, &dq, &[0.0; MAX_DOF]), qdd(&hand, &q, &dq, &joints(&[1.0])));
        let m_hand = 1.0 / (a1[0] - a0[0]);
        let h_hand = -a0[0] * m_hand;
        let h_urdf = r.bias(&q, &dq)[0] + r.joint_friction(&dq)[0];
        prop_assert!(rel_err(r.mass_matrix(&q)[(0, 0)], m_hand) < 1e-12);
        prop_assert!(rel_err(h_urdf, h_hand) < 1e-12, "h {h_urdf} vs {h_hand}");
        let (a, b) = (qdd(&urdf, &q, &dq, &tau), qdd(&hand, &q, &dq, &tau));
        prop_assert!(rel_err(a[0], b[0]) < 1e-12, "qdd {a:?} vs {b:?}");
        prop_assert!(a[1..].iter().all(|&x| x == 0.0));
        prop_assert!(rel_err(urdf.energy(&q, &dq), hand.energy(&q, &dq)) < 1e-12);
    }

    /// Eqs. (47)-(48): `M`, `h = C dq + G + D dq` and `qdd` of the URDF against the
    /// hand-coded matrices.
    #[test]
    fn two_link_urdf_reproduces_eq_48((q, dq, tau) in state(2)) {
        let (hand, urdf) = (hand_two_link(), urdf_of(&load("two_link_urdf")));
        let r = &urdf;
        let (m_hand, c, g) = (hand.mass_matrix(&q), hand.coriolis(&q, &dq), hand.gravity(&q));
        let m = r.mass_matrix(&q);
        let scale = m_hand.iter().flatten().fold(0.0f64, |a, x| a.max(x.abs()));
        for i in 0..2 {
            for j in 0..2 {
                prop_assert!((m[(i, j)] - m_hand[i][j]).abs() <= 1e-12 * scale, "M {m} vs {m_hand:?}");
            }
        }
        let (h, fr) = (r.bias(&q, &dq), r.joint_friction(&dq));
        let h_hand = [
            c[0][0] * dq[0] + c[0][1] * dq[1] + g[0] + 0.3 * dq[0],
            c[1][0] * dq[0] + c[1][1] * dq[1] + g[1] + 0.3 * dq[1],
        ];
        let h_scale = h_hand[0].abs().max(h_hand[1].abs()).max(1.0);
        for j in 0..2 {
            prop_assert!((h[j] + fr[j] - h_hand[j]).abs() <= 1e-12 * h_scale, "h {h:?} vs {h_hand:?}");
        }
        let (a, b) = (qdd(&urdf, &q, &dq, &tau), qdd(&hand, &q, &dq, &tau));
        let a_scale = b[0].abs().max(b[1].abs()).max(1.0);
        for j in 0..2 {
            prop_assert!((a[j] - b[j]).abs() <= 1e-12 * a_scale, "qdd {a:?} vs {b:?}");
        }
        prop_assert!(rel_err(urdf.energy(&q, &dq), hand.energy(&q, &dq)) < 1e-12);
    }
}

/// The whole plant (disturbance, RK4, saturation) on the URDF and on the hand-coded
/// scenarios: 2000 periods of the same torque sequence stay together to rounding.
#[test]
fn urdf_plants_follow_the_hand_coded_trajectories() {
    for (hand, urdf) in [("one_link", "one_link_urdf"), ("two_link", "two_link_urdf")] {
        let (mut a, mut b) = (
            Plant::from_scenario(&load(hand)),
            Plant::from_scenario(&load(urdf)),
        );
        assert!(matches!(b.model(), Model::Urdf(_)));
        assert_eq!(a.torque_limit(), b.torque_limit());
        for k in 0..2000 {
            let t = k as f64 * a.period();
            let u = joints(&[5.0 * (1.3 * t).sin(), 2.0 * (0.7 * t).cos()][..a.dof()]);
            let (ua, _) = a.saturate(&u);
            a.step_period(t, &ua);
            b.step_period(t, &ua);
        }
        let d = max_abs_diff(a.q(), b.q()).max(max_abs_diff(a.dq(), b.dq()));
        assert!(d < 1e-9, "{hand}: URDF trajectory off by {d:e}");
        assert!(a.q()[0].abs() > 0.1, "{hand}: the arm moved");
    }
}

/// `u_k = g(q_k)` held over each period: the 7-joint arm stays where it started.
#[test]
fn gravity_compensated_panda_holds_still_in_the_plant() {
    let s = load("panda");
    let mut p = Plant::from_scenario(&s);
    let robot = urdf_of(&s);
    no_disturbance_plant(&mut p, &s);
    let q0 = *p.q();
    for k in 0..10_000 {
        let u = robot.gravity_torques(p.q());
        p.advance(k as f64 * p.period(), p.period(), &u, 1);
    }
    let moved = max_abs_diff(p.q(), &q0);
    assert!(moved < 1e-9, "moved {moved:e}");
    // Without it the arm falls.
    let mut p = Plant::from_scenario(&s);
    no_disturbance_plant(&mut p, &s);
    for k in 0..200 {
        p.advance(k as f64 * p.period(), p.period(), &[0.0; MAX_DOF], 1);
    }
    assert!(max_abs_diff(p.q(), &q0) > 1e-2);
}

/// A plant from the scenario with its disturbance removed.
fn no_disturbance_plant(p: &mut Plant, s: &Scenario) {
    let mut s = s.clone();
    no_disturbance(&mut s);
    *p = Plant::from_scenario(&s);
}

#[global_allocator]
static GLOBAL: CountingAlloc = CountingAlloc;

#[test]
fn panda_plant_steps_without_allocating() {
    let mut p = Plant::from_scenario(&load("panda"));
    let u = joints(&[1.0, -2.0, 0.5, 3.0, -0.2, 0.1, 0.05]);
    p.step_period(0.0, &u);
    let before = allocations();
    for k in 1..1000 {
        let t = k as f64 * p.period();
        std::hint::black_box(p.acceleration(t, &u));
        p.step_period(t, &u);
    }
    assert_eq!(allocations() - before, 0);
    let before = allocations();
    std::hint::black_box(vec![0u8; 4]);
    assert!(allocations() > before, "the counter counts");
}
