//! `hil model`: a URDF's rigid-body model at one state, as JSON, so a user can check
//! their file and compare it with another dynamics library:
//!
//! ```text
//! hil model robots/panda.urdf --q 0,-0.785,0,-2.356,0,1.571,0.785 --dq 0.1,0,0,0,0,0,0 [--u ...]
//! ```
//!
//! prints the chain (joints, limits, friction), `M(q)`, `h(q, dq) = C dq + g` (rigid
//! bodies only, like Pinocchio's `nonLinearEffects`), the gravity torques `g(q)`, the
//! joint friction torques and the forward dynamics
//! `qdd = M^-1 (u - h - friction)`, and the URDF's warnings. `--bench` times the plant
//! and controller steps of scenarios instead (`plant::model::bench`,
//! `controller::bench`, `dynamics::bench` and the in-process runner).

use anyhow::{Context, Result, bail};
use clap::Args;
use dynamics::cost::Timing;
use dynamics::{JointKind, MAX_DOF};
use std::path::PathBuf;

#[derive(Debug, Args)]
pub struct ModelCommand {
    /// The URDF file (not needed with --bench).
    pub urdf: Option<PathBuf>,
    /// Joint positions (rad, or m for prismatic joints), comma-separated, one per moving
    /// joint from the base outwards; zeros if omitted.
    #[arg(long, allow_hyphen_values = true)]
    pub q: Option<String>,
    /// Joint velocities, comma-separated; zeros if omitted.
    #[arg(long, allow_hyphen_values = true)]
    pub dq: Option<String>,
    /// Applied joint torques for the forward dynamics, comma-separated; zeros if omitted.
    #[arg(long, allow_hyphen_values = true)]
    pub u: Option<String>,
    /// Gravity in the URDF root link's frame (m/s^2), comma-separated x,y,z.
    #[arg(long, allow_hyphen_values = true, default_value = "0,0,-9.81")]
    pub gravity: String,
    /// Velocity scale of the Coulomb friction's smoothing, `tanh(dq / v)`.
    #[arg(long, default_value_t = dynamics::DEFAULT_FRICTION_VELOCITY)]
    pub friction_velocity: f64,
    /// Time the plant period, the controller step and the in-process loop of scenarios
    /// instead (JSON on stdout).
    #[arg(long)]
    pub bench: bool,
    /// Scenarios for --bench (repeatable).
    #[arg(long = "scenario", default_values = ["scenarios/two_link.toml", "scenarios/two_link_urdf.toml", "scenarios/panda.toml"])]
    pub scenarios: Vec<PathBuf>,
    /// Controller for --bench.
    #[arg(long, default_value = "smdob")]
    pub controller: String,
}

/// `a,b,c` -> numbers; `what` names the option in errors.
fn numbers(what: &str, text: &str) -> Result<Vec<f64>> {
    text.split(',')
        .map(|s| s.trim())
        .filter(|s| !s.is_empty())
        .map(|s| {
            let v: f64 = s
                .parse()
                .map_err(|_| anyhow::anyhow!("{what}: `{s}` is not a number"))?;
            if !v.is_finite() {
                bail!("{what}: `{s}` is not finite");
            }
            Ok(v)
        })
        .collect()
}

/// One vector per joint: the option's values (exactly `dof` of them) or zeros.
fn joint_vector(what: &str, text: Option<&str>, dof: usize, robot: &str) -> Result<[f64; MAX_DOF]> {
    let mut out = [0.0; MAX_DOF];
    if let Some(text) = text {
        let v = numbers(what, text)?;
        if v.len() != dof {
            bail!(
                "{what}: needs {dof} values (one per moving joint of `{robot}`), got {}",
                v.len()
            );
        }
        out[..dof].copy_from_slice(&v);
    }
    Ok(out)
}

/// `inf` is not JSON: limits the URDF does not give are `null`.
fn limit(v: f64) -> serde_json::Value {
    if v.is_finite() {
        serde_json::json!(v)
    } else {
        serde_json::Value::Null
    }
}

impl ModelCommand {
    pub fn execute(self) -> Result<()> {
        if self.bench {
            return self.bench();
        }
        let Some(path) = &self.urdf else {
            bail!("a URDF file is needed (hil model FILE.urdf --q ... --dq ...), or --bench");
        };
        let loaded = dynamics::urdf::load_file(path)
            .map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
        let mut robot = loaded.robot;
        let g = numbers("--gravity", &self.gravity)?;
        let [gx, gy, gz] = g[..] else {
            bail!("--gravity: needs 3 values (x,y,z), got {}", g.len());
        };
        robot.set_gravity([gx, gy, gz]);
        if !(self.friction_velocity.is_finite() && self.friction_velocity > 0.0) {
            bail!("--friction-velocity: must be a positive number");
        }
        robot.set_friction_velocity(self.friction_velocity);
        let n = robot.dof();
        let name = robot.name().to_string();
        let q = joint_vector("--q", self.q.as_deref(), n, &name)?;
        let dq = joint_vector("--dq", self.dq.as_deref(), n, &name)?;
        let u = joint_vector("--u", self.u.as_deref(), n, &name)?;

        let m = robot.mass_matrix(&q);
        let h = robot.bias(&q, &dq);
        let gravity = robot.gravity_torques(&q);
        let friction = robot.joint_friction(&dq);
        let qdd = robot.forward_dynamics(&q, &dq, &u);
        let v = |x: &[f64; MAX_DOF]| x[..n].to_vec();
        let joints: Vec<serde_json::Value> = robot
            .joints()
            .iter()
            .zip(robot.joint_names())
            .zip(robot.link_names())
            .map(|((j, jn), ln)| {
                serde_json::json!({
                    "name": jn,
                    "moves": ln,
                    "kind": match j.kind {
                        JointKind::Revolute => "revolute",
                        JointKind::Continuous => "continuous",
                        JointKind::Prismatic => "prismatic",
                    },
                    "axis": [j.axis.x, j.axis.y, j.axis.z],
                    "mass": j.body.mass,
                    "lower": limit(j.limits.lower),
                    "upper": limit(j.limits.upper),
                    "velocity_limit": limit(j.limits.velocity),
                    "effort_limit": limit(j.limits.effort),
                    "damping": j.damping,
                    "friction": j.friction,
                })
            })
            .collect();
        let report = serde_json::json!({
            "robot": name,
            "file": path.display().to_string(),
            "dof": n,
            "joints": joints,
            "gravity_vector": [gx, gy, gz],
            "friction_velocity": self.friction_velocity,
            "q": v(&q),
            "dq": v(&dq),
            "u": v(&u),
            "M": (0..n).map(|i| (0..n).map(|j| m[(i, j)]).collect::<Vec<f64>>()).collect::<Vec<_>>(),
            "h": v(&h),
            "gravity": v(&gravity),
            "friction": v(&friction),
            "qdd": v(&qdd),
            "warnings": loaded.warnings.iter().map(|w| w.to_string()).collect::<Vec<_>>(),
        });
        println!("{}", serde_json::to_string_pretty(&report)?);
        Ok(())
    }

    fn bench(&self) -> Result<()> {
        let mut out = Vec::new();
        for path in &self.scenarios {
            let s = scenario::Scenario::load(path).context("loading a --bench scenario")?;
            out.push(bench_scenario(&s, &self.controller)?);
        }
        println!(
            "{}",
            serde_json::to_string_pretty(&ModelBench { scenarios: out })?
        );
        Ok(())
    }
}

/// Steps timed per scenario (median and p99 of this many calls).
const SAMPLES: usize = 20_000;

/// What `hil model --bench` measured (a benchmark, not a test).
#[derive(Debug, Clone, serde::Serialize)]
pub struct ModelBench {
    pub scenarios: Vec<ScenarioTimes>,
}

/// One scenario's numbers; library functions measure each (see their documentation).
#[derive(Debug, Clone, serde::Serialize)]
pub struct ScenarioTimes {
    pub scenario: String,
    pub dof: usize,
    pub rate_hz: f64,
    pub substeps: u32,
    pub controller: String,
    /// `plant::model::cost::plant_period`: one control period of the plant.
    pub plant_period: Timing,
    /// `controller::cost::controller_step`: one controller sample.
    pub controller_step: Timing,
    /// The in-process runner (`runner::inprocess::run`) over the whole scenario.
    pub in_process_cycles_per_s: f64,
    /// `1e9 / (plant median + controller median)`: the fastest rate at which both steps
    /// fit one period, without IPC or waiting (Hz).
    pub compute_bound_rate_hz: f64,
    /// For URDF plants, `dynamics::cost::measure` on the plant's chain.
    pub algorithms: Option<dynamics::cost::AlgorithmTimes>,
}

fn bench_scenario(s: &scenario::Scenario, name: &str) -> Result<ScenarioTimes> {
    let plant_period = plant::model::cost::plant_period(s, SAMPLES);
    let controller_step = controller::cost::controller_step(s, name, SAMPLES)?;
    let run = runner::inprocess::run(s, name, monitor::RecordsKept::ForFigures)?;
    let algorithms = match &s.plant.model {
        scenario::ModelConfig::Urdf(u) => Some(dynamics::cost::measure(&u.robot(), SAMPLES)),
        _ => None,
    };
    Ok(ScenarioTimes {
        scenario: s.name.clone(),
        dof: s.dof(),
        rate_hz: s.run.rate_hz,
        substeps: s.plant.substeps,
        controller: name.to_string(),
        compute_bound_rate_hz: 1e9 / (plant_period.median_ns + controller_step.median_ns),
        plant_period,
        controller_step,
        in_process_cycles_per_s: run.cycles as f64 / run.loop_seconds,
        algorithms,
    })
}
