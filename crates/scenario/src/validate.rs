//! Value checks beyond what the schema's types enforce, and the one-line error type.

use crate::{
    MAX_CYCLES, MAX_DOF, MAX_RATE_HZ, MAX_SUBSTEPS, ModelConfig, NominalConfig, Scenario, Signal,
    UrdfConfig,
};
use std::path::Path;

/// A scenario that cannot be used. `Display` is one line naming the file and field.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ScenarioError {
    #[error("cannot read scenario {path}: {cause}")]
    Read { path: String, cause: String },
    #[error("{location}{message}")]
    Parse { location: String, message: String },
    #[error("{location}invalid field `{field}`: {reason}")]
    Invalid {
        location: String,
        field: String,
        reason: String,
    },
}

/// A scenario that runs but breaks a documented condition (printed at load, not fatal).
#[derive(Debug, Clone, PartialEq)]
pub struct Warning {
    pub field: String,
    pub condition: String,
}

impl std::fmt::Display for Warning {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "warning: `{}`: {}", self.field, self.condition)
    }
}

impl ScenarioError {
    pub(crate) fn parse(text: &str, e: &toml::de::Error) -> ScenarioError {
        let location = match e.span() {
            Some(span) => format!(
                "line {}: ",
                text[..span.start.min(text.len())].lines().count().max(1)
            ),
            None => String::new(),
        };
        // toml's message can span lines; the first line carries the cause.
        let message = e
            .message()
            .lines()
            .next()
            .unwrap_or("invalid TOML")
            .trim()
            .to_string();
        ScenarioError::Parse { location, message }
    }

    pub(crate) fn in_file(self, path: &Path) -> ScenarioError {
        let prefix = |location: String| format!("{}: {}", path.display(), location);
        match self {
            ScenarioError::Parse { location, message } => ScenarioError::Parse {
                location: prefix(location),
                message,
            },
            ScenarioError::Invalid {
                location,
                field,
                reason,
            } => ScenarioError::Invalid {
                location: prefix(location),
                field,
                reason,
            },
            read => read,
        }
    }
}

pub(crate) fn invalid(field: impl Into<String>, reason: impl Into<String>) -> ScenarioError {
    ScenarioError::Invalid {
        location: String::new(),
        field: field.into(),
        reason: reason.into(),
    }
}

fn positive(field: &str, value: f64) -> Result<(), ScenarioError> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(invalid(
            field,
            format!("must be a positive number, got {value}"),
        ))
    }
}

fn non_negative(field: &str, value: f64) -> Result<(), ScenarioError> {
    if value.is_finite() && value >= 0.0 {
        Ok(())
    } else {
        Err(invalid(
            field,
            format!("must be a finite number >= 0, got {value}"),
        ))
    }
}

fn finite(field: &str, value: f64) -> Result<(), ScenarioError> {
    if value.is_finite() {
        Ok(())
    } else {
        Err(invalid(field, format!("must be finite, got {value}")))
    }
}

fn per_joint<T>(field: &str, values: &[T], dof: usize) -> Result<(), ScenarioError> {
    if values.len() == dof {
        Ok(())
    } else {
        Err(invalid(
            field,
            format!("needs one entry per joint ({dof}), got {}", values.len()),
        ))
    }
}

fn signals(field: &str, values: &[Signal], dof: usize) -> Result<(), ScenarioError> {
    per_joint(field, values, dof)?;
    for (j, s) in values.iter().enumerate() {
        finite(&format!("{field}[{j}].offset"), s.offset)?;
        finite(&format!("{field}[{j}].amplitude"), s.amplitude)?;
        finite(&format!("{field}[{j}].omega"), s.omega)?;
    }
    Ok(())
}

impl Scenario {
    /// Checks every value; the first problem found is returned.
    pub fn validate(&self) -> Result<(), ScenarioError> {
        if self.name.trim().is_empty() {
            return Err(invalid("name", "must not be empty"));
        }
        positive("run.rate_hz", self.run.rate_hz)?;
        positive("run.duration_s", self.run.duration_s)?;
        if self.run.rate_hz > MAX_RATE_HZ {
            return Err(invalid(
                "run.rate_hz",
                format!(
                    "{} Hz is above the limit of {MAX_RATE_HZ} Hz",
                    self.run.rate_hz
                ),
            ));
        }
        if self.cycles() == 0 {
            return Err(invalid("run.duration_s", "shorter than one control period"));
        }
        if self.cycles() > MAX_CYCLES {
            return Err(invalid(
                "run.duration_s",
                format!(
                    "{} cycles at {} Hz is above the limit of {MAX_CYCLES} cycles",
                    self.cycles(),
                    self.run.rate_hz
                ),
            ));
        }
        let p = &self.plant;
        if let ModelConfig::Urdf(u) = &p.model {
            urdf("plant.model", u)?;
        }
        let dof = self.dof();
        debug_assert!(dof <= MAX_DOF);

        match &p.model {
            ModelConfig::Urdf(_) => {}
            ModelConfig::OneLink(m) => {
                positive("plant.model.inertia", m.inertia)?;
                non_negative("plant.model.mass", m.mass)?;
                non_negative("plant.model.length", m.length)?;
                non_negative("plant.model.gravity", m.gravity)?;
                non_negative("plant.model.damping", m.damping)?;
            }
            ModelConfig::TwoLink(m) => two_link("plant.model", m)?,
        }
        if p.substeps == 0 || p.substeps > MAX_SUBSTEPS {
            return Err(invalid(
                "plant.substeps",
                format!("must be 1 to {MAX_SUBSTEPS}, got {}", p.substeps),
            ));
        }
        per_joint("plant.torque_limit", &p.torque_limit, dof)?;
        for (j, &limit) in p.torque_limit.iter().enumerate() {
            positive(&format!("plant.torque_limit[{j}]"), limit)?;
        }
        per_joint("plant.initial_q", &p.initial_q, dof)?;
        per_joint("plant.initial_dq", &p.initial_dq, dof)?;
        for (j, (&q, &dq)) in p.initial_q.iter().zip(&p.initial_dq).enumerate() {
            finite(&format!("plant.initial_q[{j}]"), q)?;
            finite(&format!("plant.initial_dq[{j}]"), dq)?;
        }
        signals("plant.disturbance", &p.disturbance, dof)?;
        if p.safety.hold_misses == 0 {
            return Err(invalid("plant.safety.hold_misses", "must be at least 1"));
        }
        if p.safety.rearm_on_time == 0 {
            return Err(invalid("plant.safety.rearm_on_time", "must be at least 1"));
        }
        let fraction = p.safety.deadline_fraction;
        if !(fraction > 0.0 && fraction <= 1.0) {
            return Err(invalid(
                "plant.safety.deadline_fraction",
                format!("must be in (0, 1], got {fraction}"),
            ));
        }

        let c = &self.controller;
        match &c.nominal {
            NominalConfig::Pendulum(n) => {
                if dof != 1 {
                    return Err(invalid(
                        "controller.nominal.kind",
                        "`pendulum` needs a one-joint plant",
                    ));
                }
                finite("controller.nominal.gravity_accel", n.gravity_accel)?;
                non_negative("controller.nominal.damping", n.damping)?;
                positive("controller.nominal.g0", n.g0)?;
            }
            NominalConfig::TwoLink(m) => {
                if dof != 2 {
                    return Err(invalid(
                        "controller.nominal.kind",
                        "`two_link` needs a two-joint plant",
                    ));
                }
                two_link("controller.nominal", m)?;
            }
            NominalConfig::Urdf(u) => {
                let n = urdf("controller.nominal", u)?;
                if n != dof {
                    return Err(invalid(
                        "controller.nominal.path",
                        format!("the nominal URDF has {n} moving joints, the plant {dof}"),
                    ));
                }
            }
        }
        positive("controller.law.a1", c.law.a1)?;
        positive("controller.law.k", c.law.k)?;
        signals("controller.reference", &c.reference, dof)?;
        Ok(())
    }
}

/// Checks a URDF model's fields against its parsed file; returns its joint count.
fn urdf(prefix: &str, u: &UrdfConfig) -> Result<usize, ScenarioError> {
    let Some(parsed) = u.parsed() else {
        return Err(invalid(
            format!("{prefix}.path"),
            "the URDF is not loaded (scenarios come from Scenario::load or from_toml_str, \
             or call Scenario::resolve after editing a path)",
        ));
    };
    let dof = parsed.dof();
    for (i, &g) in u.gravity.iter().enumerate() {
        finite(&format!("{prefix}.gravity[{i}]"), g)?;
    }
    for (name, scale, strictly) in [
        ("mass_scale", &u.mass_scale, true),
        ("inertia_scale", &u.inertia_scale, false),
        ("damping_scale", &u.damping_scale, false),
        ("friction_scale", &u.friction_scale, false),
    ] {
        let field = format!("{prefix}.{name}");
        scale
            .per_joint(dof)
            .map_err(|reason| invalid(&field, reason))?;
        for &v in scale.values() {
            if strictly {
                positive(&field, v)?;
            } else {
                non_negative(&field, v)?;
            }
        }
    }
    positive(&format!("{prefix}.friction_velocity"), u.friction_velocity)?;
    let robot = u.robot();
    if let Some(j) = robot.singular_joint(&[0.0; MAX_DOF]) {
        return Err(invalid(
            format!("{prefix}.inertia_scale"),
            format!(
                "the scaled model's mass matrix is singular at q = 0 (joint `{}` moves no inertia)",
                robot.joint_names()[j]
            ),
        ));
    }
    Ok(dof)
}

fn two_link(prefix: &str, m: &crate::TwoLinkParams) -> Result<(), ScenarioError> {
    for (name, value) in [
        ("m1", m.m1),
        ("m2", m.m2),
        ("l1", m.l1),
        ("l2", m.l2),
        ("lc1", m.lc1),
        ("lc2", m.lc2),
    ] {
        positive(&format!("{prefix}.{name}"), value)?;
    }
    non_negative(&format!("{prefix}.gravity"), m.gravity)?;
    for (j, &d) in m.friction.iter().enumerate() {
        non_negative(&format!("{prefix}.friction[{j}]"), d)?;
    }
    Ok(())
}
