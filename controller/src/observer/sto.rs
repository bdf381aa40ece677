//! Super-twisting sliding-mode observer (Levant, "Robust exact differentiation via sliding
//! mode technique", Automatica 34(3) 1998; Davila, Fridman & Levant, "Second-order
//! sliding-mode observer for mechanical systems", IEEE TAC 50(11) 2005), in the
//! velocity-measured form where the integral (super-twisting) term is the disturbance
//! estimate, plus the optional linear term of the generalised algorithm (Moreno & Osorio,
//! "Strict Lyapunov functions for the super-twisting algorithm", IEEE TAC 57(4) 2012).
//! Controller name `sto`, gains `[controller.sto] k1, k2, k3`.
//!
//! Per joint, with `xt = dq - xhat`:
//! `xhat' = f0 + B0 u + dhat + k1 |xt|^(1/2) sgn(xt) + k3 xt`, `dhat' = k2 sgn(xt)`.
//! The error `w = dbar - dhat` obeys `xt' = w - k1 |xt|^(1/2) sgn(xt) - k3 xt`,
//! `w' = dbar' - k2 sgn(xt)`: the super-twisting algorithm, which reaches `xt = w = 0` in
//! finite time when `|dbar'| <= C`, `k2 > C` (necessary) and `k1` large enough (Levant 1998,
//! sufficient: `k1^2 >= 4 C (k2 + C) / (k2 - C)`; his practical choice, used for the
//! scenario files, is `k1 = 1.5 sqrt(C)`, `k2 = 1.1 C`); `k3 >= 0` only adds damping.
//!
//! Discretisation: explicit Euler at the control period h:
//! `xhat_{k+1} = xhat_k + h (a_k + dhat_k + k1 |xt_k|^(1/2) sgn(xt_k) + k3 xt_k)`,
//! `dhat_{k+1} = dhat_k + h k2 sgn(xt_k)`. Once sliding, `dhat` chatters by `h k2` per
//! sample and `xt` stays within O(h^2); the linear term alone is stable for `k3 h < 2`.

use super::{Explicit, Injection, sgn};
use crate::gains::{Gains, non_negative, positive};
use serde::{Deserialize, Serialize};

/// Gains, `[controller.sto]`: `k1 |xt|^(1/2) sgn(xt)` and `k2 sgn(xt)`, plus a linear term
/// `k3 xt` (0 for the classic form).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StoGains {
    pub k1: f64,
    pub k2: f64,
    #[serde(default)]
    pub k3: f64,
}

impl Gains for StoGains {
    fn check(&self) -> Result<(), (&'static str, String)> {
        positive("k1", self.k1)?;
        positive("k2", self.k2)?;
        non_negative("k3", self.k3)
    }
}

pub type Sto = Explicit<StoGains>;

impl Injection for StoGains {
    /// `k1 |xt|^(1/2) sgn(xt) + k3 xt` into `xhat'`; `dhat' = k2 sgn(xt)`.
    fn rates(&self, xt: f64, _dhat: f64) -> (f64, f64) {
        let StoGains { k1, k2, k3 } = *self;
        let s = sgn(xt);
        (k1 * xt.abs().sqrt() * s + k3 * xt, k2 * s)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testkit::*;

    /// Below the Levant condition (k2 < sup|d'|) the estimate cannot keep up with d.
    #[test]
    fn sto_loses_the_disturbance_when_k2_is_below_its_rate() {
        let weak = StoGains {
            k1: 1.0,
            k2: 0.5 * SINE_RATE,
            k3: 0.0,
        };
        let e = late_estimate_error(&run_known_plant(
            Box::new(Sto::new(1, weak)),
            sine_disturbance,
            20.0,
        ));
        assert!(e > 0.1, "max |dhat - d| = {e}");
    }
}
