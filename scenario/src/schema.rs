//! The scenario schema. Field names are the TOML keys; see `scenarios/*.toml` for examples
//! and README "Scenario files" for the reference.

use serde::{Deserialize, Serialize};

/// One experiment: the robot, the controller's knowledge of it, and the run's timing.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    /// Short name used in summaries and figure titles, e.g. `two_link`.
    pub name: String,
    pub run: RunConfig,
    pub plant: PlantConfig,
    pub controller: ControllerConfig,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunConfig {
    /// Control rate in Hz (one state, one torque per cycle).
    pub rate_hz: f64,
    /// Simulated duration in seconds.
    pub duration_s: f64,
}

/// What only the plant knows: the true robot, its disturbance, its actuators.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlantConfig {
    pub model: ModelConfig,
    /// RK4 steps per control period.
    pub substeps: u32,
    /// Actuator limit per joint (N m); commanded torques beyond it are saturated.
    pub torque_limit: Vec<f64>,
    /// Initial joint angles (rad), one per joint.
    pub initial_q: Vec<f64>,
    /// Initial joint velocities (rad/s), one per joint.
    pub initial_dq: Vec<f64>,
    /// External disturbance torque d(t), one signal per joint.
    pub disturbance: Vec<Signal>,
    #[serde(default)]
    pub safety: SafetyConfig,
}

/// The true robot model.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum ModelConfig {
    /// Paper Eq. (44): `inertia qdd + 0.5 mass gravity length sin q + damping dq = u + d`.
    OneLink(OneLinkParams),
    /// Paper Eqs. (47)-(48): `M(q) qdd + C(q,dq) dq + G(q) + D dq = u + d`.
    TwoLink(TwoLinkParams),
}

impl ModelConfig {
    pub fn dof(&self) -> usize {
        match self {
            ModelConfig::OneLink(_) => 1,
            ModelConfig::TwoLink(_) => 2,
        }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OneLinkParams {
    /// Moment of inertia M (kg m^2).
    pub inertia: f64,
    /// Link mass m (kg).
    pub mass: f64,
    /// Link length l (m).
    pub length: f64,
    /// Gravity g (m/s^2).
    pub gravity: f64,
    /// Viscous friction coefficient (N m s/rad).
    pub damping: f64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TwoLinkParams {
    pub m1: f64,
    pub m2: f64,
    pub l1: f64,
    pub l2: f64,
    /// Distance from joint 1 to link 1's centre of mass.
    pub lc1: f64,
    /// Distance from joint 2 to link 2's centre of mass.
    pub lc2: f64,
    pub gravity: f64,
    /// Viscous friction diagonal D (N m s/rad), one per joint.
    pub friction: [f64; 2],
}

/// `offset + amplitude * shape(omega * t)`, used for references and disturbances.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Signal {
    #[serde(default)]
    pub offset: f64,
    #[serde(default)]
    pub amplitude: f64,
    /// Angular frequency (rad/s); ignored for `constant`.
    #[serde(default)]
    pub omega: f64,
    pub shape: Shape,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Shape {
    Cos,
    Sin,
    /// `offset + amplitude`, for all t.
    Constant,
}

impl Signal {
    /// Value and first three time derivatives at `t`: `[y, dy, ddy, dddy]`.
    pub fn derivatives(&self, t: f64) -> [f64; 4] {
        let (a, w) = (self.amplitude, self.omega);
        match self.shape {
            Shape::Constant => [self.offset + a, 0.0, 0.0, 0.0],
            Shape::Cos => {
                let (s, c) = (w * t).sin_cos();
                [
                    self.offset + a * c,
                    -a * w * s,
                    -a * w * w * c,
                    a * w * w * w * s,
                ]
            }
            Shape::Sin => {
                let (s, c) = (w * t).sin_cos();
                [
                    self.offset + a * s,
                    a * w * c,
                    -a * w * w * s,
                    -a * w * w * w * c,
                ]
            }
        }
    }

    /// Value at `t`.
    pub fn value(&self, t: f64) -> f64 {
        self.derivatives(t)[0]
    }
}

/// The plant's reaction to a late, stale or invalid torque (DESIGN.md section 4).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SafetyConfig {
    /// Consecutive missed deadlines during which the last accepted torque is held;
    /// one more and the brake engages (latched `safe_stop`).
    pub hold_misses: u32,
    /// On-time torques needed from an announced controller before a braked plant re-arms.
    pub rearm_on_time: u32,
    /// Cycle deadline as a fraction of the period after the tick (1.0 = the next tick).
    pub deadline_fraction: f64,
}

impl Default for SafetyConfig {
    fn default() -> Self {
        SafetyConfig {
            hold_misses: 10,
            rearm_on_time: 100,
            deadline_fraction: 1.0,
        }
    }
}

/// What the controller knows: nominal model, gains of the law and of each observer,
/// and the reference. Observer sections are optional; the one selected must be present.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ControllerConfig {
    pub nominal: NominalConfig,
    pub law: LawGains,
    /// Desired joint trajectory q_d(t), one signal per joint.
    pub reference: Vec<Signal>,
    #[serde(default)]
    pub smdob: Option<SmdobGains>,
    #[serde(default)]
    pub leso: Option<LesoGains>,
    #[serde(default)]
    pub sto: Option<StoGains>,
    #[serde(default)]
    pub ndob: Option<NdobGains>,
}

/// The nominal model `qdd = f0(q, dq) + B0(q) u`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum NominalConfig {
    /// `f0 = -gravity_accel sin q - damping dq`, `B0 = 1 / g0` (the paper's `g0` is the
    /// nominal inverse input gain, so the law is `u = g0 (...)`).
    Pendulum(PendulumNominal),
    /// Rigid-body two-link model: `f0 = M^-1 (-C dq - G - D dq)`, `B0 = M^-1`.
    TwoLink(TwoLinkParams),
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PendulumNominal {
    pub gravity_accel: f64,
    #[serde(default)]
    pub damping: f64,
    pub g0: f64,
}

/// Tracking law Eq. (8): `e2 = de1 + a1 e1`, `u = B0^-1 (k e2 - f0 + v - dhat)`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LawGains {
    pub a1: f64,
    pub k: f64,
}

/// SMDOB Eqs. (10)-(11) (paper's lambda_1..3); also used by `smdob-implicit`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SmdobGains {
    pub l1: f64,
    pub l2: f64,
    pub l3: f64,
}

/// Linear extended state observer, bandwidth-parameterised: `beta1 = 2 w0`, `beta2 = w0^2`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LesoGains {
    pub w0: f64,
}

/// Super-twisting observer gains: `k1 |xt|^(1/2) sgn(xt)` and `k2 sgn(xt)`, plus a linear
/// term `k3 xt` (0 for the classic form).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StoGains {
    pub k1: f64,
    pub k2: f64,
    #[serde(default)]
    pub k3: f64,
}

/// Nonlinear disturbance observer (Chen et al. 2000) with `L = c I`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NdobGains {
    pub c: f64,
}
