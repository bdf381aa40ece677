//! Load-time checks of a controller's gains against the documented conditions of its
//! law and observer: printed as warnings naming the field and the condition, never fatal.
//! Each controller's check is one function here, named in its [`crate::registry`] entry.
//!
//! - `smdob`, `smdob-implicit` (Theorem 1): `k > 1`, `a1 > 1/2`, `l1 >= 1` (Eq. (29), first
//!   part, with a perfect nominal input gain `xi1 = 0`), `l2 > 1` (the proof's Eqs. (38)-(40)
//!   divide by `l2 - 1`), and the second part of Eq. (29), `l3 >= sup|N_d| + sup|N_d'| / l1`.
//!   `N_d` (Eq. (21)) depends on the unknown model error; only its external-disturbance part
//!   `B0(q_d(t)) (d' + l2 d)` can be computed, from the scenario's `plant.disturbance`
//!   (the one place the controller crate reads the plant section, as a load-time sanity
//!   check: the torque disturbance is mapped to acceleration with the *nominal* `B0` along
//!   the reference). So the check is necessary, not sufficient: a warning means (29) fails
//!   even for a perfect nominal model. For `smdob` (explicit Euler) also `h l1 < 2` and
//!   `h l2 < 2` (eigenvalues `1 - h l1`, `1 - h l2` of the linear part).
//! - `leso`: explicit-Euler error eigenvalue `1 - w0 h` (double): `w0 h < 2` for stability,
//!   `w0 h < 1` against sample-rate sign alternation.
//! - `sto`: `k2 > C = sup|dbar'|`, necessary for the sliding mode (the integral term must
//!   out-run `dbar'`), with `C` the same disturbance-only lower estimate; and `k3 h < 2`.
//!   Levant's (1998) sufficient condition `k1^2 >= 4 C (k2 + C)/(k2 - C)` is not checked:
//!   it rejects his own recommended `k1 = 1.5 sqrt(C)`, `k2 = 1.1 C`, which work best at
//!   1 kHz here (a larger `k1` only adds explicit-Euler chattering of the square-root term).
//! - `ndob`: explicit-Euler pole `1 - c h`: `c h < 2` for stability, `c h < 1` against
//!   sample-rate sign alternation.
//!
//! A missing gain section gives no warning here: building the controller reports it.

use crate::gains::parsed;
use crate::nominal::Nominal;
use crate::observer::{LesoGains, NdobGains, SmdobGains, StoGains};
use crate::trajectory::Reference;
use crate::{Joints, MAX_DOF};
use scenario::{Scenario, Warning};

/// Collects warnings, each naming its field.
struct Warnings(Vec<Warning>);

impl Warnings {
    fn warn(&mut self, field: &str, condition: String) {
        self.0.push(Warning {
            field: field.to_string(),
            condition,
        });
    }
}

/// The law alone (`pd`): no condition beyond the scenario's own validation.
pub fn none(_: &Scenario) -> Vec<Warning> {
    Vec::new()
}

/// Theorem 1 for the SMDOB, whatever its discretisation.
fn theorem_1(s: &Scenario, w: &mut Warnings) {
    let c = &s.controller;
    let Some(g) = parsed::<SmdobGains>(s, "smdob") else {
        return;
    };
    if c.law.k <= 1.0 {
        w.warn(
            "controller.law.k",
            format!("Theorem 1 asks k > 1, got {}", c.law.k),
        );
    }
    if c.law.a1 <= 0.5 {
        w.warn(
            "controller.law.a1",
            format!("Theorem 1 asks a1 > 1/2, got {}", c.law.a1),
        );
    }
    if g.l1 < 1.0 {
        w.warn(
            "controller.smdob.l1",
            format!("Eq. (29) asks l1 >= 1, got {}", g.l1),
        );
    }
    if g.l2 <= 1.0 {
        w.warn(
            "controller.smdob.l2",
            format!(
                "Theorem 1's proof (Eqs. (38)-(40)) asks l2 > 1, got {}",
                g.l2
            ),
        );
    }
    let b = disturbance_bounds(s, g.l2);
    let (j, need) = worst(|j| b.n[j] + b.n_dot[j] / g.l1, s.dof());
    if g.l3 < need {
        w.warn(
            "controller.smdob.l3",
            format!(
                "Eq. (29) asks l3 >= sup|N_d| + sup|dN_d/dt| / l1; the external disturbance alone \
                 (nominal B0 along the reference) needs {need:.3} on joint {}, got {}",
                j + 1,
                g.l3
            ),
        );
    }
}

/// `smdob`: Theorem 1, and the explicit-Euler step bounds.
pub fn smdob_explicit(s: &Scenario) -> Vec<Warning> {
    let mut w = Warnings(Vec::new());
    theorem_1(s, &mut w);
    if let Some(g) = parsed::<SmdobGains>(s, "smdob") {
        let h = s.period_s();
        for (field, gain, name) in [
            ("controller.smdob.l1", g.l1, "l1"),
            ("controller.smdob.l2", g.l2, "l2"),
        ] {
            if gain * h >= 2.0 {
                w.warn(
                    field,
                    format!(
                        "explicit Euler needs {name} h < 2 (eigenvalue 1 - {name} h), got {}",
                        gain * h
                    ),
                );
            }
        }
    }
    w.0
}

/// `smdob-implicit`: Theorem 1 (the implicit sign has no step-size bound).
pub fn smdob_implicit(s: &Scenario) -> Vec<Warning> {
    let mut w = Warnings(Vec::new());
    theorem_1(s, &mut w);
    w.0
}

/// An explicit-Euler pole `1 - x` of an observer whose gain times h is `x`.
/// `pole` names `x`, `why` says where the pole comes from.
fn euler_pole(w: &mut Warnings, field: &str, what: &str, (pole, why): (&str, &str), x: f64) {
    if x >= 2.0 {
        w.warn(
            field,
            format!("explicit-Euler {what} is unstable unless {pole} < 2 ({why}), got {x}"),
        );
    } else if x >= 1.0 {
        w.warn(
            field,
            format!(
                "explicit-Euler {what} alternates sign each sample unless {pole} < 1 ({why}), got {x}"
            ),
        );
    }
}

pub fn leso(s: &Scenario) -> Vec<Warning> {
    let x = parsed::<LesoGains>(s, "leso").map(|g| g.w0 * s.period_s());
    pole_warnings(
        x,
        "controller.leso.w0",
        "LESO",
        ("w0 h", "double eigenvalue 1 - w0 h"),
    )
}

pub fn ndob(s: &Scenario) -> Vec<Warning> {
    let x = parsed::<NdobGains>(s, "ndob").map(|g| g.c * s.period_s());
    pole_warnings(x, "controller.ndob.c", "NDOB", ("c h", "pole 1 - c h"))
}

/// The explicit-Euler pole check of an observer whose gain times h is `x`, if it is run.
fn pole_warnings(x: Option<f64>, field: &str, what: &str, pole: (&str, &str)) -> Vec<Warning> {
    let mut w = Warnings(Vec::new());
    if let Some(x) = x {
        euler_pole(&mut w, field, what, pole, x);
    }
    w.0
}

pub fn sto(s: &Scenario) -> Vec<Warning> {
    let mut w = Warnings(Vec::new());
    let Some(g) = parsed::<StoGains>(s, "sto") else {
        return w.0;
    };
    let b = disturbance_bounds(s, 0.0);
    let (j, cc) = worst(|j| b.d_acc_dot[j], s.dof());
    if g.k2 <= cc {
        w.warn(
            "controller.sto.k2",
            format!(
                "the super-twisting sliding mode needs k2 > C = sup|dbar'|; the external disturbance \
                 alone (nominal B0 along the reference) gives C = {cc:.3} on joint {}, got {}",
                j + 1,
                g.k2
            ),
        );
    }
    let h = s.period_s();
    if g.k3 * h >= 2.0 {
        w.warn(
            "controller.sto.k3",
            format!("explicit Euler needs k3 h < 2, got {}", g.k3 * h),
        );
    }
    w.0
}

/// Joint with the largest `f(j)` and that value.
fn worst(f: impl Fn(usize) -> f64, dof: usize) -> (usize, f64) {
    (0..dof)
        .map(|j| (j, f(j)))
        .fold((0, f64::NEG_INFINITY), |a, b| if b.1 > a.1 { b } else { a })
}

/// Per-joint suprema over the run of the disturbance-only parts of the bounds above.
struct DisturbanceBounds {
    /// `sup |n|`, `n(t) = B0(q_d) (d' + l2 d)`.
    n: Joints,
    /// `sup |dn/dt|`.
    n_dot: Joints,
    /// `sup |d/dt (B0(q_d) d)|`.
    d_acc_dot: Joints,
}

fn disturbance_bounds(s: &Scenario, l2: f64) -> DisturbanceBounds {
    let nominal = Nominal::from_config(&s.controller.nominal);
    let reference = Reference::new(&s.controller.reference);
    let dof = s.dof();
    // Acceleration-level disturbance terms along the reference at time t.
    let terms = |t: f64| {
        let (qd, _, _) = reference.at(t);
        let (mut d, mut w) = ([0.0; MAX_DOF], [0.0; MAX_DOF]);
        for (j, sig) in s.plant.disturbance.iter().enumerate().take(dof) {
            let [y, dy, _, _] = sig.derivatives(t);
            d[j] = y;
            w[j] = dy + l2 * y;
        }
        (nominal.b0_mul(&qd, &w), nominal.b0_mul(&qd, &d))
    };
    // Grid: every sample, or finer than 1/50 of the fastest disturbance/reference period,
    // at most 10^6 points.
    let duration = s.run.duration_s;
    let fastest = s
        .plant
        .disturbance
        .iter()
        .chain(&s.controller.reference)
        .map(|x| x.omega.abs())
        .fold(0.0, f64::max);
    let mut dt = s.period_s();
    if fastest > 0.0 {
        dt = dt.min(std::f64::consts::TAU / fastest / 50.0);
    }
    let n_points = ((duration / dt).ceil() as usize).clamp(1, 1_000_000);
    let dt = duration / n_points as f64;
    // Central differences: omega * eps < 1e-4 keeps the truncation error negligible.
    let eps = 1e-4 / (1.0 + fastest);
    let mut b = DisturbanceBounds {
        n: [0.0; MAX_DOF],
        n_dot: [0.0; MAX_DOF],
        d_acc_dot: [0.0; MAX_DOF],
    };
    for i in 0..=n_points {
        let t = i as f64 * dt;
        let (n, _) = terms(t);
        let (np, dp) = terms(t + eps);
        let (nm, dm) = terms(t - eps);
        for j in 0..dof {
            b.n[j] = b.n[j].max(n[j].abs());
            b.n_dot[j] = b.n_dot[j].max(((np[j] - nm[j]) / (2.0 * eps)).abs());
            b.d_acc_dot[j] = b.d_acc_dot[j].max(((dp[j] - dm[j]) / (2.0 * eps)).abs());
        }
    }
    b
}

#[cfg(test)]
mod tests;
