//! The tracking law, paper Eq. (8) for n = 2 (docs/ARCHITECTURE.md, section 2), componentwise per joint:
//!
//! `e1 = qd - q`, `de1 = dqd - dq`, `e2 = de1 + a1 e1`, `v = qdd_d + a1 de1`,
//! `u = B0^-1 (k e2 - f0 + v - dhat)`.
//!
//! With the plant `qdd = f0 + B0 u + dbar` this gives `de2 = -k e2 - (dbar - dhat)`
//! (Eq. (9)), so a perfect estimate leaves `de2 = -k e2`.

use crate::nominal::Nominal;
use crate::{Joints, MAX_DOF};
use scenario::LawGains;

/// What the law computed for one sample.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LawOutput {
    /// Torque `u`.
    pub u: Joints,
    /// Tracking error `e1 = qd - q`.
    pub e1: Joints,
    /// Filtered error `e2 = de1 + a1 e1`.
    pub e2: Joints,
    /// Nominal drift `f0(q, dq)` (reused for the observer's nominal acceleration).
    pub f0: Joints,
}

/// Eq. (8). `desired` is `(qd, dqd, qdd_d)` as [`crate::Reference::at`] returns it.
pub fn tracking_law(
    gains: &LawGains,
    nominal: &Nominal,
    q: &Joints,
    dq: &Joints,
    desired: (&Joints, &Joints, &Joints),
    dhat: &Joints,
) -> LawOutput {
    let (qd, dqd, qdd_d) = desired;
    let f0 = nominal.f0(q, dq);
    let (mut e1, mut e2, mut w) = ([0.0; MAX_DOF], [0.0; MAX_DOF], [0.0; MAX_DOF]);
    for j in 0..nominal.dof() {
        e1[j] = qd[j] - q[j];
        let de1 = dqd[j] - dq[j];
        e2[j] = de1 + gains.a1 * e1[j];
        let v = qdd_d[j] + gains.a1 * de1;
        w[j] = gains.k * e2[j] - f0[j] + v - dhat[j];
    }
    LawOutput {
        u: nominal.b0_inv_mul(q, &w),
        e1,
        e2,
        f0,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Reference;
    use crate::testkit::{joints, paper_two_link_params, rk4};
    use dynamics::{Pendulum, PendulumParams, TwoLink};
    use scenario::{Shape, Signal};

    /// Runs the law with `dhat` = the true (acceleration) disturbance on the plant
    /// `qdd = f0 + B0 u + d(t)` and checks `e2(t) = e2(0) exp(-k t)` per joint.
    /// A small sample period keeps the zero-order-hold error (O(h)) below the tolerance.
    fn check_error_dynamics(
        nominal: Nominal,
        reference: &[Signal],
        q0: &[f64],
        d: fn(f64) -> Joints,
    ) {
        let gains = LawGains { a1: 1.0, k: 3.0 };
        let r = Reference::new(reference);
        let dof = nominal.dof();
        let (mut q, mut dq) = (joints(q0), [0.0; MAX_DOF]);
        let h = 1e-4;
        let mut e2_0 = None;
        let mut worst = 0.0f64;
        for k in 0..20_000 {
            let t = k as f64 * h;
            let (qd, dqd, qdd) = r.at(t);
            let out = tracking_law(&gains, &nominal, &q, &dq, (&qd, &dqd, &qdd), &d(t));
            let e2_0 = *e2_0.get_or_insert(out.e2);
            for (e2, e2_0) in out.e2.iter().zip(&e2_0).take(dof) {
                let expected = e2_0 * (-gains.k * t).exp();
                worst = worst.max((e2 - expected).abs() / e2_0.abs());
            }
            // Fine steps inside the sample with the torque held; d is evaluated continuously.
            for s in 0..4 {
                let hs = h / 4.0;
                rk4(&mut q, &mut dq, t + s as f64 * hs, hs, |t, q, dq| {
                    let mut a = nominal.f0(q, dq);
                    let b = nominal.b0_mul(q, &out.u);
                    let dd = d(t);
                    for j in 0..dof {
                        a[j] += b[j] + dd[j];
                    }
                    a
                });
            }
        }
        assert!(
            worst < 2e-3,
            "relative deviation of e2 from exp(-k t): {worst}"
        );
    }

    #[test]
    fn law_with_exact_estimate_gives_de2_equal_minus_k_e2_one_link() {
        let nominal = Nominal::Pendulum(Pendulum::new(&PendulumParams {
            gravity_accel: 3.9,
            damping: 0.0,
            g0: 0.8,
        }));
        let reference = [Signal {
            offset: 0.0,
            amplitude: 1.0,
            omega: 1.0,
            shape: Shape::Cos,
        }];
        check_error_dynamics(nominal, &reference, &[0.0], |t| {
            joints(&[0.5 + 2.0 * (3.0 * t).sin()])
        });
    }

    #[test]
    fn law_with_exact_estimate_gives_de2_equal_minus_k_e2_two_link() {
        let nominal = Nominal::TwoLink(TwoLink::new(&paper_two_link_params()));
        let reference = crate::testkit::paper_two_link_reference();
        check_error_dynamics(nominal, &reference, &[0.5, -0.3], |t| {
            joints(&[3.0 * (2.0 * t).cos(), -4.0])
        });
    }
}
