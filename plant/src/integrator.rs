//! Classic fixed-step fourth-order Runge-Kutta over the second-order state `(q, dq)`.

use crate::{Joints, MAX_DOF};

/// Advances `(q, dq)` by one RK4 step of size `h` from time `t`, where
/// `accel(ts, q, dq, out)` writes `qdd` at stage time `ts`. The stages are evaluated at
/// `t`, `t + h/2` (twice) and `t + h`; any torque the closure holds constant is thus held
/// over the step while time-varying inputs (the disturbance) are sampled at stage times.
///
/// All `MAX_DOF` lanes are updated (branch-free, vectorisable); unused lanes stay 0.0 as
/// long as `accel` leaves them 0.0 in `out`, which it must.
#[inline]
pub fn rk4_step<F>(t: f64, h: f64, q: &mut Joints, dq: &mut Joints, mut accel: F)
where
    F: FnMut(f64, &Joints, &Joints, &mut Joints),
{
    let half = 0.5 * h;
    let (t_mid, t_end) = (t + half, t + h);

    let mut a1 = [0.0; MAX_DOF];
    accel(t, q, dq, &mut a1);

    let mut q2 = [0.0; MAX_DOF];
    let mut v2 = [0.0; MAX_DOF];
    for i in 0..MAX_DOF {
        q2[i] = q[i] + half * dq[i];
        v2[i] = dq[i] + half * a1[i];
    }
    let mut a2 = [0.0; MAX_DOF];
    accel(t_mid, &q2, &v2, &mut a2);

    let mut q3 = [0.0; MAX_DOF];
    let mut v3 = [0.0; MAX_DOF];
    for i in 0..MAX_DOF {
        q3[i] = q[i] + half * v2[i];
        v3[i] = dq[i] + half * a2[i];
    }
    let mut a3 = [0.0; MAX_DOF];
    accel(t_mid, &q3, &v3, &mut a3);

    let mut q4 = [0.0; MAX_DOF];
    let mut v4 = [0.0; MAX_DOF];
    for i in 0..MAX_DOF {
        q4[i] = q[i] + h * v3[i];
        v4[i] = dq[i] + h * a3[i];
    }
    let mut a4 = [0.0; MAX_DOF];
    accel(t_end, &q4, &v4, &mut a4);

    let sixth = h / 6.0;
    for i in 0..MAX_DOF {
        // The velocity slopes k_q are dq, v2, v3, v4; the acceleration slopes a1..a4.
        q[i] += sixth * (dq[i] + 2.0 * (v2[i] + v3[i]) + v4[i]);
        dq[i] += sixth * (a1[i] + 2.0 * (a2[i] + a3[i]) + a4[i]);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Harmonic oscillator `qdd = -w^2 q` forced by `cos(t)`: smooth with a closed form.
    fn forced_oscillator(t: f64, q: &Joints, _dq: &Joints, out: &mut Joints) {
        out[0] = -4.0 * q[0] + t.cos();
    }

    /// Exact solution of `qdd = -4 q + cos t`, `q(0) = 1`, `dq(0) = 0`:
    /// `q = (2/3) cos 2t + (1/3) cos t`.
    fn exact(t: f64) -> (f64, f64) {
        (
            2.0 / 3.0 * (2.0 * t).cos() + (t).cos() / 3.0,
            -4.0 / 3.0 * (2.0 * t).sin() - (t).sin() / 3.0,
        )
    }

    fn integrate(steps: u32, horizon: f64) -> (f64, f64) {
        let (mut q, mut dq) = ([0.0; MAX_DOF], [0.0; MAX_DOF]);
        q[0] = 1.0;
        let h = horizon / steps as f64;
        for k in 0..steps {
            rk4_step(k as f64 * h, h, &mut q, &mut dq, forced_oscillator);
        }
        (q[0], dq[0])
    }

    #[test]
    fn rk4_error_falls_sixteenfold_when_the_step_halves_on_a_forced_oscillator() {
        let horizon = 3.0;
        let (qe, dqe) = exact(horizon);
        let err = |steps| {
            let (q, dq) = integrate(steps, horizon);
            (q - qe).abs().max((dq - dqe).abs())
        };
        // Forcing sampled at the right stage times is needed for 4th order: sampling it
        // at t only would make the ratio ~2.
        for steps in [60, 120, 240] {
            let ratio = err(steps) / err(2 * steps);
            println!("steps {steps}: error ratio {ratio:.2}");
            assert!(
                (12.0..20.0).contains(&ratio),
                "steps {steps}: ratio {ratio}"
            );
        }
    }

    #[test]
    fn rk4_leaves_unused_lanes_at_zero() {
        let (mut q, mut dq) = ([0.0; MAX_DOF], [0.0; MAX_DOF]);
        q[0] = 1.0;
        for k in 0..100 {
            rk4_step(k as f64 * 0.01, 0.01, &mut q, &mut dq, forced_oscillator);
        }
        assert!(q[0] != 1.0);
        assert!(q[1..].iter().chain(&dq[1..]).all(|&x| x == 0.0));
    }
}
