//! One controller = reference + nominal model + law gains + one observer, stepped once per
//! sample; and the load-time [`warnings`] on its gains.

use crate::law::tracking_law;
use crate::nominal::Nominal;
use crate::observer::{Leso, Ndob, NoObserver, Observer, Smdob, SmdobImplicit, Sto};
use crate::trajectory::Reference;
use crate::{Joints, MAX_DOF};
use scenario::{LawGains, Scenario, Warning};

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

/// A scenario/name pair that does not give a controller.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ControllerError {
    #[error("unknown controller `{name}`; known controllers: {known}")]
    UnknownController { name: String, known: String },
    #[error("controller `{controller}` needs a [controller.{section}] section in the scenario")]
    MissingSection {
        controller: String,
        section: &'static str,
    },
}

pub struct Controller {
    name: String,
    reference: Reference,
    nominal: Nominal,
    law: LawGains,
    observer: Box<dyn Observer>,
    period: f64,
}

impl std::fmt::Debug for Controller {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Controller")
            .field("name", &self.name)
            .field("nominal", &self.nominal)
            .field("law", &self.law)
            .field("period", &self.period)
            .finish_non_exhaustive()
    }
}

impl Controller {
    pub const NAMES: &'static [&'static str] =
        &["pd", "smdob", "smdob-implicit", "leso", "sto", "ndob"];

    /// Unknown name -> error listing the known names; the selected observer's gain
    /// section missing -> error naming it, e.g. "controller `leso` needs a [controller.leso] section in the scenario".
    pub fn from_scenario(s: &Scenario, name: &str) -> Result<Controller, ControllerError> {
        let c = &s.controller;
        let dof = s.dof();
        let missing = |section| ControllerError::MissingSection {
            controller: name.to_string(),
            section,
        };
        let observer: Box<dyn Observer> = match name {
            "pd" => Box::new(NoObserver::new()),
            "smdob" => Box::new(Smdob::new(dof, c.smdob.ok_or_else(|| missing("smdob"))?)),
            "smdob-implicit" => Box::new(SmdobImplicit::new(
                dof,
                c.smdob.ok_or_else(|| missing("smdob"))?,
            )),
            "leso" => Box::new(Leso::new(dof, c.leso.ok_or_else(|| missing("leso"))?)),
            "sto" => Box::new(Sto::new(dof, c.sto.ok_or_else(|| missing("sto"))?)),
            "ndob" => Box::new(Ndob::new(dof, c.ndob.ok_or_else(|| missing("ndob"))?)),
            _ => {
                return Err(ControllerError::UnknownController {
                    name: name.to_string(),
                    known: Self::NAMES.join(", "),
                });
            }
        };
        Ok(Controller::with_observer(
            name,
            Reference::new(&c.reference),
            Nominal::from_config(&c.nominal),
            c.law,
            observer,
            s.period_s(),
        ))
    }

    /// Any observer, e.g. one not in [`Self::NAMES`]; `period` is the control period h (s).
    pub fn with_observer(
        name: impl Into<String>,
        reference: Reference,
        nominal: Nominal,
        law: LawGains,
        observer: Box<dyn Observer>,
        period: f64,
    ) -> Controller {
        Controller {
            name: name.into(),
            reference,
            nominal,
            law,
            observer,
            period,
        }
    }

    pub fn name(&self) -> &str {
        &self.name
    }

    pub fn dof(&self) -> usize {
        self.nominal.dof()
    }

    /// One sample at time t with measurement (q, dq): computes u_k with dhat_k, then advances
    /// the observer to k+1 with h = the scenario period. nominal_acc = f0(x_k) + B0(x_k) u_k.
    pub fn step(&mut self, t: f64, q: &Joints, dq: &Joints) -> ControlOutput {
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

    /// Bumpless restart: observer.reset(dq).
    pub fn reset_observer(&mut self, dq: &Joints) {
        self.observer.reset(dq);
    }
}

/// Gains that break a documented condition of the selected controller (printed at load,
/// not fatal). Unknown names and missing sections give none here ([`Controller::from_scenario`]
/// reports those). Each warning names its condition:
///
/// - `smdob`, `smdob-implicit` (Theorem 1): `k > 1`, `a1 > 1/2`, `l1 >= 1` (Eq. (29), first
///   part, with a perfect nominal input gain `xi1 = 0`), `l2 > 1` (the proof's Eqs. (38)-(40)
///   divide by `l2 - 1`), and the second part of Eq. (29), `l3 >= sup|N_d| + sup|N_d'| / l1`.
///   `N_d` (Eq. (21)) depends on the unknown model error; only its external-disturbance part
///   `B0(q_d(t)) (d' + l2 d)` can be computed, from the scenario's `plant.disturbance`
///   (the one place the controller crate reads the plant section, as a load-time sanity
///   check: the torque disturbance is mapped to acceleration with the *nominal* `B0` along
///   the reference). So the check is necessary, not sufficient: a warning means (29) fails
///   even for a perfect nominal model. For `smdob` (explicit Euler) also `h l1 < 2` and
///   `h l2 < 2` (eigenvalues `1 - h l1`, `1 - h l2` of the linear part).
/// - `leso`: explicit-Euler error eigenvalue `1 - w0 h` (double): `w0 h < 2` for stability,
///   `w0 h < 1` against sample-rate sign alternation.
/// - `sto`: `k2 > C = sup|dbar'|`, necessary for the sliding mode (the integral term must
///   out-run `dbar'`), with `C` the same disturbance-only lower estimate; and `k3 h < 2`.
///   Levant's (1998) sufficient condition `k1^2 >= 4 C (k2 + C)/(k2 - C)` is not checked:
///   it rejects his own recommended `k1 = 1.5 sqrt(C)`, `k2 = 1.1 C`, which work best at
///   1 kHz here (a larger `k1` only adds explicit-Euler chattering of the square-root term).
/// - `ndob`: explicit-Euler pole `1 - c h`: `c h < 2` for stability, `c h < 1` against
///   sample-rate sign alternation.
pub fn warnings(s: &Scenario, name: &str) -> Vec<Warning> {
    let mut out = Vec::new();
    let mut warn = |field: &str, condition: String| {
        out.push(Warning {
            field: field.to_string(),
            condition,
        })
    };
    let h = s.period_s();
    let c = &s.controller;
    match name {
        "smdob" | "smdob-implicit" => {
            let Some(g) = c.smdob else { return out };
            if c.law.k <= 1.0 {
                warn(
                    "controller.law.k",
                    format!("Theorem 1 asks k > 1, got {}", c.law.k),
                );
            }
            if c.law.a1 <= 0.5 {
                warn(
                    "controller.law.a1",
                    format!("Theorem 1 asks a1 > 1/2, got {}", c.law.a1),
                );
            }
            if g.l1 < 1.0 {
                warn(
                    "controller.smdob.l1",
                    format!("Eq. (29) asks l1 >= 1, got {}", g.l1),
                );
            }
            if g.l2 <= 1.0 {
                warn(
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
                warn(
                    "controller.smdob.l3",
                    format!(
                        "Eq. (29) asks l3 >= sup|N_d| + sup|dN_d/dt| / l1; the external disturbance alone \
                         (nominal B0 along the reference) needs {need:.3} on joint {}, got {}",
                        j + 1,
                        g.l3
                    ),
                );
            }
            if name == "smdob" {
                if g.l1 * h >= 2.0 {
                    warn(
                        "controller.smdob.l1",
                        format!(
                            "explicit Euler needs l1 h < 2 (eigenvalue 1 - l1 h), got {}",
                            g.l1 * h
                        ),
                    );
                }
                if g.l2 * h >= 2.0 {
                    warn(
                        "controller.smdob.l2",
                        format!(
                            "explicit Euler needs l2 h < 2 (eigenvalue 1 - l2 h), got {}",
                            g.l2 * h
                        ),
                    );
                }
            }
        }
        "leso" => {
            let Some(g) = c.leso else { return out };
            let x = g.w0 * h;
            if x >= 2.0 {
                warn(
                    "controller.leso.w0",
                    format!(
                        "explicit-Euler LESO is unstable unless w0 h < 2 (double eigenvalue 1 - w0 h), got {x}"
                    ),
                );
            } else if x >= 1.0 {
                warn(
                    "controller.leso.w0",
                    format!(
                        "explicit-Euler LESO alternates sign each sample unless w0 h < 1 (double eigenvalue 1 - w0 h), got {x}"
                    ),
                );
            }
        }
        "sto" => {
            let Some(g) = c.sto else { return out };
            let b = disturbance_bounds(s, 0.0);
            let (j, cc) = worst(|j| b.d_acc_dot[j], s.dof());
            if g.k2 <= cc {
                warn(
                    "controller.sto.k2",
                    format!(
                        "the super-twisting sliding mode needs k2 > C = sup|dbar'|; the external disturbance \
                         alone (nominal B0 along the reference) gives C = {cc:.3} on joint {}, got {}",
                        j + 1,
                        g.k2
                    ),
                );
            }
            if g.k3 * h >= 2.0 {
                warn(
                    "controller.sto.k3",
                    format!("explicit Euler needs k3 h < 2, got {}", g.k3 * h),
                );
            }
        }
        "ndob" => {
            let Some(g) = c.ndob else { return out };
            let x = g.c * h;
            if x >= 2.0 {
                warn(
                    "controller.ndob.c",
                    format!(
                        "explicit-Euler NDOB is unstable unless c h < 2 (pole 1 - c h), got {x}"
                    ),
                );
            } else if x >= 1.0 {
                warn(
                    "controller.ndob.c",
                    format!(
                        "explicit-Euler NDOB alternates sign each sample unless c h < 1 (pole 1 - c h), got {x}"
                    ),
                );
            }
        }
        _ => {}
    }
    out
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
mod tests {
    use super::*;
    use crate::testkit::*;

    #[test]
    fn from_scenario_unknown_name_lists_known_names() {
        let err = Controller::from_scenario(&paper_scenario(false), "lqr").unwrap_err();
        let text = err.to_string();
        assert!(text.contains("`lqr`"), "{text}");
        for name in Controller::NAMES {
            assert!(text.contains(name), "{text} lacks {name}");
        }
    }

    #[test]
    fn from_scenario_missing_section_is_named() {
        let mut s = paper_scenario(true);
        s.controller.leso = None;
        s.controller.smdob = None;
        let text = |name| Controller::from_scenario(&s, name).unwrap_err().to_string();
        assert_eq!(
            text("leso"),
            "controller `leso` needs a [controller.leso] section in the scenario"
        );
        assert_eq!(
            text("smdob-implicit"),
            "controller `smdob-implicit` needs a [controller.smdob] section in the scenario"
        );
        assert!(
            Controller::from_scenario(&s, "pd").is_ok(),
            "pd needs no observer section"
        );
    }

    #[test]
    fn from_scenario_builds_every_controller_for_both_paper_scenarios() {
        for two in [false, true] {
            let s = paper_scenario(two);
            for name in Controller::NAMES {
                let c = Controller::from_scenario(&s, name)
                    .unwrap_or_else(|e| panic!("{}: {e}", s.name));
                assert_eq!((c.name(), c.dof()), (*name, s.dof()));
            }
        }
    }

    /// The gains in the scenario files, on the scenarios' true plants (a test copy, not
    /// the plant crate), at 1 kHz with the torque held: every observer must cut the
    /// second-half RMS tracking error of `pd` by at least 10x. Measured (rms e1 per joint):
    /// one-link pd 0.25, smdob 1.1e-3, smdob-implicit 6.0e-4, leso 6.4e-3, sto 2.9e-4,
    /// ndob 3.5e-3; two-link pd (0.18, 0.62), smdob (1.2e-3, 2.5e-3), smdob-implicit
    /// (3.1e-4, 1.1e-3), leso (3.2e-3, 1.1e-2), sto (3.4e-4, 8.6e-4), ndob (1.7e-3, 6.1e-3).
    #[test]
    fn every_observer_cuts_pd_tracking_error_10x_on_the_paper_scenarios() {
        for two in [false, true] {
            let s = paper_scenario(two);
            let half = s.run.duration_s / 2.0;
            let rms_e1 = |name: &str| {
                let mut c = Controller::from_scenario(&s, name).unwrap();
                let mut p = TruePlant::from_scenario(&s);
                let samples = run(
                    &mut c,
                    &mut p,
                    s.period_s(),
                    s.run.duration_s,
                    s.plant.substeps.max(4),
                );
                (0..s.dof())
                    .map(|j| rms(&samples, half, |x| x.e1[j]))
                    .collect::<Vec<_>>()
            };
            let pd = rms_e1("pd");
            assert!(
                pd.iter().all(|&e| e > 0.1),
                "{}: pd should fail to track (paper Figs. 2/4): {pd:?}",
                s.name
            );
            for name in &Controller::NAMES[1..] {
                let e = rms_e1(name);
                for j in 0..s.dof() {
                    assert!(
                        e[j] * 10.0 < pd[j],
                        "{} {name} joint {j}: rms e1 {} vs pd {}",
                        s.name,
                        e[j],
                        pd[j]
                    );
                }
            }
        }
    }

    #[test]
    fn step_reports_nominal_acc_and_the_estimate_it_used() {
        let s = paper_scenario(true);
        let mut c = Controller::from_scenario(&s, "smdob").unwrap();
        let nominal = Nominal::from_config(&s.controller.nominal);
        let (mut q, mut dq) = (joints(&[0.1, 0.2]), joints(&[0.3, -0.1]));
        let mut previous_estimate = [0.0; MAX_DOF];
        for k in 0..5 {
            let out = c.step(k as f64 * 1e-3, &q, &dq);
            let (f0, b0u) = (nominal.f0(&q, &dq), nominal.b0_mul(&q, &out.u));
            for j in 0..2 {
                assert!((out.nominal_acc[j] - f0[j] - b0u[j]).abs() < 1e-12);
            }
            assert_eq!(out.dhat, previous_estimate);
            previous_estimate = *c.observer.estimate();
            q[0] += 1e-3;
            dq[1] += 2e-3;
        }
        assert!(previous_estimate != [0.0; MAX_DOF]);
    }

    #[test]
    fn reset_observer_restarts_every_observer_bumplessly() {
        let s = paper_scenario(true);
        let dq = joints(&[0.25, -0.5]);
        for name in Controller::NAMES {
            let mut c = Controller::from_scenario(&s, name).unwrap();
            let mut p = TruePlant::from_scenario(&s);
            run(&mut c, &mut p, s.period_s(), 1.0, 1);
            c.reset_observer(&dq);
            let out = c.step(1.0, &joints(&[0.2, 0.4]), &dq);
            assert_eq!(out.dhat, [0.0; MAX_DOF], "{name}");
            let expected_xhat = if matches!(*name, "pd" | "ndob") {
                [0.0; MAX_DOF]
            } else {
                dq
            };
            assert_eq!(out.xhat, expected_xhat, "{name}");
        }
    }

    #[test]
    fn step_does_not_allocate() {
        for two in [false, true] {
            let s = paper_scenario(two);
            for name in Controller::NAMES {
                let mut c = Controller::from_scenario(&s, name).unwrap();
                let (q, dq) = (joints(&[0.1, 0.2]), joints(&[0.3, -0.1]));
                c.step(0.0, &q, &dq);
                let before = allocations();
                for k in 1..1000 {
                    std::hint::black_box(c.step(k as f64 * 1e-3, &q, &dq));
                }
                c.reset_observer(&dq);
                assert_eq!(allocations() - before, 0, "{name} allocated");
            }
        }
        // The counter works: a Vec allocates.
        let before = allocations();
        std::hint::black_box(vec![1u8; 16]);
        assert!(allocations() > before);
    }

    #[test]
    fn warnings_none_for_the_paper_scenarios() {
        for two in [false, true] {
            let s = paper_scenario(two);
            for name in Controller::NAMES {
                let w = warnings(&s, name);
                assert!(w.is_empty(), "{} {name}: {w:?}", s.name);
            }
        }
    }

    fn fields(w: &[Warning]) -> Vec<&str> {
        w.iter().map(|w| w.field.as_str()).collect()
    }

    #[test]
    fn warnings_flag_smdob_theorem_1_conditions() {
        let mut s = paper_scenario(false);
        s.controller.smdob = Some(scenario::SmdobGains {
            l1: 0.5,
            l2: 0.8,
            l3: 8.0,
        });
        s.controller.law = LawGains { a1: 0.4, k: 0.9 };
        let w = warnings(&s, "smdob");
        assert_eq!(
            fields(&w),
            [
                "controller.law.k",
                "controller.law.a1",
                "controller.smdob.l1",
                "controller.smdob.l2"
            ]
        );
        assert!(w[2].condition.contains("l1 >= 1"), "{}", w[2]);
        assert_eq!(fields(&warnings(&s, "smdob-implicit")), fields(&w));
        // The same gains are no concern of the PD law.
        assert!(warnings(&s, "pd").is_empty());
    }

    /// Two-link: the disturbance alone needs l3 >= sup|M^-1(q_d) (d' + l2 d)| + ... ~ 2.
    #[test]
    fn warnings_flag_l3_below_the_disturbance_bound_of_eq_29() {
        let mut s = paper_scenario(true);
        s.controller.smdob = Some(scenario::SmdobGains {
            l1: 8.0,
            l2: 3.0,
            l3: 0.5,
        });
        let w = warnings(&s, "smdob");
        assert_eq!(fields(&w), ["controller.smdob.l3"]);
        assert!(w[0].condition.contains("Eq. (29)"), "{}", w[0]);
        // Without any disturbance, the bound is 0 and the same gain passes.
        for d in &mut s.plant.disturbance {
            *d = scenario::Signal {
                offset: 0.0,
                amplitude: 0.0,
                omega: 0.0,
                shape: scenario::Shape::Constant,
            };
        }
        assert!(warnings(&s, "smdob").is_empty());
    }

    #[test]
    fn warnings_flag_explicit_euler_bounds() {
        let mut s = paper_scenario(false);
        s.run.rate_hz = 20.0; // h = 0.05
        s.controller.smdob = Some(scenario::SmdobGains {
            l1: 50.0,
            l2: 3.0,
            l3: 8.0,
        });
        s.controller.leso = Some(scenario::LesoGains { w0: 30.0 }); // w0 h = 1.5
        s.controller.ndob = Some(scenario::NdobGains { c: 50.0 }); // c h = 2.5
        let w = warnings(&s, "smdob");
        assert_eq!(fields(&w), ["controller.smdob.l1"]);
        assert!(w[0].condition.contains("l1 h < 2"), "{}", w[0]);
        assert!(
            warnings(&s, "smdob-implicit").is_empty(),
            "implicit: no step-size bound"
        );
        let w = warnings(&s, "leso");
        assert_eq!(fields(&w), ["controller.leso.w0"]);
        assert!(w[0].condition.contains("w0 h < 1"), "{}", w[0]);
        s.controller.leso = Some(scenario::LesoGains { w0: 50.0 });
        assert!(
            warnings(&s, "leso")[0]
                .condition
                .contains("unstable unless w0 h < 2")
        );
        let w = warnings(&s, "ndob");
        assert!(w[0].condition.contains("c h < 2"), "{}", w[0]);
    }

    #[test]
    fn warnings_flag_sto_k2_below_the_disturbance_rate() {
        let mut s = paper_scenario(true);
        s.controller.sto = Some(scenario::StoGains {
            k1: 3.4,
            k2: 0.05,
            k3: 0.0,
        });
        let w = warnings(&s, "sto");
        assert_eq!(fields(&w), ["controller.sto.k2"]);
        assert!(w[0].condition.contains("k2 > C"), "{}", w[0]);
        s.controller.sto = Some(scenario::StoGains {
            k1: 3.4,
            k2: 5.5,
            k3: 2500.0,
        });
        assert_eq!(fields(&warnings(&s, "sto")), ["controller.sto.k3"]);
    }

    #[test]
    fn warnings_ignore_unknown_names_and_missing_sections() {
        let mut s = paper_scenario(false);
        s.controller.leso = None;
        assert!(warnings(&s, "leso").is_empty());
        assert!(warnings(&s, "lqr").is_empty());
    }
}
