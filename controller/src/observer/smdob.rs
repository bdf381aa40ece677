//! The paper's sliding-mode disturbance observer, Eqs. (10)-(11), controller name `smdob`.
//!
//! Continuous time, per joint, with `xt = dq - xhat`:
//! `xhat' = f0 + B0 u + dhat + l1 xt`, `dhat' = -l2 dhat + l3 sgn(xt)`.
//!
//! Discretisation: explicit (forward) Euler at the control period h, the sign evaluated at
//! the current sample (the direct form of the paper's continuous equations):
//! `xt_k = dq_k - xhat_k`,
//! `xhat_{k+1} = xhat_k + h (a_k + dhat_k + l1 xt_k)` with `a_k = f0(x_k) + B0(x_k) u_k`,
//! `dhat_{k+1} = dhat_k + h (-l2 dhat_k + l3 sgn(xt_k))`.
//! Its linear part has eigenvalues `1 - h l1` and `1 - h l2` (stable for `h l1 < 2`,
//! `h l2 < 2`). Once sliding, `sgn(xt_k)` switches at the sample rate and `dhat` moves by
//! about `h l3` every sample: this is the discretisation chattering that
//! [`super::SmdobImplicit`] removes.
//!
//! Initial state `xhat = dhat = 0` (paper Sec. 4).

use super::{Explicit, Injection, sgn};
use crate::gains::{Gains, positive};
use serde::{Deserialize, Serialize};

/// SMDOB Eqs. (10)-(11) (the paper's lambda_1..3), `[controller.smdob]`; also used by
/// `smdob-implicit`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SmdobGains {
    pub l1: f64,
    pub l2: f64,
    pub l3: f64,
}

impl Gains for SmdobGains {
    fn check(&self) -> Result<(), (&'static str, String)> {
        positive("l1", self.l1)?;
        positive("l2", self.l2)?;
        positive("l3", self.l3)
    }
}

pub type Smdob = Explicit<SmdobGains>;

impl Injection for SmdobGains {
    /// `l1 xt` into `xhat'`; `dhat' = -l2 dhat + l3 sgn(xt)`.
    fn rates(&self, xt: f64, dhat: f64) -> (f64, f64) {
        let SmdobGains { l1, l2, l3 } = *self;
        (l1 * xt, -l2 * dhat + l3 * sgn(xt))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::observer::Observer;

    #[test]
    fn smdob_update_is_the_explicit_euler_step_of_eqs_10_11() {
        let g = SmdobGains {
            l1: 5.0,
            l2: 3.0,
            l3: 8.0,
        };
        let mut o = Smdob::new(1, g);
        let h = 1e-3;
        o.update(
            &[0.5, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
            &[2.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
            h,
        );
        // From xhat = dhat = 0: xt = 0.5 > 0.
        assert!((o.velocity_estimate()[0] - h * (2.0 + 5.0 * 0.5)).abs() < 1e-15);
        assert!((o.estimate()[0] - h * 8.0).abs() < 1e-15);
        o.reset(&[-0.25, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]);
        assert_eq!((o.velocity_estimate()[0], o.estimate()[0]), (-0.25, 0.0));
    }
}
