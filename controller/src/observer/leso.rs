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

use super::{Explicit, Injection};
use crate::gains::{Gains, positive};
use serde::{Deserialize, Serialize};

/// Bandwidth-parameterised gains, `[controller.leso]`: `beta1 = 2 w0`, `beta2 = w0^2`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LesoGains {
    pub w0: f64,
}

impl Gains for LesoGains {
    fn check(&self) -> Result<(), (&'static str, String)> {
        positive("w0", self.w0)
    }
}

pub type Leso = Explicit<LesoGains>;

impl Injection for LesoGains {
    /// `beta1 xt` into `xhat'`; `dhat' = beta2 xt` (`beta1 = 2 w0`, `beta2 = w0^2`).
    fn rates(&self, xt: f64, _dhat: f64) -> (f64, f64) {
        (2.0 * self.w0 * xt, self.w0 * self.w0 * xt)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::observer::Observer;
    use crate::testkit::*;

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
