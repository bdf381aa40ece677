//! The scenario schema. Field names are the TOML keys; see `scenarios/*.toml` for examples
//! and README "Scenario files" for the reference.

pub use crate::controller_config::ControllerConfig;
pub use dynamics::{OneLinkParams, PendulumParams, TwoLinkParams};
use serde::{Deserialize, Serialize};
use std::path::PathBuf;
use std::sync::Arc;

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
    /// Actuator limit per joint (N m); commanded torques beyond it are saturated. May be
    /// omitted for a `urdf` model: the URDF's effort limits are then used (and written
    /// here when the scenario is loaded).
    #[serde(default)]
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
    /// Any serial chain from a URDF file:
    /// `M(q) qdd + h(q, dq) + friction(dq) = u + d`.
    Urdf(UrdfConfig),
}

impl ModelConfig {
    /// Degrees of freedom (0 for a `urdf` model not loaded yet).
    pub fn dof(&self) -> usize {
        match self {
            ModelConfig::OneLink(_) => 1,
            ModelConfig::TwoLink(_) => 2,
            ModelConfig::Urdf(u) => u.dof(),
        }
    }
}

/// A rigid-body model from a URDF file (see README "Any robot from its URDF"), with
/// optional per-joint scale factors on the moved bodies and joints, so that a nominal
/// model can be the same file with wrong masses.
///
/// After [`crate::Scenario::load`] (or `from_toml_str`), `path` is absolute and the file is
/// parsed (kept with the config; serialising the config writes only the fields, so a
/// written copy of the scenario loads the same file again).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct UrdfConfig {
    /// The URDF file; a relative path is resolved against the scenario file's directory.
    pub path: PathBuf,
    /// Gravity acceleration in the URDF root link's frame (m/s^2).
    #[serde(default = "standard_gravity")]
    pub gravity: [f64; 3],
    /// Factor on each moved body's mass (its centre of mass and its rotational inertia
    /// about it unchanged): one number for every body, or one per joint.
    #[serde(default)]
    pub mass_scale: Scale,
    /// Factor on each moved body's rotational inertia about its centre of mass.
    #[serde(default)]
    pub inertia_scale: Scale,
    /// Factor on each joint's URDF `<dynamics damping>` (viscous friction).
    #[serde(default)]
    pub damping_scale: Scale,
    /// Factor on each joint's URDF `<dynamics friction>` (Coulomb friction).
    #[serde(default)]
    pub friction_scale: Scale,
    /// Coulomb friction acts as `friction tanh(dq / friction_velocity)` (rad/s or m/s).
    #[serde(default = "default_friction_velocity")]
    pub friction_velocity: f64,
    /// The parsed file (set when the scenario is loaded).
    #[serde(skip)]
    pub(crate) loaded: Option<Arc<LoadedUrdf>>,
}

/// A parsed URDF and the path it was read from.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct LoadedUrdf {
    pub(crate) path: PathBuf,
    pub(crate) loaded: dynamics::Loaded,
}

fn standard_gravity() -> [f64; 3] {
    dynamics::STANDARD_GRAVITY
}

fn default_friction_velocity() -> f64 {
    dynamics::DEFAULT_FRICTION_VELOCITY
}

impl UrdfConfig {
    /// A config for `path` with no scaling and standard gravity (not loaded yet).
    pub fn new(path: impl Into<PathBuf>) -> UrdfConfig {
        UrdfConfig {
            path: path.into(),
            gravity: standard_gravity(),
            mass_scale: Scale::default(),
            inertia_scale: Scale::default(),
            damping_scale: Scale::default(),
            friction_scale: Scale::default(),
            friction_velocity: default_friction_velocity(),
            loaded: None,
        }
    }

    /// Whether the file named by `path` has been parsed.
    pub fn is_loaded(&self) -> bool {
        self.loaded.as_ref().is_some_and(|l| l.path == self.path)
    }

    /// Moving joints of the URDF (0 before loading).
    pub fn dof(&self) -> usize {
        match &self.loaded {
            Some(l) if l.path == self.path => l.loaded.robot.dof(),
            _ => 0,
        }
    }

    /// The URDF's chain as parsed, before scaling and gravity.
    pub fn parsed(&self) -> Option<&dynamics::Robot> {
        self.loaded
            .as_ref()
            .filter(|l| l.path == self.path)
            .map(|l| &l.loaded.robot)
    }

    /// What looked suspicious in the file.
    pub fn urdf_warnings(&self) -> &[dynamics::UrdfWarning] {
        match &self.loaded {
            Some(l) if l.path == self.path => &l.loaded.warnings,
            _ => &[],
        }
    }

    /// The model this config describes: the parsed chain with this config's gravity,
    /// friction velocity and scale factors applied.
    ///
    /// # Panics
    /// If the file is not loaded or a scale does not fit the chain, which
    /// [`crate::Scenario::validate`] rejects: call it on validated scenarios only.
    pub fn robot(&self) -> dynamics::Robot {
        let parsed = self
            .parsed()
            .expect("URDF model used before Scenario::load/validate");
        let dof = parsed.dof();
        let expand = |s: &Scale| {
            s.per_joint(dof)
                .expect("scale validated against the URDF's joints")
        };
        let scales = dynamics::Scales {
            mass: expand(&self.mass_scale),
            inertia: expand(&self.inertia_scale),
            damping: expand(&self.damping_scale),
            friction: expand(&self.friction_scale),
        };
        let mut robot = parsed.scaled(&scales);
        robot.set_gravity(self.gravity);
        robot.set_friction_velocity(self.friction_velocity);
        robot
    }
}

/// A scale factor: one number for every joint, or one per joint.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(untagged)]
pub enum Scale {
    All(f64),
    PerJoint(Vec<f64>),
}

impl Default for Scale {
    fn default() -> Self {
        Scale::All(1.0)
    }
}

impl Scale {
    /// The factor of each of `dof` joints (1.0 beyond), or why it does not fit.
    pub fn per_joint(&self, dof: usize) -> Result<[f64; crate::MAX_DOF], String> {
        let mut out = [1.0; crate::MAX_DOF];
        match self {
            Scale::All(s) => out[..dof].fill(*s),
            Scale::PerJoint(v) if v.len() == dof => out[..dof].copy_from_slice(v),
            Scale::PerJoint(v) => {
                return Err(format!(
                    "needs one number, or one entry per joint ({dof}), got {}",
                    v.len()
                ));
            }
        }
        Ok(out)
    }

    /// Every factor given.
    pub fn values(&self) -> &[f64] {
        match self {
            Scale::All(s) => std::slice::from_ref(s),
            Scale::PerJoint(v) => v,
        }
    }
}

impl<'de> Deserialize<'de> for Scale {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Scale, D::Error> {
        struct V;
        impl<'de> serde::de::Visitor<'de> for V {
            type Value = Scale;
            fn expecting(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                f.write_str("a number or an array of numbers (one per joint)")
            }
            fn visit_f64<E>(self, v: f64) -> Result<Scale, E> {
                Ok(Scale::All(v))
            }
            fn visit_i64<E>(self, v: i64) -> Result<Scale, E> {
                Ok(Scale::All(v as f64))
            }
            fn visit_u64<E>(self, v: u64) -> Result<Scale, E> {
                Ok(Scale::All(v as f64))
            }
            fn visit_seq<A: serde::de::SeqAccess<'de>>(
                self,
                mut seq: A,
            ) -> Result<Scale, A::Error> {
                let mut v = Vec::new();
                while let Some(x) = seq.next_element::<f64>()? {
                    v.push(x);
                }
                Ok(Scale::PerJoint(v))
            }
        }
        d.deserialize_any(V)
    }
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

/// The plant's reaction to a late, stale or invalid torque (docs/ARCHITECTURE.md, section 7).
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

/// The nominal model `qdd = f0(q, dq) + B0(q) u`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum NominalConfig {
    /// `f0 = -gravity_accel sin q - damping dq`, `B0 = 1 / g0` (the paper's `g0` is the
    /// nominal inverse input gain, so the law is `u = g0 (...)`).
    Pendulum(PendulumParams),
    /// Rigid-body two-link model: `f0 = M^-1 (-C dq - G - D dq)`, `B0 = M^-1`.
    TwoLink(TwoLinkParams),
    /// Any serial chain from a URDF (possibly another file than the plant's, or the same
    /// with scale factors): `f0 = -M^-1 (h + friction)`, `B0 = M^-1`.
    Urdf(UrdfConfig),
}

/// Tracking law Eq. (8): `e2 = de1 + a1 e1`, `u = B0^-1 (k e2 - f0 + v - dhat)`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LawGains {
    pub a1: f64,
    pub k: f64,
}
