//! A controller added from outside the shipped table: its gain type, its checks and its
//! cycle in this one file, one `register` call, and the offline runner runs it by name.
//! Its law is not Eq. (8): a joint-space PD with gravity-free feed-forward, `u = kp e1 +
//! kd de1 + bias`.

use controller::registry::{self, Entry, Setup};
use controller::{ControlOutput, ControllerError, Cycle, Gains, Reference};
use monitor::RecordsKept;
use runner::inprocess;
use scenario::Scenario;
use serde::Deserialize;

const MAX_DOF: usize = controller::MAX_DOF;

#[derive(Debug, Clone, Copy, Deserialize)]
#[serde(deny_unknown_fields)]
struct JointPdGains {
    kp: f64,
    kd: f64,
    /// A constant torque added on every joint.
    #[serde(default)]
    bias: f64,
}

impl Gains for JointPdGains {
    fn check(&self) -> Result<(), (&'static str, String)> {
        controller::gains::positive("kp", self.kp)?;
        controller::gains::non_negative("kd", self.kd)
    }
}

struct JointPd {
    dof: usize,
    gains: JointPdGains,
    reference: Reference,
    zeros: [f64; MAX_DOF],
}

impl Cycle for JointPd {
    fn dof(&self) -> usize {
        self.dof
    }

    fn step(&mut self, t: f64, q: &[f64; MAX_DOF], dq: &[f64; MAX_DOF]) -> ControlOutput {
        let (qd, dqd, _) = self.reference.at(t);
        let (mut u, mut e1) = ([0.0; MAX_DOF], [0.0; MAX_DOF]);
        for j in 0..self.dof {
            e1[j] = qd[j] - q[j];
            u[j] = self.gains.kp * e1[j] + self.gains.kd * (dqd[j] - dq[j]) + self.gains.bias;
        }
        ControlOutput {
            u,
            qd,
            e1,
            dhat: [0.0; MAX_DOF],
            xhat: [0.0; MAX_DOF],
            nominal_acc: [0.0; MAX_DOF],
        }
    }

    fn estimate(&self) -> &[f64; MAX_DOF] {
        &self.zeros
    }

    fn velocity_estimate(&self) -> &[f64; MAX_DOF] {
        &self.zeros
    }

    fn resync(&mut self, _dq: &[f64; MAX_DOF]) {}

    fn reset(&mut self, _dq: &[f64; MAX_DOF]) {}
}

fn build(s: &Setup) -> Result<Box<dyn Cycle>, ControllerError> {
    Ok(Box::new(JointPd {
        dof: s.dof(),
        gains: s.gains::<JointPdGains>()?,
        reference: Reference::new(&s.scenario.controller.reference),
        zeros: [0.0; MAX_DOF],
    }))
}

fn register_once() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        registry::register(Entry {
            name: "joint-pd",
            summary: "joint-space PD (a test's controller)",
            section: Some("joint_pd"),
            build,
            warnings: |_| Vec::new(),
            in_compare: false,
        })
        .expect("a new name");
    });
}

fn one_link_with(table: &str) -> Result<Scenario, scenario::ScenarioError> {
    let text = std::fs::read_to_string(format!(
        "{}/../../scenarios/one_link.toml",
        env!("CARGO_MANIFEST_DIR")
    ))
    .unwrap();
    Scenario::from_toml_str(&format!("{text}\n[controller.joint_pd]\n{table}\n"))
}

#[test]
fn a_registered_controller_runs_offline_with_its_own_gains() {
    register_once();
    assert!(registry::names().any(|n| n == "joint-pd"));
    let mut s = one_link_with("kp = 40.0\nkd = 2.5\nbias = 0.75").unwrap();
    s.run.duration_s = 0.5;
    let run = inprocess::run(&s, "joint-pd", RecordsKept::All).unwrap();
    assert_eq!(run.records.len(), 500);
    // Its gains reached it: every torque is the law with kp = 40, kd = 2.5, bias = 0.75
    // at the state the plant reported (below the torque limit, so applied as computed).
    let r = Reference::new(&s.controller.reference);
    for rec in &run.records {
        let (qd, dqd, _) = r.at(rec.t);
        let expected = 40.0 * (qd[0] - rec.q[0]) + 2.5 * (dqd[0] - rec.dq[0]) + 0.75;
        assert_eq!(rec.u[0], expected, "t = {}", rec.t);
    }
    // The shipped controllers still check their sections: the extra table is known now.
    assert!(inprocess::run(&s, "smdob", RecordsKept::ForFigures).is_ok());
}

#[test]
fn a_registered_controller_rejects_a_wrong_gain_with_one_line() {
    register_once();
    let s = one_link_with("kp = -1.0\nkd = 2.5").unwrap();
    let line = format!(
        "{:#}",
        inprocess::run(&s, "joint-pd", RecordsKept::All)
            .err()
            .unwrap()
    );
    assert_eq!(
        line,
        "invalid field `controller.joint_pd.kp`: must be a positive number, got -1"
    );
    // A bad table is a bad scenario whichever controller runs.
    let line = format!(
        "{:#}",
        inprocess::run(&s, "smdob", RecordsKept::All).err().unwrap()
    );
    assert!(line.contains("`controller.joint_pd.kp`"), "{line}");
    let s = one_link_with("kp = 1.0\nkq = 2.5").unwrap();
    let line = format!(
        "{:#}",
        inprocess::run(&s, "joint-pd", RecordsKept::All)
            .err()
            .unwrap()
    );
    assert!(
        line.starts_with("`controller.joint_pd`: unknown field `kq`"),
        "{line}"
    );
    assert!(!line.contains('\n'), "{line}");
}
