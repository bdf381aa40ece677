//! One joined control cycle, and the discrete events of a run.

use crate::truth::TruthModel;
use crate::{Joints, MAX_DOF};
use ipc_types::messages::{CycleStamps, State, Telemetry, Truth};
use serde::{Deserialize, Serialize};

/// One control cycle k as the monitor stores it: the plant's measured state and ground
/// truth, the figures of merit the monitor computed from them and the scenario, and the
/// controller's telemetry (its claims), joined on the cycle number. Every metric and
/// figure is computed from a sequence of these.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CycleRecord {
    pub cycle: u64,
    /// Time of the state sample, in seconds from the start of the run.
    pub t: f64,
    pub dof: u32,
    /// Measured joint positions and velocities at cycle k (plant).
    #[serde(with = "joints_serde")]
    pub q: Joints,
    #[serde(with = "joints_serde")]
    pub dq: Joints,
    /// The scenario's reference `qd` at `t` and the tracking error `e1 = qd - q` with the
    /// plant's measured `q`: the monitor's ([`crate::truth`]), never the controller's.
    #[serde(with = "joints_serde")]
    pub qd: Joints,
    #[serde(with = "joints_serde")]
    pub e1: Joints,
    /// Torque the plant applied this cycle (after saturation or hold).
    #[serde(with = "joints_serde")]
    pub u: Joints,
    /// Torque the controller commanded for this state (its telemetry's `u`; zero
    /// without telemetry): what a replay of the controller must reproduce.
    #[serde(with = "joints_serde")]
    pub u_cmd: Joints,
    /// The controller's claims, from its telemetry (zero without telemetry): the
    /// observer estimate `dhat_k` used in `u_k` and the velocity estimate `xhat`, which
    /// only the controller knows.
    #[serde(with = "joints_serde")]
    pub dhat: Joints,
    #[serde(with = "joints_serde")]
    pub xhat: Joints,
    /// `f0(x_k) + B0(x_k) u_k` of the scenario's nominal model at the plant's state and
    /// the applied torque (the monitor's).
    #[serde(with = "joints_serde")]
    pub nominal_acc: Joints,
    /// What the controller's telemetry claims for `qd`, `e1` and `f0 + B0 u`: kept to
    /// show how far a controller's account is from the truth, never used for a verdict.
    #[serde(with = "joints_serde")]
    pub claimed_qd: Joints,
    #[serde(with = "joints_serde")]
    pub claimed_e1: Joints,
    #[serde(with = "joints_serde")]
    pub claimed_nominal_acc: Joints,
    /// Ground truth from the plant: true acceleration and disturbance d(t).
    #[serde(with = "joints_serde")]
    pub qdd_true: Joints,
    #[serde(with = "joints_serde")]
    pub disturbance: Joints,
    /// State sent -> matching torque received at the plant; 0 if none or lockstep.
    pub latency_ns: u64,
    /// Plant cycle flags (bit meanings belong to ipc-types; stored as they come).
    pub flags: u32,
    /// The state's `plant_flags` (braked): what the controller saw with the state.
    pub state_flags: u32,
    /// The controller incarnation that answered (0 without telemetry): a replay
    /// starts a fresh controller where it changes, as the run did.
    pub controller_id: u64,
    /// When each step of the cycle happened (`CLOCK_MONOTONIC` ns).
    pub stamps: CycleStamps,
}

/// Record flag (above the plant's cycle flags): the controller's telemetry is missing.
pub const NO_TELEMETRY: u32 = 1 << 16;

impl CycleRecord {
    /// The cycle without what the clock decides: its stamps, the measured latency,
    /// which process answered and whether a host stall was noticed. What is left is the
    /// physics, equal bit for bit across transports and hosts in lockstep.
    pub fn physics(&self) -> CycleRecord {
        CycleRecord {
            latency_ns: 0,
            stamps: Default::default(),
            controller_id: 0,
            flags: self.flags & !ipc_types::messages::cycle_flags::HOST_STALL,
            ..*self
        }
    }

    /// The one way a record is made: cycle k's state and truth from the plant, the
    /// figures of merit `model` computes from them, and the controller's telemetry
    /// answering it (`None`: it never came; its claims and estimates are then zero and
    /// the record is flagged [`NO_TELEMETRY`]).
    pub fn from_messages(
        state: &State,
        truth: &Truth,
        telemetry: Option<&Telemetry>,
        model: &TruthModel,
    ) -> Self {
        let figures = model.evaluate(state.t, &state.q, &state.dq, &truth.applied_u);
        let (claims, missing) = match telemetry {
            Some(m) => (*m, 0),
            None => (Telemetry::default(), NO_TELEMETRY),
        };
        CycleRecord {
            cycle: state.seq,
            t: state.t,
            dof: state.dof,
            q: state.q,
            dq: state.dq,
            qd: figures.qd,
            e1: figures.e1,
            u: truth.applied_u,
            u_cmd: claims.u,
            dhat: claims.dhat,
            xhat: claims.xhat,
            nominal_acc: figures.nominal_acc,
            claimed_qd: claims.qd,
            claimed_e1: claims.e1,
            claimed_nominal_acc: claims.nominal_acc,
            qdd_true: truth.qdd,
            disturbance: truth.disturbance,
            latency_ns: truth.latency_ns,
            flags: truth.flags | missing,
            state_flags: state.flags,
            controller_id: claims.controller_id,
            stamps: truth.stamps,
        }
    }

    /// A record of `dof` joints with every value zero (a base for building records).
    pub fn zeroed(cycle: u64, t: f64, dof: u32) -> Self {
        let z = [0.0; MAX_DOF];
        Self {
            cycle,
            t,
            dof,
            q: z,
            dq: z,
            qd: z,
            e1: z,
            u: z,
            u_cmd: z,
            dhat: z,
            xhat: z,
            nominal_acc: z,
            claimed_qd: z,
            claimed_e1: z,
            claimed_nominal_acc: z,
            qdd_true: z,
            disturbance: z,
            latency_ns: 0,
            flags: 0,
            state_flags: 0,
            controller_id: 0,
            stamps: CycleStamps::default(),
        }
    }

    /// Lumped uncertainty `dbar_k = qdd_true_k - (f0(x_k) + B0(x_k) u_k)` with the
    /// monitor's nominal acceleration (docs/ARCHITECTURE.md, section 2).
    pub fn dbar(&self) -> Joints {
        difference(&self.qdd_true, &self.nominal_acc)
    }

    /// Whether the controller's telemetry for this cycle was recorded.
    pub fn has_telemetry(&self) -> bool {
        self.flags & NO_TELEMETRY == 0
    }

    /// The state the controller received this cycle, as the plant sent it.
    pub fn state(&self) -> State {
        State {
            seq: self.cycle,
            stamp_ns: self.stamps.state_sent_ns,
            t: self.t,
            dof: self.dof,
            flags: self.state_flags,
            q: self.q,
            dq: self.dq,
        }
    }

    /// Estimation error `dtilde_k = dbar_k - dhat_k`: the true `dbar` against the
    /// controller's claimed estimate, which is what is being judged.
    pub fn dtilde(&self) -> Joints {
        difference(&self.dbar(), &self.dhat)
    }

    /// The estimation error as the controller's own `f0 + B0 u` would have it:
    /// `qdd_true - claimed_nominal_acc - dhat`.
    pub fn claimed_dtilde(&self) -> Joints {
        difference(
            &difference(&self.qdd_true, &self.claimed_nominal_acc),
            &self.dhat,
        )
    }
}

/// `a - b` per joint.
fn difference(a: &Joints, b: &Joints) -> Joints {
    let mut out = [0.0; MAX_DOF];
    for ((o, x), y) in out.iter_mut().zip(a).zip(b) {
        *o = x - y;
    }
    out
}

/// Serde for [`Joints`] that drops trailing `+0.0` entries (the unused joints beyond
/// `dof`), so a 2-joint record costs 2 numbers per field, not MAX_DOF; reading fills
/// them back with `+0.0`, so the round trip is bit-exact.
pub(crate) mod joints_serde {
    use crate::{Joints, MAX_DOF};
    use serde::de::{Error, SeqAccess, Visitor};
    use serde::{Deserializer, Serializer};
    use std::fmt;

    pub fn serialize<S: Serializer>(v: &Joints, s: S) -> Result<S::Ok, S::Error> {
        let len = v
            .iter()
            .rposition(|x| x.to_bits() != 0)
            .map_or(0, |i| i + 1);
        s.collect_seq(&v[..len])
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Joints, D::Error> {
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = Joints;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                write!(f, "at most {MAX_DOF} numbers")
            }
            fn visit_seq<A: SeqAccess<'de>>(self, mut a: A) -> Result<Joints, A::Error> {
                let mut out = [0.0; MAX_DOF];
                let mut n = 0;
                while let Some(x) = a.next_element::<f64>()? {
                    if n == MAX_DOF {
                        return Err(A::Error::invalid_length(n + 1, &self));
                    }
                    out[n] = x;
                    n += 1;
                }
                Ok(out)
            }
        }
        d.deserialize_seq(V)
    }
}

pub use ipc_types::messages::EventRecord;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dbar_and_dtilde_follow_their_definitions() {
        let mut r = CycleRecord::zeroed(3, 0.003, 2);
        r.qdd_true[..2].copy_from_slice(&[1.5, -2.0]);
        r.nominal_acc[..2].copy_from_slice(&[0.5, 1.0]);
        r.dhat[..2].copy_from_slice(&[0.25, -4.0]);
        assert_eq!(&r.dbar()[..3], &[1.0, -3.0, 0.0]);
        assert_eq!(&r.dtilde()[..3], &[0.75, 1.0, 0.0]);
        r.claimed_nominal_acc[..2].copy_from_slice(&[1.5, -2.0]);
        assert_eq!(&r.claimed_dtilde()[..3], &[-0.25, 4.0, 0.0]);
        assert_eq!(
            &r.dtilde()[..3],
            &[0.75, 1.0, 0.0],
            "the claim changes nothing"
        );
    }

    fn one_link() -> TruthModel {
        let path = format!("{}/../scenarios/one_link.toml", env!("CARGO_MANIFEST_DIR"));
        TruthModel::from_scenario(&scenario::Scenario::load(path).unwrap())
    }

    /// A controller claiming perfect tracking and a nominal acceleration that zeroes its
    /// dtilde, while its torque was saturated: the record's figures are the plant's.
    #[test]
    fn a_record_takes_its_figures_from_the_truth_and_keeps_the_claims_apart() {
        let (t, q, dq) = (1.25, 0.4, -0.5);
        let mut state = State {
            seq: 1250,
            t,
            dof: 1,
            ..Default::default()
        };
        state.q[0] = q;
        state.dq[0] = dq;
        let mut truth = Truth {
            seq: 1250,
            t,
            dof: 1,
            ..Default::default()
        };
        truth.applied_u[0] = 50.0;
        truth.qdd[0] = 30.0;
        let mut telemetry = Telemetry {
            seq: 1250,
            t,
            dof: 1,
            controller_id: 3,
            ..Default::default()
        };
        telemetry.u[0] = 1e300;
        telemetry.qd[0] = q;
        telemetry.dhat[0] = 0.5;
        telemetry.nominal_acc[0] = 29.5;
        let r = CycleRecord::from_messages(&state, &truth, Some(&telemetry), &one_link());
        // scenarios/one_link.toml: qd = cos t, f0 = -3.9 sin q, B0 = 1 / 0.8.
        assert_eq!(r.qd[0], t.cos());
        assert_eq!(r.e1[0], t.cos() - q);
        assert_eq!(r.nominal_acc[0], -3.9 * q.sin() + 50.0 / 0.8);
        assert_eq!(r.dtilde()[0], 30.0 - (-3.9 * q.sin() + 50.0 / 0.8) - 0.5);
        assert_eq!((r.claimed_qd[0], r.claimed_e1[0]), (q, 0.0));
        assert_eq!(r.claimed_dtilde()[0], 0.0);
        assert_eq!((r.u[0], r.u_cmd[0], r.dhat[0]), (50.0, 1e300, 0.5));
        assert!(r.has_telemetry());
        // Without telemetry the figures are the same; only the claims are missing.
        let bare = CycleRecord::from_messages(&state, &truth, None, &one_link());
        assert!(!bare.has_telemetry());
        assert_eq!((bare.e1, bare.nominal_acc), (r.e1, r.nominal_acc));
        assert_eq!(
            (bare.claimed_e1, bare.dhat),
            ([0.0; MAX_DOF], [0.0; MAX_DOF])
        );
    }

    #[test]
    fn joints_encoding_is_bit_exact_and_trims_unused_joints() {
        let cfg = bincode::config::standard();
        let mut r = CycleRecord::zeroed(7, 0.007, 2);
        r.q[..2].copy_from_slice(&[1.0, -0.0]); // -0.0 is not trimmed
        r.u[..2].copy_from_slice(&[0.0, 3.5]);
        r.dq[MAX_DOF - 1] = f64::MIN_POSITIVE;
        let bytes = bincode::serde::encode_to_vec(r, cfg).unwrap();
        let (back, _): (CycleRecord, usize) =
            bincode::serde::decode_from_slice(&bytes, cfg).unwrap();
        assert_eq!(back.q[1].to_bits(), (-0.0f64).to_bits());
        assert_eq!(back.dq, r.dq);
        assert_eq!(back, r);
        // 3 fields with data (2 + 2 + 7 numbers) and 12 empty ones, plus a few scalars.
        assert!(bytes.len() < 8 * 11 + 12 + 50, "{} bytes", bytes.len());
        let too_long = serde_json::json!([1, 2, 3, 4, 5, 6, 7, 8]);
        assert!(joints_serde::deserialize(too_long).is_err());
    }
}
