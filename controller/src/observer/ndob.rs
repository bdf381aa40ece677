//! Nonlinear disturbance observer (Chen, Ballance, Gawthrop & O'Reilly, "A nonlinear
//! disturbance observer for robotic manipulators", IEEE TIE 47(4) 2000) with `L = c I` and
//! `p(dq) = c dq`, written at the acceleration level (the nominal acceleration
//! `f0 + B0 u` replaces their `M^-1 (u - C dq - G)`). Controller name `ndob`, gain
//! `[controller.ndob] c`.
//!
//! Per joint: `dhat = z + c dq`, `z' = -c z - c (c dq + f0 + B0 u)`, which gives
//! `dhat' = c (dbar - dhat)`: a first-order low-pass of the lumped uncertainty with
//! bandwidth c (no velocity estimate: `velocity_estimate` is zero).
//!
//! Discretisation: explicit Euler of z at the control period h,
//! `z_{k+1} = z_k - h c (z_k + c dq_k + a_k)` with `a_k = f0(x_k) + B0(x_k) u_k`, and
//! `dhat_k = z_k + c dq_k` formed when `dq_k` arrives (used in `u_{k+1}`). Eliminating z:
//! `dhat_{k+1} = (1 - c h) dhat_k + c h dbar_k` with `dbar_k = (dq_{k+1} - dq_k)/h - a_k`,
//! the mean uncertainty over the step: an exact discrete first-order filter with pole
//! `1 - c h` (stable for `c h < 2`, non-oscillating for `c h < 1`). The exact (ZOH)
//! discretisation of the z equation was not used: `dq` is not constant over the step, and
//! that form leaves a bias of order `(c h)^2 a_k / 2` in `dhat`.
//!
//! Initial/reset state: `z = -c dq` at the first measurement, so `dhat` starts at 0.

use super::Observer;
use crate::gains::{Gains, positive};
use crate::{Joints, MAX_DOF};
use serde::{Deserialize, Serialize};

/// Gain `L = c I`, `[controller.ndob]`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NdobGains {
    pub c: f64,
}

impl Gains for NdobGains {
    fn check(&self) -> Result<(), (&'static str, String)> {
        positive("c", self.c)
    }
}

#[derive(Debug, Clone)]
pub struct Ndob {
    dof: usize,
    c: f64,
    z: Joints,
    dhat: Joints,
    started: bool,
    zeros: Joints,
}

impl Ndob {
    pub fn new(dof: usize, gains: NdobGains) -> Ndob {
        let zeros = [0.0; MAX_DOF];
        Ndob {
            dof: dof.min(MAX_DOF),
            c: gains.c,
            z: zeros,
            dhat: zeros,
            started: false,
            zeros,
        }
    }
}

impl Observer for Ndob {
    fn estimate(&self) -> &Joints {
        &self.dhat
    }

    fn velocity_estimate(&self) -> &Joints {
        &self.zeros
    }

    fn update(&mut self, dq: &Joints, nominal_acc: &Joints, h: f64) {
        let c = self.c;
        if !self.started {
            self.reset(dq);
        }
        for j in 0..self.dof {
            self.dhat[j] = self.z[j] + c * dq[j];
            self.z[j] -= h * c * (self.dhat[j] + nominal_acc[j]);
        }
    }

    /// `dhat = z + c dq` is kept: `z` moves with the measurement.
    fn resync(&mut self, dq: &Joints) {
        let n = self.dof;
        for ((z, &d), &v) in self.z[..n].iter_mut().zip(&self.dhat[..n]).zip(&dq[..n]) {
            *z = d - self.c * v;
        }
    }

    fn reset(&mut self, dq: &Joints) {
        for (z, &v) in self.z.iter_mut().zip(dq).take(self.dof) {
            *z = -self.c * v;
        }
        self.dhat = [0.0; MAX_DOF];
        self.started = true;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testkit::*;

    /// Exact data of a constant disturbance D (`dq_{k+1} = dq_k + h (a_k + D)`) gives
    /// `dhat_k = D (1 - (1 - c h)^k)`: the documented discrete pole.
    #[test]
    fn ndob_discrete_pole_is_one_minus_c_h() {
        let (c, h, big_d) = (100.0, 1e-3, 1.5);
        let mut o = Ndob::new(1, NdobGains { c });
        let mut dq = 0.3;
        for k in 0..50 {
            let a = (k as f64 * 0.1).sin();
            o.update(&joints(&[dq]), &joints(&[a]), h);
            let expected = big_d * (1.0 - (1.0 - c * h).powi(k));
            assert!(
                (o.estimate()[0] - expected).abs() < 1e-12,
                "k={k}: {} vs {expected}",
                o.estimate()[0]
            );
            dq += h * (a + big_d);
        }
    }
}
