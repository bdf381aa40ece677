//! The plant: model + disturbance + integrator + actuator limits + brake.

use crate::integrator::rk4_step;
use crate::model::{Dynamics, Model, build};
use crate::{Disturbance, Joints, MAX_DOF};
use scenario::Scenario;

/// The simulated robot's true state and physics.
#[derive(Debug, Clone, PartialEq)]
pub struct Plant {
    model: Model,
    disturbance: Disturbance,
    dof: usize,
    q: Joints,
    dq: Joints,
    /// Per-joint actuator limit; 0.0 on unused lanes so saturation zeroes them.
    torque_limit: Joints,
    substeps: u32,
    rate_hz: f64,
    period: f64,
    braked: bool,
}

fn joints(values: &[f64]) -> Joints {
    let mut out = [0.0; MAX_DOF];
    for (o, &v) in out.iter_mut().zip(values) {
        *o = v;
    }
    out
}

/// Clips each of the first `dof` joints to `[-limit, limit]`; the flag says whether any
/// joint was clipped. Entries beyond `dof` come out 0.0.
#[inline]
pub(crate) fn saturate(dof: usize, torque_limit: &Joints, u: &Joints) -> (Joints, bool) {
    let mut out = [0.0; MAX_DOF];
    let mut clipped = false;
    for j in 0..dof {
        let limit = torque_limit[j];
        clipped |= u[j] > limit || u[j] < -limit;
        out[j] = u[j].clamp(-limit, limit);
    }
    (out, clipped)
}

impl Plant {
    /// The plant a (validated) scenario describes, at its initial state, brake released.
    pub fn from_scenario(s: &Scenario) -> Plant {
        let p = &s.plant;
        let model = build(&p.model);
        let dof = model.dof();
        Plant {
            model,
            disturbance: Disturbance::new(&p.disturbance),
            dof,
            q: joints(&p.initial_q),
            dq: joints(&p.initial_dq),
            torque_limit: joints(&p.torque_limit),
            substeps: p.substeps.max(1),
            rate_hz: s.run.rate_hz,
            period: s.period_s(),
            braked: false,
        }
    }

    pub fn dof(&self) -> usize {
        self.dof
    }

    pub fn model(&self) -> &Model {
        &self.model
    }

    pub fn q(&self) -> &Joints {
        &self.q
    }

    pub fn dq(&self) -> &Joints {
        &self.dq
    }

    /// Control period `1 / rate_hz` (s), the span of [`Plant::step_period`].
    pub fn period(&self) -> f64 {
        self.period
    }

    /// RK4 steps per control period.
    pub fn substeps(&self) -> u32 {
        self.substeps
    }

    pub fn torque_limit(&self) -> &Joints {
        &self.torque_limit
    }

    /// Overwrites the state (entries beyond `dof` are ignored and kept 0.0).
    pub fn set_state(&mut self, q: &Joints, dq: &Joints) {
        self.q = [0.0; MAX_DOF];
        self.dq = [0.0; MAX_DOF];
        self.q[..self.dof].copy_from_slice(&q[..self.dof]);
        self.dq[..self.dof].copy_from_slice(&dq[..self.dof]);
    }

    /// Clips each joint to `[-limit, limit]`; the flag says whether any joint was clipped.
    /// Entries beyond `dof` come out 0.0. Non-finite input is the caller's to reject.
    #[inline]
    pub fn saturate(&self, u: &Joints) -> (Joints, bool) {
        saturate(self.dof, &self.torque_limit, u)
    }

    /// `d(t)`.
    #[inline]
    pub fn disturbance(&self, t: f64) -> Joints {
        self.disturbance.at(t)
    }

    /// The true joint acceleration at the current state under actuator torque `u` at time
    /// `t` (the dynamics see `u + d(t)`). While braked the joints are locked, so it is 0.
    pub fn acceleration(&self, t: f64, u: &Joints) -> Joints {
        if self.braked {
            return [0.0; MAX_DOF];
        }
        let tau = self.total_torque(t, u);
        self.model.forward_dynamics(&self.q, &self.dq, &tau)
    }

    #[inline]
    fn total_torque(&self, t: f64, u: &Joints) -> Joints {
        let d = self.disturbance.at(t);
        let mut tau = [0.0; MAX_DOF];
        for i in 0..MAX_DOF {
            tau[i] = u[i] + d[i];
        }
        tau
    }

    /// Integrates from `t` to `t + dt` with `steps` equal RK4 steps (at least one), holding
    /// the actuator torque `u` as given (saturate it first). While braked, nothing moves.
    #[inline]
    pub fn advance(&mut self, t: f64, dt: f64, u: &Joints, steps: u32) {
        if self.braked {
            return;
        }
        let steps = steps.max(1);
        let h = dt / steps as f64;
        // The two mid-step stages share one time; caching d there saves a third of the
        // disturbance evaluations without changing any value.
        let mut cached: (f64, Joints) = (f64::NAN, [0.0; MAX_DOF]);
        let (model, disturbance) = (&self.model, &self.disturbance);
        for k in 0..steps {
            // Step start times from t and k, not by accumulation, so that rounding does not
            // drift over many substeps.
            let tk = t + k as f64 * h;
            rk4_step(tk, h, &mut self.q, &mut self.dq, |ts, q, dq, out| {
                if ts != cached.0 {
                    cached = (ts, disturbance.at(ts));
                }
                let mut tau = [0.0; MAX_DOF];
                for i in 0..MAX_DOF {
                    tau[i] = u[i] + cached.1[i];
                }
                *out = model.forward_dynamics(q, dq, &tau);
            });
        }
    }

    /// One control period from `t` under torque `u` with the scenario's substeps. The
    /// in-process reference and the lockstep plant both call exactly this.
    #[inline]
    pub fn step_period(&mut self, t: f64, u: &Joints) {
        self.advance(t, self.period, u, self.substeps);
    }

    /// RK4 steps for a partial period of length `dt` (real-time mode, where a period is
    /// split at the torque's arrival): `max(1, ceil(substeps * dt / period))`, so the step
    /// never exceeds the scenario's `period / substeps`. A relative slack of 1e-9 keeps a
    /// full period, whose ratio may round to just above an integer, at `substeps`.
    pub fn substeps_for(&self, dt: f64) -> u32 {
        let exact = self.substeps as f64 * dt * self.rate_hz;
        let steps = (exact * (1.0 - 1e-9)).ceil();
        // NaN, negative and zero all become 1; `as` saturates huge values.
        if steps >= 1.0 { steps as u32 } else { 1 }
    }

    /// Locks the joints: `dq := 0` and, until released, `advance` keeps `q` fixed.
    pub fn engage_brake(&mut self) {
        self.braked = true;
        self.dq = [0.0; MAX_DOF];
    }

    /// Unlocks the joints; they start from rest at the position where they were held.
    pub fn release_brake(&mut self) {
        self.braked = false;
    }

    pub fn braked(&self) -> bool {
        self.braked
    }

    /// Whether every joint's position and velocity is finite.
    pub fn is_finite(&self) -> bool {
        self.q.iter().chain(&self.dq).all(|x| x.is_finite())
    }
}
