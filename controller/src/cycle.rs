//! One controller cycle: what a registry entry builds. [`ObserverLaw`] is the tracking
//! law of paper Eq. (8) with one disturbance observer (every shipped controller); a
//! controller with another law implements [`Cycle`] itself.

use crate::law::tracking_law;
use crate::nominal::Nominal;
use crate::observer::Observer;
use crate::trajectory::Reference;
use crate::{Joints, MAX_DOF};
use scenario::LawGains;

/// Everything one sample produced (torque and telemetry).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ControlOutput {
    /// Torque `u_k`, Eq. (8).
    pub u: Joints,
    /// Desired position `q_d(t_k)`.
    pub qd: Joints,
    /// Tracking error `e1 = qd - q`.
    pub e1: Joints,
    /// `dhat_k`, the estimate used in `u_k`.
    pub dhat: Joints,
    /// The observer's velocity estimate paired with `dhat_k` (zeros if it has none).
    pub xhat: Joints,
    /// `f0(x_k) + B0(x_k) u_k`, for the monitor's `dbar_k = qdd_true - nominal_acc`.
    pub nominal_acc: Joints,
}

/// A controller's per-sample work. Nothing here may allocate.
pub trait Cycle: Send {
    fn dof(&self) -> usize;
    /// One sample at time `t` with measurement `(q, dq)`: the torque and its telemetry.
    fn step(&mut self, t: f64, q: &Joints, dq: &Joints) -> ControlOutput;
    /// Computes, without keeping it, the torque for a guess `(q, dq)` of the next state
    /// one period after `t`, so that code and data are in the caches when it comes.
    fn warm(&self, _t: f64, _q: &Joints, _dq: &Joints) {}
    /// The disturbance estimate the next sample will use (zeros without one).
    fn estimate(&self) -> &Joints;
    /// The velocity estimate paired with it (zeros without one).
    fn velocity_estimate(&self) -> &Joints;
    /// After lost samples: keep the estimate, re-synchronise with `dq`.
    fn resync(&mut self, dq: &Joints);
    /// Bumpless restart from the measurement `dq`.
    fn reset(&mut self, dq: &Joints);
}

/// Reference + nominal model + law gains of Eq. (8) + one observer.
pub struct ObserverLaw {
    reference: Reference,
    nominal: Nominal,
    law: LawGains,
    observer: Box<dyn Observer>,
    period: f64,
}

impl ObserverLaw {
    /// `period` is the control period h (s).
    pub fn new(
        reference: Reference,
        nominal: Nominal,
        law: LawGains,
        observer: Box<dyn Observer>,
        period: f64,
    ) -> ObserverLaw {
        ObserverLaw {
            reference,
            nominal,
            law,
            observer,
            period,
        }
    }
}

impl Cycle for ObserverLaw {
    fn dof(&self) -> usize {
        self.nominal.dof()
    }

    /// Computes u_k with dhat_k, then advances the observer to k+1 with h = the period.
    /// nominal_acc = f0(x_k) + B0(x_k) u_k.
    fn step(&mut self, t: f64, q: &Joints, dq: &Joints) -> ControlOutput {
        let (qd, dqd, qdd_d) = self.reference.at(t);
        let dhat = *self.observer.estimate();
        let xhat = *self.observer.velocity_estimate();
        let law = tracking_law(&self.law, &self.nominal, q, dq, (&qd, &dqd, &qdd_d), &dhat);
        let b0u = self.nominal.b0_mul(q, &law.u);
        let mut nominal_acc = [0.0; MAX_DOF];
        for j in 0..self.dof() {
            nominal_acc[j] = law.f0[j] + b0u[j];
        }
        self.observer.update(dq, &nominal_acc, self.period);
        ControlOutput {
            u: law.u,
            qd,
            e1: law.e1,
            dhat,
            xhat,
            nominal_acc,
        }
    }

    fn warm(&self, t: f64, q: &Joints, dq: &Joints) {
        let (qd, dqd, qdd_d) = self.reference.at(t + self.period);
        let dhat = self.observer.estimate();
        let law = tracking_law(&self.law, &self.nominal, q, dq, (&qd, &dqd, &qdd_d), dhat);
        std::hint::black_box(self.nominal.b0_mul(q, &law.u));
    }

    fn estimate(&self) -> &Joints {
        self.observer.estimate()
    }

    fn velocity_estimate(&self) -> &Joints {
        self.observer.velocity_estimate()
    }

    fn resync(&mut self, dq: &Joints) {
        self.observer.resync(dq);
    }

    fn reset(&mut self, dq: &Joints) {
        self.observer.reset(dq);
    }
}
