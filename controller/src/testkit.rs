//! Test-only support: a tiny true plant (RK4 with the torque held between samples), a
//! closed-loop runner and an allocation counter. Deliberately independent of the `plant`
//! crate: the true models are written as `qdd = f(q, dq) + B(q) (u + d_torque) + d_acc`.

use crate::nominal::Nominal;
use crate::{Controller, Joints, MAX_DOF};
use dynamics::{Pendulum, PendulumParams, TwoLink};
use scenario::{ModelConfig, Scenario, TwoLinkParams};

pub fn joints(v: &[f64]) -> Joints {
    let mut out = [0.0; MAX_DOF];
    out[..v.len()].copy_from_slice(v);
    out
}

/// Paper Sec. 4.2 arm without friction.
pub fn paper_two_link_params() -> TwoLinkParams {
    TwoLinkParams {
        m1: 8.0,
        m2: 6.0,
        l1: 0.4,
        l2: 0.4,
        lc1: 0.2,
        lc2: 0.2,
        gravity: 9.8,
        friction: [0.0, 0.0],
    }
}

/// Paper Sec. 4.2 reference: `qd = [0.2 + 0.2 sin 0.5t, 0.4 + 0.2 cos 0.5t]`.
pub fn paper_two_link_reference() -> [scenario::Signal; 2] {
    use scenario::{Shape, Signal};
    let signal = |offset, shape| Signal {
        offset,
        amplitude: 0.2,
        omega: 0.5,
        shape,
    };
    [signal(0.2, Shape::Sin), signal(0.4, Shape::Cos)]
}

pub const ONE_LINK_TOML: &str = include_str!("../../scenarios/one_link.toml");
pub const TWO_LINK_TOML: &str = include_str!("../../scenarios/two_link.toml");

pub fn paper_scenario(two_link: bool) -> Scenario {
    Scenario::from_toml_str(if two_link {
        TWO_LINK_TOML
    } else {
        ONE_LINK_TOML
    })
    .expect("paper scenario loads")
}

/// One classical RK4 step of `qdd = acc(t, q, dq)`.
pub fn rk4(
    q: &mut Joints,
    dq: &mut Joints,
    t: f64,
    h: f64,
    acc: impl Fn(f64, &Joints, &Joints) -> Joints,
) {
    let add = |x: &Joints, k: &Joints, s: f64| {
        let mut out = *x;
        for j in 0..MAX_DOF {
            out[j] += s * k[j];
        }
        out
    };
    let (k1q, k1v) = (*dq, acc(t, q, dq));
    let (q2, v2) = (add(q, &k1q, h / 2.0), add(dq, &k1v, h / 2.0));
    let (k2q, k2v) = (v2, acc(t + h / 2.0, &q2, &v2));
    let (q3, v3) = (add(q, &k2q, h / 2.0), add(dq, &k2v, h / 2.0));
    let (k3q, k3v) = (v3, acc(t + h / 2.0, &q3, &v3));
    let (q4, v4) = (add(q, &k3q, h), add(dq, &k3v, h));
    let (k4q, k4v) = (v4, acc(t + h, &q4, &v4));
    for j in 0..MAX_DOF {
        q[j] += h / 6.0 * (k1q[j] + 2.0 * k2q[j] + 2.0 * k3q[j] + k4q[j]);
        dq[j] += h / 6.0 * (k1v[j] + 2.0 * k2v[j] + 2.0 * k3v[j] + k4v[j]);
    }
}

/// The true plant `qdd = f(q, dq) + B(q) (u + d_torque(t)) + d_acc(t)`, with `f`, `B` given
/// as a [`Nominal`] (a true model is a nominal model with the right parameters).
pub struct TruePlant {
    pub model: Nominal,
    pub d_torque: Box<dyn Fn(f64) -> Joints>,
    pub d_acc: Box<dyn Fn(f64) -> Joints>,
    pub q: Joints,
    pub dq: Joints,
}

impl TruePlant {
    /// The plant section of a paper scenario: Eq. (44) or Eqs. (47)-(48) with its torque
    /// disturbance.
    pub fn from_scenario(s: &Scenario) -> TruePlant {
        let model = match &s.plant.model {
            ModelConfig::OneLink(m) => Nominal::Pendulum(Pendulum::new(&PendulumParams {
                gravity_accel: 0.5 * m.mass * m.gravity * m.length / m.inertia,
                damping: m.damping / m.inertia,
                g0: m.inertia,
            })),
            ModelConfig::TwoLink(p) => Nominal::TwoLink(TwoLink::new(p)),
            // The true URDF chain as a "nominal" model: f0 + B0 (u + d) is exact.
            ModelConfig::Urdf(u) => {
                Nominal::Urdf(Box::new(crate::nominal::UrdfNominal::new(u.robot())))
            }
        };
        let signals = s.plant.disturbance.clone();
        TruePlant {
            model,
            d_torque: Box::new(move |t| {
                let mut d = [0.0; MAX_DOF];
                for (j, sig) in signals.iter().enumerate() {
                    d[j] = sig.value(t);
                }
                d
            }),
            d_acc: Box::new(|_| [0.0; MAX_DOF]),
            q: joints(&s.plant.initial_q),
            dq: joints(&s.plant.initial_dq),
        }
    }

    /// `qdd = f0 + B0 u + d_acc(t)` exactly: the nominal model is the truth, `dbar = d_acc`.
    pub fn exact(model: Nominal, d_acc: impl Fn(f64) -> Joints + 'static) -> TruePlant {
        TruePlant {
            model,
            d_torque: Box::new(|_| [0.0; MAX_DOF]),
            d_acc: Box::new(d_acc),
            q: [0.0; MAX_DOF],
            dq: [0.0; MAX_DOF],
        }
    }

    pub fn acc(&self, t: f64, q: &Joints, dq: &Joints, u: &Joints) -> Joints {
        let mut tau = *u;
        let dt = (self.d_torque)(t);
        for j in 0..MAX_DOF {
            tau[j] += dt[j];
        }
        let (f, b, da) = (
            self.model.f0(q, dq),
            self.model.b0_mul(q, &tau),
            (self.d_acc)(t),
        );
        let mut out = [0.0; MAX_DOF];
        for j in 0..self.model.dof() {
            out[j] = f[j] + b[j] + da[j];
        }
        out
    }
}

/// One recorded sample of a closed-loop run.
#[derive(Debug, Clone, Copy)]
pub struct Sample {
    pub t: f64,
    pub e1: Joints,
    pub u: Joints,
    pub dhat: Joints,
    /// `dbar_k = qdd_true(t_k, x_k, u_k) - nominal_acc_k` (docs/ARCHITECTURE.md, section 2).
    pub dbar: Joints,
}

/// Runs `controller` on `plant` for `duration` s at period `h`, `substeps` RK4 steps per
/// sample with the torque held.
pub fn run(
    controller: &mut Controller,
    plant: &mut TruePlant,
    h: f64,
    duration: f64,
    substeps: u32,
) -> Vec<Sample> {
    let cycles = (duration / h).round() as u64;
    let mut out = Vec::with_capacity(cycles as usize);
    for k in 0..cycles {
        let t = k as f64 * h;
        let c = controller.step(t, &plant.q, &plant.dq);
        let qdd = plant.acc(t, &plant.q, &plant.dq, &c.u);
        let mut dbar = [0.0; MAX_DOF];
        for j in 0..plant.model.dof() {
            dbar[j] = qdd[j] - c.nominal_acc[j];
        }
        out.push(Sample {
            t,
            e1: c.e1,
            u: c.u,
            dhat: c.dhat,
            dbar,
        });
        let hs = h / substeps as f64;
        let (mut q, mut dq) = (plant.q, plant.dq);
        for s in 0..substeps {
            rk4(&mut q, &mut dq, t + s as f64 * hs, hs, |t, q, dq| {
                plant.acc(t, q, dq, &c.u)
            });
        }
        plant.q = q;
        plant.dq = dq;
    }
    out
}

/// Samples with `t >= from`.
pub fn after(samples: &[Sample], from: f64) -> impl Iterator<Item = &Sample> {
    samples.iter().filter(move |s| s.t >= from)
}

pub fn max_abs(samples: &[Sample], from: f64, f: impl Fn(&Sample) -> f64) -> f64 {
    after(samples, from).map(|s| f(s).abs()).fold(0.0, f64::max)
}

pub fn rms(samples: &[Sample], from: f64, f: impl Fn(&Sample) -> f64) -> f64 {
    let (sum, n) = after(samples, from).fold((0.0, 0usize), |(a, n), s| (a + f(s).powi(2), n + 1));
    (sum / n as f64).sqrt()
}

/// Total variation `sum |x_{k+1} - x_k|` over samples with `t >= from`.
pub fn total_variation(samples: &[Sample], from: f64, f: impl Fn(&Sample) -> f64) -> f64 {
    let v: Vec<f64> = after(samples, from).map(f).collect();
    v.windows(2).map(|w| (w[1] - w[0]).abs()).sum()
}

use dynamics::alloc_count::CountingAlloc;
pub use dynamics::alloc_count::allocations;

#[global_allocator]
static GLOBAL: CountingAlloc = CountingAlloc;

/// Law gains of the paper (a1 = 1, k = 3).
pub const PAPER_LAW: scenario::LawGains = scenario::LawGains { a1: 1.0, k: 3.0 };

/// The paper's one-link nominal model as exact truth (`f0 = -3.9 sin q`, `g0 = 0.8`) with an
/// acceleration disturbance `d(t)`, tracking `q_d = cos t` at 1 kHz for `duration` s; the
/// observer's estimate is recorded next to `dbar = d`.
pub fn run_known_plant(
    observer: Box<dyn crate::Observer>,
    d: impl Fn(f64) -> f64 + 'static,
    duration: f64,
) -> Vec<Sample> {
    let nominal = Nominal::Pendulum(Pendulum::new(&PendulumParams {
        gravity_accel: 3.9,
        damping: 0.0,
        g0: 0.8,
    }));
    let reference = crate::Reference::new(&[scenario::Signal {
        offset: 0.0,
        amplitude: 1.0,
        omega: 1.0,
        shape: scenario::Shape::Cos,
    }]);
    let h = 1e-3;
    let mut c =
        Controller::with_observer("test", reference, nominal.clone(), PAPER_LAW, observer, h);
    let mut plant = TruePlant::exact(nominal, move |t| joints(&[d(t)]));
    run(&mut c, &mut plant, h, duration, 10)
}

/// `max |dhat - dbar|` (joint 1) over the second half of a run.
pub fn late_estimate_error(samples: &[Sample]) -> f64 {
    let half = samples.last().map_or(0.0, |s| s.t) / 2.0;
    max_abs(samples, half, |s| s.dhat[0] - s.dbar[0])
}

/// Test disturbances (acceleration level) for [`run_known_plant`]. Their sizes respect each
/// observer's sliding/convergence condition with the one-link scenario's gains
/// (|d' + l2 d| <= 5 < l3 = 8; |d'| <= 2 < k2 = 3.3).
pub fn constant_disturbance(_t: f64) -> f64 {
    2.0
}
pub fn sine_disturbance(t: f64) -> f64 {
    (2.0 * t).sin()
}
/// Max |d'| of [`sine_disturbance`].
pub const SINE_RATE: f64 = 2.0;
/// The estimate used at t_k is built from the mean over [t_{k-2}, t_{k-1}]: 1.5 samples
/// of lag on a changing d, `1.5 h sup|d'|`.
pub const SINE_SAMPLE_LAG: f64 = 1.5 * 1e-3 * SINE_RATE;

/// Floor common to every sampled observer here: they see the mean of `qdd - a_k` over a
/// step while `f0` drifts from its sample value `f0(x_k)`: about `h/2 sup|df0/dt|`
/// = 0.5e-3 * 3.9 * sup|dq| (~1.1) ~ 2.1e-3 for the known plant.
pub const ZOH_FLOOR: f64 = 2.5e-3;

/// Sets `[controller.<section>]` of `s` to `gains`.
pub fn set_gains(s: &mut Scenario, section: &str, gains: impl serde::Serialize) {
    let table = toml::Table::try_from(gains).expect("gains serialise to a table");
    s.controller.set_section(section, table);
}

/// The one-link paper scenario's gains of `[controller.<section>]`.
pub fn one_link_gains<G: crate::Gains>(section: &str) -> G {
    crate::gains::parsed(&paper_scenario(false), section).expect("the one-link scenario's gains")
}

/// The observer of controller `name` with the one-link scenario's gains (one joint).
pub fn one_link_observer(name: &str) -> Box<dyn crate::Observer> {
    use crate::observer::*;
    match name {
        "pd" => Box::new(NoObserver::new()),
        "smdob" => Box::new(Smdob::new(1, one_link_gains("smdob"))),
        "smdob-implicit" => Box::new(SmdobImplicit::new(1, one_link_gains("smdob"))),
        "leso" => Box::new(Leso::new(1, one_link_gains("leso"))),
        "sto" => Box::new(Sto::new(1, one_link_gains("sto"))),
        "ndob" => Box::new(Ndob::new(1, one_link_gains("ndob"))),
        _ => panic!("no observer for `{name}`"),
    }
}
