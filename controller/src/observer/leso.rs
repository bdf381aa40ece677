//! Linear extended state observer (Han, "From PID to active disturbance rejection control",
//! IEEE TIE 56(3) 2009; bandwidth tuning: Gao, "Scaling and bandwidth-parameterization based
//! controller tuning", ACC 2003), in the velocity-measured form used here. Controller name
//! `leso`, gains `[controller.leso] w0`.
//!
//! Per joint, with `xt = dq - xhat`:
//! `xhat' = f0 + B0 u + dhat + beta1 xt`, `dhat' = beta2 xt`, `beta1 = 2 w0`, `beta2 = w0^2`
//! (both error poles at `-w0`).
//!
//! Discretisation: explicit Euler at the control period h:
//! `xhat_{k+1} = xhat_k + h (a_k + dhat_k + beta1 xt_k)`, `dhat_{k+1} = dhat_k + h beta2 xt_k`.
//! With `dq_{k+1} = dq_k + h (a_k + dbar_k)` (`dbar_k` the mean over the step) the error
//! `(xt, dbar - dhat)` evolves by `[[1 - h beta1, h], [-h beta2, 1]]`, whose characteristic
//! polynomial is `(z - (1 - w0 h))^2`: a double eigenvalue `1 - w0 h`, stable for `w0 h < 2`
//! and free of sample-rate sign alternation for `w0 h < 1`.

use super::{ExtendedState, Observer};
use crate::Joints;
use scenario::LesoGains;

#[derive(Debug, Clone)]
pub struct Leso {
    beta1: f64,
    beta2: f64,
    state: ExtendedState,
}

impl Leso {
    pub fn new(dof: usize, gains: LesoGains) -> Leso {
        let w0 = gains.w0;
        Leso {
            state: ExtendedState::new(dof),
            beta1: 2.0 * w0,
            beta2: w0 * w0,
        }
    }
}

impl Observer for Leso {
    fn estimate(&self) -> &Joints {
        &self.state.dhat
    }

    fn velocity_estimate(&self) -> &Joints {
        &self.state.xhat
    }

    fn update(&mut self, dq: &Joints, nominal_acc: &Joints, h: f64) {
        for j in 0..self.state.dof {
            let xt = dq[j] - self.state.xhat[j];
            self.state.xhat[j] += h * (nominal_acc[j] + self.state.dhat[j] + self.beta1 * xt);
            self.state.dhat[j] += h * self.beta2 * xt;
        }
    }

    fn reset(&mut self, dq: &Joints) {
        self.state.reset(dq);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testkit::*;

    fn leso() -> Box<Leso> {
        Box::new(Leso::new(1, one_link_gains().leso.unwrap()))
    }

    // Type-1 in dhat: a constant is estimated exactly up to the ZOH floor; measured 2.0e-3.
    #[test]
    fn leso_estimates_constant_disturbance_within_zoh_floor() {
        let e = late_estimate_error(&run_known_plant(leso(), constant_disturbance, 20.0));
        assert!(e < ZOH_FLOOR, "max |dhat - d| = {e}");
    }

    // A ramp-like d lags by 2 d'/w0 (error transfer s(s + 2 w0)/(s + w0)^2): 0.04, plus
    // sample lag and floor (0.0455); measured 0.041.
    #[test]
    fn leso_estimates_sine_disturbance_within_ramp_lag_2_dmax_over_w0() {
        let w0 = one_link_gains().leso.unwrap().w0;
        let e = late_estimate_error(&run_known_plant(leso(), sine_disturbance, 20.0));
        assert!(
            e < 2.0 * SINE_RATE / w0 + SINE_SAMPLE_LAG + ZOH_FLOOR,
            "max |dhat - d| = {e}"
        );
        assert!(
            e > 0.5 * 2.0 * SINE_RATE / w0,
            "lag {e} far below theory: is w0 what we think?"
        );
    }

    /// The explicit update's double eigenvalue is `1 - w0 h`: it contracts for w0 h < 2 and
    /// diverges beyond (fed with exact data of a constant disturbance, no loop).
    #[test]
    fn leso_explicit_update_is_stable_only_for_w0_h_below_2() {
        let final_error = |w0h: f64| {
            let h = 1e-3;
            let mut o = Leso::new(1, LesoGains { w0: w0h / h });
            let (mut dq, d) = (0.0, 1.0);
            for _ in 0..400 {
                o.update(&joints(&[dq]), &joints(&[0.0]), h);
                dq += h * d;
            }
            (o.estimate()[0] - d).abs()
        };
        assert!(final_error(1.9) < 1e-6, "w0 h = 1.9: {}", final_error(1.9));
        assert!(final_error(2.1) > 1.0, "w0 h = 2.1: {}", final_error(2.1));
    }
}
