//! The paper's SMDOB, Eqs. (10)-(11), with the sign term discretised implicitly
//! (backward Euler on the set-valued sign, as in Acary & Brogliato, "Implicit Euler
//! numerical scheme and chattering-free implementation of sliding mode systems",
//! Systems & Control Letters 59 (2010) 284-293). Controller name `smdob-implicit`;
//! same gains as `smdob` (`[controller.smdob]`).
//!
//! Per joint, with `Sgn` the set-valued sign (`Sgn(0) = [-1, 1]`), take one backward Euler
//! step over `[t_k, t_{k+1}]`. The torque, hence the nominal acceleration
//! `a_k = f0(x_k) + B0(x_k) u_k`, is held over the step and known; the velocity
//! `dq_{k+1}` is measured at the new step, so the sign's argument
//! `xt_{k+1} = dq_{k+1} - xhat_{k+1}` pairs a measurement and an estimate of the same instant.
//! The unknowns are the new observer state `(xhat_{k+1}, dhat_{k+1})` and `s ∈ Sgn(xt_{k+1})`:
//!
//! ```text
//! xhat_{k+1} = xhat_k + h (a_k + dhat_{k+1} + l1 xt_{k+1})            (10)
//! dhat_{k+1} = dhat_k + h (-l2 dhat_{k+1} + l3 s),  s ∈ Sgn(xt_{k+1})  (11)
//! ```
//!
//! (11) gives `dhat_{k+1} = p (dhat_k + h l3 s)` with `p = 1 / (1 + h l2)`. Putting it in
//! (10) and using `xt_{k+1} = dq_{k+1} - xhat_{k+1}`:
//!
//! ```text
//! (1 + h l1) xt_{k+1} = w - g s,   w = dq_{k+1} - xhat_k - h a_k - h p dhat_k,   g = h^2 p l3 > 0.
//! ```
//!
//! As `1 + h l1 > 0`, `xt_{k+1}` has the sign of `w - g s`, and the inclusion
//! `s ∈ Sgn(w - g s)` has the unique solution `s = proj_[-1,1](w / g)`:
//! - `|w| <= g` (the sliding band): `xt_{k+1} = 0`, `s = w / g`: no switching at all;
//! - otherwise `s = sgn(w)` and `xt_{k+1} = (w - g sgn(w)) / (1 + h l1)`.
//!
//! Then `dhat_{k+1} = p (dhat_k + h l3 s)` and `xhat_{k+1} = dq_{k+1} - xt_{k+1}`. In the band
//! (and with `xhat_k = dq_k` from the previous step) this is `dhat_{k+1} = (dq_{k+1} - dq_k)/h - a_k`,
//! the mean of `dbar` over the step: the estimate follows `dbar` as long as it needs to
//! change by less than `h l3` per sample, the discrete form of the sliding condition.
//! Outside the band it moves by `h l3 p` like the explicit form. Both linear parts are
//! implicit too, so no `h l1 < 2` or `h l2 < 2` bound applies. A noisy velocity of more than
//! `g` per sample leaves the band, so with noise the scheme degrades toward the explicit one.
//!
//! Timing: the step over `[t_k, t_{k+1}]` needs `dq_{k+1}`, so it runs in the `update` of
//! sample k+1 and the estimate used in `u_{k+2}` is the state at `t_{k+1}`. That is the
//! same information the explicit form uses (its `dhat_{k+2}` is built from `sgn(xt_{k+1})`).
//! [`Observer::velocity_estimate`] returns the prediction `xhat_k + h (a_k + dhat_k)` of the
//! next measured velocity, so that `dq - xhat` in telemetry is the innovation, as for `smdob`.
//!
//! Initial state `xhat = dhat = 0` (paper Sec. 4); the first `update` only records `a_0`.

use super::Observer;
use super::SmdobGains;
use crate::{Joints, MAX_DOF};

#[derive(Debug, Clone)]
pub struct SmdobImplicit {
    dof: usize,
    gains: SmdobGains,
    /// State at the last measured sample.
    xhat: Joints,
    dhat: Joints,
    /// Nominal acceleration held since the last measured sample.
    acc: Joints,
    /// Whether `acc` belongs to a step still to be taken.
    pending: bool,
    /// Prediction of the next measured velocity (telemetry only).
    xpred: Joints,
}

impl SmdobImplicit {
    pub fn new(dof: usize, gains: SmdobGains) -> SmdobImplicit {
        let zeros = [0.0; MAX_DOF];
        SmdobImplicit {
            dof: dof.min(MAX_DOF),
            gains,
            xhat: zeros,
            dhat: zeros,
            acc: zeros,
            pending: false,
            xpred: zeros,
        }
    }
}

impl Observer for SmdobImplicit {
    fn estimate(&self) -> &Joints {
        &self.dhat
    }

    fn velocity_estimate(&self) -> &Joints {
        &self.xpred
    }

    fn update(&mut self, dq: &Joints, nominal_acc: &Joints, h: f64) {
        let SmdobGains { l1, l2, l3 } = self.gains;
        let p = 1.0 / (1.0 + h * l2);
        let g = h * h * p * l3;
        for j in 0..self.dof {
            if self.pending {
                let w = dq[j] - self.xhat[j] - h * self.acc[j] - h * p * self.dhat[j];
                let s = (w / g).clamp(-1.0, 1.0);
                let xt = (w - g * s) / (1.0 + h * l1);
                self.dhat[j] = p * (self.dhat[j] + h * l3 * s);
                self.xhat[j] = dq[j] - xt;
            }
            self.acc[j] = nominal_acc[j];
            self.xpred[j] = self.xhat[j] + h * (nominal_acc[j] + self.dhat[j]);
        }
        self.pending = true;
    }

    /// The pending step spans the gap: it is dropped, not solved.
    fn resync(&mut self, dq: &Joints) {
        let n = self.dof;
        self.xhat[..n].copy_from_slice(&dq[..n]);
        self.xpred = self.xhat;
        self.pending = false;
    }

    fn reset(&mut self, dq: &Joints) {
        let n = self.dof;
        *self = SmdobImplicit::new(n, self.gains);
        self.xhat[..n].copy_from_slice(&dq[..n]);
        self.xpred = self.xhat;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::observer::Smdob;
    use crate::testkit::*;

    fn implicit() -> Box<SmdobImplicit> {
        Box::new(SmdobImplicit::new(1, one_link_gains("smdob")))
    }

    /// One step solves (10)-(11) with `s ∈ Sgn(xt_{k+1})`, inside and outside the band.
    #[test]
    fn smdob_implicit_step_satisfies_the_backward_euler_inclusion() {
        let g = SmdobGains {
            l1: 5.0,
            l2: 3.0,
            l3: 8.0,
        };
        let h = 1e-3;
        // (xhat_k, dhat_k, a_k, dq_{k+1}); w/g ranges from deep inside the band to far outside.
        let cases = [
            (0.1, 0.3, 1.0, 0.1011),
            (0.1, 0.3, 1.0, 0.1013),
            (0.0, -1.0, 2.0, 0.5),
            (0.2, 0.0, -3.0, -0.4),
        ];
        let mut inside = 0;
        for (x0, d0, a, dq1) in cases {
            let mut o = SmdobImplicit::new(1, g);
            o.xhat[0] = x0;
            o.dhat[0] = d0;
            o.acc[0] = a;
            o.pending = true;
            o.update(&crate::testkit::joints(&[dq1]), &[0.0; MAX_DOF], h);
            let (x1, d1) = (o.xhat[0], o.dhat[0]);
            let xt = dq1 - x1;
            // (11) solved for s; (10) as a residual.
            let s = (d1 * (1.0 + h * g.l2) - d0) / (h * g.l3);
            let r10 = x1 - x0 - h * (a + d1 + g.l1 * xt);
            assert!(r10.abs() < 1e-14, "Eq. (10) residual {r10}");
            assert!(s.abs() <= 1.0 + 1e-12, "s = {s} outside [-1, 1]");
            if xt == 0.0 {
                inside += 1;
            } else {
                assert!((s - xt.signum()).abs() < 1e-12, "s = {s} but xt = {xt}");
            }
        }
        assert!(
            inside >= 1 && inside < cases.len(),
            "cases must cover the band and outside it: {inside}"
        );
    }

    /// Same plant, same gains, same period: the implicit sign removes the sample-rate
    /// switching, so the total variation of dhat drops to that of d itself.
    #[test]
    fn smdob_implicit_chatters_at_least_5x_less_than_explicit() {
        let d = |t: f64| 0.5 + 0.2 * (0.5 * t).cos();
        let gains: SmdobGains = one_link_gains("smdob");
        let explicit = run_known_plant(Box::new(Smdob::new(1, gains)), d, 20.0);
        let implicit = run_known_plant(Box::new(SmdobImplicit::new(1, gains)), d, 20.0);
        let tv = |s: &[Sample]| total_variation(s, 10.0, |x| x.dhat[0]);
        let (te, ti) = (tv(&explicit), tv(&implicit));
        assert!(
            ti * 5.0 <= te,
            "total variation of dhat: explicit {te}, implicit {ti}"
        );
        // And the implicit estimate is not just flat: it follows d's own variation (~0.6).
        let tv_d = total_variation(&implicit, 10.0, |x| x.dbar[0]);
        assert!((ti - tv_d).abs() < 0.1 * tv_d, "implicit {ti} vs d {tv_d}");
        // The torque inherits it (summary's `tv_u`).
        let tv_u = |s: &[Sample]| total_variation(s, 10.0, |x| x.u[0]);
        let (ue, ui) = (tv_u(&explicit), tv_u(&implicit));
        assert!(
            ui * 2.0 <= ue,
            "total variation of u: explicit {ue}, implicit {ui}"
        );
    }

    #[test]
    fn smdob_implicit_reset_restarts_from_the_measurement() {
        let mut o = implicit();
        o.update(&joints(&[1.0]), &joints(&[5.0]), 1e-3);
        o.update(&joints(&[1.2]), &joints(&[5.0]), 1e-3);
        assert!(o.estimate()[0] != 0.0);
        o.reset(&joints(&[0.7]));
        assert_eq!((o.estimate()[0], o.velocity_estimate()[0]), (0.0, 0.7));
        // The first update after a reset takes no step (no held acceleration yet).
        o.update(&joints(&[0.9]), &joints(&[1.0]), 1e-3);
        assert_eq!(o.estimate()[0], 0.0);
    }
}
