//! Disturbance observers: each estimates the lumped uncertainty `dbar` of
//! `qdd = f0(q, dq) + B0(q) u + dbar` (docs/ARCHITECTURE.md, section 2) from the measured velocity and
//! the nominal acceleration, one joint at a time.
//!
//! Timing convention shared by all: at sample k the law uses [`Observer::estimate`]
//! (`dhat_k`, built from measurements up to `dq_{k-1}`), then [`Observer::update`] is
//! given `dq_k` and the nominal acceleration `f0(x_k) + B0(x_k) u_k` of the torque just
//! computed (held until k+1). A new observer is one file implementing the trait; the loop
//! ([`crate::Controller`]) does not change.

#[cfg(test)]
mod accuracy;
mod leso;
mod ndob;
mod none;
mod smdob;
mod smdob_implicit;
mod sto;

pub use leso::{Leso, LesoGains};
pub use ndob::{Ndob, NdobGains};
pub use none::NoObserver;
pub use smdob::{Smdob, SmdobGains};
pub use smdob_implicit::SmdobImplicit;
pub use sto::{Sto, StoGains};

use crate::Joints;

pub trait Observer: Send {
    /// dhat_k: the estimate used in the torque of this sample.
    fn estimate(&self) -> &Joints;
    /// xhat_k (velocity estimate) for telemetry; zeros if the observer has none.
    fn velocity_estimate(&self) -> &Joints;
    /// Advance from sample k to k+1 given the measured velocity dq_k, the nominal
    /// acceleration f0(x_k) + B0(x_k) u_k with the torque just computed, and the period h.
    fn update(&mut self, dq: &Joints, nominal_acc: &Joints, h: f64);
    /// Bumpless (re)start from the current measurement: xhat = dq, dhat = 0 (or a documented better choice).
    fn reset(&mut self, dq: &Joints);
    /// After a gap in the samples (states lost in a stall): the disturbance estimate is
    /// kept, the velocity estimate re-synchronised with the measurement, so the missing
    /// time is not integrated as one step.
    fn resync(&mut self, dq: &Joints);
}

/// What the extended-state observers (SMDOB, LESO, STO) carry for `dof` joints: the
/// velocity estimate `xhat` and the disturbance estimate `dhat`.
#[derive(Debug, Clone, Copy)]
struct ExtendedState {
    pub dof: usize,
    pub xhat: Joints,
    pub dhat: Joints,
}

impl ExtendedState {
    /// The paper's start: xhat = dhat = 0.
    pub fn new(dof: usize) -> Self {
        ExtendedState {
            dof: dof.min(crate::MAX_DOF),
            xhat: [0.0; crate::MAX_DOF],
            dhat: [0.0; crate::MAX_DOF],
        }
    }

    /// Bumpless (re)start: xhat = dq, dhat = 0, so the first torque after a restart
    /// carries no estimate that could jump.
    pub fn reset(&mut self, dq: &Joints) {
        let dof = self.dof;
        *self = ExtendedState::new(dof);
        self.xhat[..dof].copy_from_slice(&dq[..dof]);
    }
}

/// The explicit-Euler extended-state observers (SMDOB, LESO, STO) differ only in how the
/// velocity error `xt = dq - xhat` drives them; each gain set says how.
pub trait Injection: Send + Copy {
    /// For velocity error `xt` and the current estimate `dhat`: the correction added to
    /// `xhat'` (beyond `f0 + B0 u + dhat`) and `dhat'`.
    fn rates(&self, xt: f64, dhat: f64) -> (f64, f64);
}

/// An extended-state observer discretised with explicit Euler at the control period:
/// `xhat_{k+1} = xhat_k + h (a_k + dhat_k + c_k)`, `dhat_{k+1} = dhat_k + h r_k`, with
/// `(c_k, r_k)` its injection's rates at `xt_k = dq_k - xhat_k`.
#[derive(Debug, Clone)]
pub struct Explicit<I> {
    injection: I,
    state: ExtendedState,
}

impl<I: Injection> Explicit<I> {
    /// The paper's start: `xhat = dhat = 0`.
    pub fn new(dof: usize, injection: I) -> Self {
        Explicit {
            injection,
            state: ExtendedState::new(dof),
        }
    }
}

impl<I: Injection> Observer for Explicit<I> {
    fn estimate(&self) -> &Joints {
        &self.state.dhat
    }

    fn velocity_estimate(&self) -> &Joints {
        &self.state.xhat
    }

    fn update(&mut self, dq: &Joints, nominal_acc: &Joints, h: f64) {
        let s = &mut self.state;
        for j in 0..s.dof {
            let xt = dq[j] - s.xhat[j];
            let (correction, rate) = self.injection.rates(xt, s.dhat[j]);
            s.xhat[j] += h * (nominal_acc[j] + s.dhat[j] + correction);
            s.dhat[j] += h * rate;
        }
    }

    fn reset(&mut self, dq: &Joints) {
        self.state.reset(dq);
    }

    fn resync(&mut self, dq: &Joints) {
        let s = &mut self.state;
        s.xhat[..s.dof].copy_from_slice(&dq[..s.dof]);
    }
}

/// `sgn` with `sgn(0) = 0`, as the set-valued sign's single-valued selection used by the
/// explicit discretisations.
fn sgn(x: f64) -> f64 {
    if x > 0.0 {
        1.0
    } else if x < 0.0 {
        -1.0
    } else {
        0.0
    }
}
