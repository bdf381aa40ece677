//! The run's metrics of the output contract (docs/ARCHITECTURE.md, section 9), computed streaming
//! from [`CycleRecord`]s, and the spectral high-frequency share used to quantify
//! chattering.

use crate::record::CycleRecord;
use crate::{Joints, MAX_DOF};
use rustfft::FftPlanner;
use rustfft::num_complex::Complex;
use serde::{Deserialize, Serialize};

/// `"tracking"` group: per-joint statistics of `e1 = qd - q`, with `qd` the scenario's
/// reference and `q` the plant's measured state (never the controller's telemetry).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Tracking {
    /// `sqrt(mean_k e1_k^2)` over the whole run.
    #[serde(with = "crate::summary::nullable_vec")]
    pub rms_e1: Vec<f64>,
    /// The same over the records with `t >= duration/2`.
    #[serde(with = "crate::summary::nullable_vec")]
    pub rms_e1_second_half: Vec<f64>,
    /// `max_k |e1_k|` over the records with `t >= duration/2`.
    #[serde(with = "crate::summary::nullable_vec")]
    pub max_abs_e1_second_half: Vec<f64>,
}

/// `"estimation"` group: per-joint statistics of `dtilde = dbar - dhat`, with `dbar`
/// from the plant's true acceleration and the monitor's `f0 + B0 u` at the applied
/// torque, and `dhat` the controller's claimed estimate (which is what is judged).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Estimation {
    /// `sqrt(mean_k dtilde_k^2)` over the records with `t >= duration/2`.
    #[serde(with = "crate::summary::nullable_vec")]
    pub rms_dtilde_second_half: Vec<f64>,
}

/// `"effort"` group: per-joint statistics of the applied torque u.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Effort {
    /// `sqrt(mean_k u_k^2)` over the whole run.
    #[serde(with = "crate::summary::nullable_vec")]
    pub rms_u: Vec<f64>,
    /// Total variation `sum_k |u_{k+1} - u_k|` over the whole run.
    #[serde(with = "crate::summary::nullable_vec")]
    pub tv_u: Vec<f64>,
}

/// `"controller_claims"` group: what the controller's telemetry says, and how far it is
/// from the truth, over the cycles with telemetry. An honest controller whose torque
/// acted unchanged (a lockstep run that never saturates) has every error exactly 0.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct ControllerClaims {
    /// Cycles whose telemetry was recorded (the claims compared).
    pub cycles: u64,
    /// `rms_e1_second_half` of the telemetry's `e1`.
    #[serde(with = "crate::summary::nullable_vec")]
    pub rms_e1_second_half: Vec<f64>,
    /// `rms_dtilde_second_half` with the telemetry's `f0 + B0 u` in `dbar`.
    #[serde(with = "crate::summary::nullable_vec")]
    pub rms_dtilde_second_half: Vec<f64>,
    /// `max_k |claimed e1_k - e1_k|` over the whole run.
    #[serde(with = "crate::summary::nullable_vec")]
    pub max_abs_e1_error: Vec<f64>,
    /// `max_k |claimed (f0 + B0 u)_k - (f0 + B0 u)_k|` over the whole run (the applied
    /// torque differs from the commanded one where it saturated or was held).
    #[serde(with = "crate::summary::nullable_vec")]
    pub max_abs_nominal_acc_error: Vec<f64>,
}

/// The metric groups of `summary.json`. Arrays have one entry per joint.
/// A statistic over no records (e.g. a run stopped before half time) is NaN,
/// which `summary.json` writes as `null`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Metrics {
    pub tracking: Tracking,
    pub estimation: Estimation,
    pub effort: Effort,
    pub controller_claims: ControllerClaims,
}

/// Streaming accumulator of [`Metrics`]: `push` is O(dof), allocation-free, and the
/// result is a deterministic function of the pushed sequence (plain left-to-right sums
/// in push order), so two identical runs give bit-identical metrics.
#[derive(Debug, Clone)]
pub struct MetricsAccumulator {
    dof: usize,
    half_t: f64,
    n_all: u64,
    n_second_half: u64,
    /// Second-half records that carried the controller's estimate.
    n_estimated_second_half: u64,
    sum_e1_sq: Joints,
    sum_e1_sq_second_half: Joints,
    max_abs_e1_second_half: Joints,
    sum_dtilde_sq_second_half: Joints,
    sum_u_sq: Joints,
    tv_u: Joints,
    prev_u: Option<Joints>,
    claims: ClaimsAccumulator,
}

/// The sums behind [`ControllerClaims`].
#[derive(Debug, Clone)]
struct ClaimsAccumulator {
    n: u64,
    n_second_half: u64,
    sum_e1_sq_second_half: Joints,
    sum_dtilde_sq_second_half: Joints,
    max_abs_e1_error: Joints,
    max_abs_nominal_acc_error: Joints,
}

impl MetricsAccumulator {
    /// `dof` joints (clamped to [`MAX_DOF`]); records with `t >= duration_s / 2` count
    /// as the second half.
    pub fn new(dof: usize, duration_s: f64) -> Self {
        let z = [0.0; MAX_DOF];
        Self {
            dof: dof.min(MAX_DOF),
            half_t: duration_s / 2.0,
            n_all: 0,
            n_second_half: 0,
            n_estimated_second_half: 0,
            sum_e1_sq: z,
            sum_e1_sq_second_half: z,
            max_abs_e1_second_half: z,
            sum_dtilde_sq_second_half: z,
            sum_u_sq: z,
            tv_u: z,
            prev_u: None,
            claims: ClaimsAccumulator {
                n: 0,
                n_second_half: 0,
                sum_e1_sq_second_half: z,
                sum_dtilde_sq_second_half: z,
                max_abs_e1_error: z,
                max_abs_nominal_acc_error: z,
            },
        }
    }

    /// Number of records pushed so far.
    pub fn count(&self) -> u64 {
        self.n_all
    }

    /// Adds one cycle. Records must be pushed in cycle order (total variation is
    /// taken between consecutive pushes).
    // One index walks several parallel per-joint arrays; zipped iterators would hide that.
    #[allow(clippy::needless_range_loop)]
    pub fn push(&mut self, r: &CycleRecord) {
        self.add(r, true);
    }

    /// Adds a cycle whose controller telemetry is missing (the controller was stalled or
    /// dead): it counts for tracking and effort, not for the estimation error or the
    /// claims.
    pub fn push_without_estimate(&mut self, r: &CycleRecord) {
        self.add(r, false);
    }

    #[allow(clippy::needless_range_loop)]
    fn add(&mut self, r: &CycleRecord, with_estimate: bool) {
        let n = self.dof;
        self.n_all += 1;
        for j in 0..n {
            self.sum_e1_sq[j] += r.e1[j] * r.e1[j];
            self.sum_u_sq[j] += r.u[j] * r.u[j];
        }
        if let Some(prev) = &self.prev_u {
            for j in 0..n {
                self.tv_u[j] += (r.u[j] - prev[j]).abs();
            }
        }
        self.prev_u = Some(r.u);
        if with_estimate {
            self.add_claims(r);
        }
        if r.t >= self.half_t {
            self.n_second_half += 1;
            for j in 0..n {
                self.sum_e1_sq_second_half[j] += r.e1[j] * r.e1[j];
                self.max_abs_e1_second_half[j] =
                    nan_max(self.max_abs_e1_second_half[j], r.e1[j].abs());
            }
            if with_estimate {
                self.n_estimated_second_half += 1;
                let dtilde = r.dtilde();
                for j in 0..n {
                    self.sum_dtilde_sq_second_half[j] += dtilde[j] * dtilde[j];
                }
            }
        }
    }

    #[allow(clippy::needless_range_loop)]
    fn add_claims(&mut self, r: &CycleRecord) {
        let (n, c) = (self.dof, &mut self.claims);
        c.n += 1;
        for j in 0..n {
            let e1_error = (r.claimed_e1[j] - r.e1[j]).abs();
            c.max_abs_e1_error[j] = nan_max(c.max_abs_e1_error[j], e1_error);
            let acc_error = (r.claimed_nominal_acc[j] - r.nominal_acc[j]).abs();
            c.max_abs_nominal_acc_error[j] = nan_max(c.max_abs_nominal_acc_error[j], acc_error);
        }
        if r.t >= self.half_t {
            c.n_second_half += 1;
            let dtilde = r.claimed_dtilde();
            for j in 0..n {
                c.sum_e1_sq_second_half[j] += r.claimed_e1[j] * r.claimed_e1[j];
                c.sum_dtilde_sq_second_half[j] += dtilde[j] * dtilde[j];
            }
        }
    }

    /// The metrics of everything pushed so far (the accumulator stays usable).
    pub fn finish(&self) -> Metrics {
        let n = self.dof;
        let rms = |sum: &Joints, count: u64| -> Vec<f64> {
            sum[..n]
                .iter()
                .map(|s| {
                    if count == 0 {
                        f64::NAN
                    } else {
                        (s / count as f64).sqrt()
                    }
                })
                .collect()
        };
        let unless_empty = |v: &Joints, count: u64| -> Vec<f64> {
            if count == 0 {
                vec![f64::NAN; n]
            } else {
                v[..n].to_vec()
            }
        };
        let max_abs = unless_empty(&self.max_abs_e1_second_half, self.n_second_half);
        let c = &self.claims;
        Metrics {
            tracking: Tracking {
                rms_e1: rms(&self.sum_e1_sq, self.n_all),
                rms_e1_second_half: rms(&self.sum_e1_sq_second_half, self.n_second_half),
                max_abs_e1_second_half: max_abs,
            },
            estimation: Estimation {
                rms_dtilde_second_half: rms(
                    &self.sum_dtilde_sq_second_half,
                    self.n_estimated_second_half,
                ),
            },
            effort: Effort {
                rms_u: rms(&self.sum_u_sq, self.n_all),
                tv_u: unless_empty(&self.tv_u, self.n_all),
            },
            controller_claims: ControllerClaims {
                cycles: c.n,
                rms_e1_second_half: rms(&c.sum_e1_sq_second_half, c.n_second_half),
                rms_dtilde_second_half: rms(&c.sum_dtilde_sq_second_half, c.n_second_half),
                max_abs_e1_error: unless_empty(&c.max_abs_e1_error, c.n),
                max_abs_nominal_acc_error: unless_empty(&c.max_abs_nominal_acc_error, c.n),
            },
        }
    }
}

/// Max that propagates NaN (a diverged run must not look bounded).
fn nan_max(acc: f64, x: f64) -> f64 {
    if acc.is_nan() || x.is_nan() {
        f64::NAN
    } else {
        acc.max(x)
    }
}

/// Share of the spectral energy of `u` (sampled at `rate_hz`) above `cutoff_hz`:
/// `sum_{f_i > cutoff} |X_i|^2 / sum_i |X_i|^2`, with `X = FFT(w * (u - mean u))` and
/// `w` a Hann window (against leakage of a strong low-frequency tracking torque into
/// the high bins). 0.0 for a constant or shorter-than-2 signal; NaN if `u` holds a
/// non-finite value. A chattering torque has a large share above ~20 Hz.
pub fn hf_share(u: &[f64], rate_hz: f64, cutoff_hz: f64) -> f64 {
    let n = u.len();
    if n < 2 {
        return 0.0;
    }
    if u.iter().any(|x| !x.is_finite()) {
        return f64::NAN;
    }
    let mean = u.iter().sum::<f64>() / n as f64;
    let scale = u.iter().fold(0.0_f64, |m, x| m.max(x.abs()));
    // A constant signal leaves only rounding residue after removing the mean.
    if u.iter().all(|x| (x - mean).abs() <= 1e-12 * scale) {
        return 0.0;
    }
    let mut buf: Vec<Complex<f64>> = u
        .iter()
        .enumerate()
        .map(|(i, x)| {
            let w = 0.5 - 0.5 * (2.0 * std::f64::consts::PI * i as f64 / (n - 1) as f64).cos();
            Complex::new(w * (x - mean), 0.0)
        })
        .collect();
    FftPlanner::new().plan_fft_forward(n).process(&mut buf);
    let (mut total, mut high) = (0.0, 0.0);
    for (i, c) in buf.iter().enumerate() {
        // Bin i and bin n-i are the same physical frequency (real input).
        let f = i.min(n - i) as f64 * rate_hz / n as f64;
        let e = c.norm_sqr();
        total += e;
        if f > cutoff_hz {
            high += e;
        }
    }
    if total == 0.0 { 0.0 } else { high / total }
}

/// [`hf_share`] of the torque of each joint over the records with
/// `t >= second_half_from` (one entry per joint of the first record's `dof`).
pub fn hf_share_u(
    records: &[CycleRecord],
    rate_hz: f64,
    cutoff_hz: f64,
    second_half_from: f64,
) -> Vec<f64> {
    let dof = records.first().map_or(0, |r| (r.dof as usize).min(MAX_DOF));
    (0..dof)
        .map(|j| {
            let u: Vec<f64> = records
                .iter()
                .filter(|r| r.t >= second_half_from)
                .map(|r| r.u[j])
                .collect();
            hf_share(&u, rate_hz, cutoff_hz)
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    fn rec(k: u64, dt: f64, dof: u32) -> CycleRecord {
        CycleRecord::zeroed(k, k as f64 * dt, dof)
    }

    #[test]
    fn rms_of_constant_error_is_its_magnitude() {
        let mut acc = MetricsAccumulator::new(2, 1.0);
        for k in 0..1000 {
            let mut r = rec(k, 1e-3, 2);
            r.e1[0] = -0.3;
            r.e1[1] = 2.0;
            r.u[0] = 4.0;
            acc.push(&r);
        }
        let m = acc.finish();
        assert!((m.tracking.rms_e1[0] - 0.3).abs() < 1e-12);
        assert!((m.tracking.rms_e1[1] - 2.0).abs() < 1e-12);
        assert!((m.tracking.rms_e1_second_half[1] - 2.0).abs() < 1e-12);
        assert_eq!(m.tracking.max_abs_e1_second_half, vec![0.3, 2.0]);
        assert!((m.effort.rms_u[0] - 4.0).abs() < 1e-12);
        assert_eq!(m.effort.rms_u[1], 0.0);
        assert_eq!(m.effort.tv_u, vec![0.0, 0.0]);
        assert_eq!(
            m.tracking.rms_e1.len(),
            2,
            "one entry per joint, not MAX_DOF"
        );
    }

    #[test]
    fn rms_of_sine_over_whole_periods_is_amplitude_over_sqrt2() {
        // 10 whole periods of a 1 Hz sine at 1 kHz: mean of sin^2 is exactly 1/2 on the grid.
        let amp = 0.7;
        let mut acc = MetricsAccumulator::new(1, 10.0);
        for k in 0..10_000 {
            let mut r = rec(k, 1e-3, 1);
            r.e1[0] = amp * (2.0 * PI * r.t).sin();
            r.u[0] = r.e1[0];
            acc.push(&r);
        }
        let m = acc.finish();
        let expected = amp / 2f64.sqrt();
        assert!(
            (m.tracking.rms_e1[0] - expected).abs() < 1e-9,
            "{:?}",
            m.tracking
        );
        assert!((m.tracking.rms_e1_second_half[0] - expected).abs() < 1e-9);
        assert!((m.effort.rms_u[0] - expected).abs() < 1e-9);
        assert!((m.tracking.max_abs_e1_second_half[0] - amp).abs() < 1e-6);
    }

    #[test]
    fn second_half_starts_exactly_at_half_duration() {
        // duration 1 s, dt 0.125 s (exact in binary): t = 0.5 belongs to the second half.
        let mut acc = MetricsAccumulator::new(1, 1.0);
        for k in 0..8 {
            let mut r = rec(k, 0.125, 1);
            r.e1[0] = if r.t < 0.5 { 100.0 } else { 1.0 };
            if r.t == 0.5 {
                r.e1[0] = 3.0;
            }
            r.qdd_true[0] = if r.t >= 0.5 { 2.0 } else { 50.0 };
            acc.push(&r);
        }
        let m = acc.finish();
        // Second half: t = 0.5, 0.625, 0.75, 0.875 with e1 = 3, 1, 1, 1.
        let expected = ((9.0 + 3.0) / 4.0f64).sqrt();
        assert_eq!(m.tracking.rms_e1_second_half[0], expected);
        assert_eq!(m.tracking.max_abs_e1_second_half[0], 3.0);
        assert_eq!(m.estimation.rms_dtilde_second_half[0], 2.0);
    }

    #[test]
    fn total_variation_of_sawtooth() {
        // Sawtooth 0,1,2,3,0,1,2,3,...: each period rises by 3 in steps and drops by 3.
        let mut acc = MetricsAccumulator::new(1, 1.0);
        let periods = 25;
        for k in 0..(4 * periods) {
            let mut r = rec(k, 1e-2, 1);
            r.u[0] = (k % 4) as f64;
            acc.push(&r);
        }
        let tv = acc.finish().effort.tv_u[0];
        // 25 rises of 3 plus 24 drops of 3 (the sequence ends on a rise).
        assert_eq!(tv, 3.0 * 25.0 + 3.0 * 24.0);
    }

    #[test]
    fn records_without_estimate_count_for_tracking_only() {
        let mut with = MetricsAccumulator::new(1, 2.0);
        let mut r = CycleRecord::zeroed(0, 1.5, 1);
        r.e1[0] = 2.0;
        r.qdd_true[0] = 1.0;
        with.push(&r);
        r.qdd_true[0] = 100.0;
        with.push_without_estimate(&r);
        let m = with.finish();
        assert_eq!(m.tracking.rms_e1_second_half[0], 2.0);
        assert_eq!(
            m.estimation.rms_dtilde_second_half[0], 1.0,
            "the estimate-less record must not count"
        );
        let mut none = MetricsAccumulator::new(1, 2.0);
        none.push_without_estimate(&r);
        assert!(none.finish().estimation.rms_dtilde_second_half[0].is_nan());
        assert_eq!(none.finish().tracking.rms_e1[0], 2.0);
    }

    /// A controller claiming perfect tracking and a `f0 + B0 u` that zeroes its dtilde:
    /// tracking and estimation are the truth's, the claims group shows the claims and
    /// how far they are from it.
    #[test]
    fn claims_are_reported_apart_from_the_truth() {
        let mut acc = MetricsAccumulator::new(1, 2.0);
        for k in 0..4 {
            let mut r = CycleRecord::zeroed(k, k as f64 * 0.5, 1);
            r.e1[0] = 0.5;
            r.nominal_acc[0] = 1.0;
            r.qdd_true[0] = 1.0;
            r.claimed_e1[0] = 0.0;
            r.claimed_nominal_acc[0] = 3.0;
            acc.push(&r);
        }
        let mut silent = CycleRecord::zeroed(4, 2.0, 1);
        silent.claimed_e1[0] = 100.0;
        acc.push_without_estimate(&silent);
        let m = acc.finish();
        assert_eq!(
            m.tracking.rms_e1_second_half,
            vec![((0.25 + 0.25) / 3.0f64).sqrt()]
        );
        assert_eq!(m.estimation.rms_dtilde_second_half, vec![0.0]);
        let c = &m.controller_claims;
        assert_eq!(c.cycles, 4, "the cycle without telemetry claims nothing");
        assert_eq!(c.rms_e1_second_half, vec![0.0]);
        assert_eq!(c.rms_dtilde_second_half, vec![2.0]);
        assert_eq!(c.max_abs_e1_error, vec![0.5]);
        assert_eq!(c.max_abs_nominal_acc_error, vec![2.0]);
        let mut liar = CycleRecord::zeroed(5, 2.5, 1);
        liar.claimed_e1[0] = f64::NAN;
        acc.push(&liar);
        assert!(acc.finish().controller_claims.max_abs_e1_error[0].is_nan());
        let none = MetricsAccumulator::new(1, 2.0).finish().controller_claims;
        assert_eq!(none.cycles, 0);
        assert!(none.max_abs_e1_error[0].is_nan() && none.rms_e1_second_half[0].is_nan());
    }

    #[test]
    fn no_second_half_records_gives_nan() {
        let mut acc = MetricsAccumulator::new(1, 10.0);
        acc.push(&rec(0, 1e-3, 1));
        let m = acc.finish();
        assert!(m.tracking.rms_e1_second_half[0].is_nan());
        assert!(m.tracking.max_abs_e1_second_half[0].is_nan());
        assert_eq!(m.tracking.rms_e1[0], 0.0);
    }

    #[test]
    fn nonfinite_error_propagates_to_max() {
        let mut acc = MetricsAccumulator::new(1, 0.0);
        for (k, v) in [1.0, f64::NAN, 2.0].into_iter().enumerate() {
            let mut r = rec(k as u64, 1e-3, 1);
            r.e1[0] = v;
            acc.push(&r);
        }
        assert!(acc.finish().tracking.max_abs_e1_second_half[0].is_nan());
    }

    #[test]
    fn same_sequence_gives_bit_identical_metrics() {
        let run = || {
            let mut acc = MetricsAccumulator::new(2, 4.0);
            for k in 0..4000u64 {
                let mut r = rec(k, 1e-3, 2);
                let t = r.t;
                r.e1[0] = 1e-3 * (7.0 * t).sin() + 1e-9 * (k % 7) as f64;
                r.e1[1] = (0.1 * t).exp() * 1e-4;
                r.u[0] = (3.0 * t).cos() + 0.01 * (k % 2) as f64;
                r.u[1] = -(t * t);
                r.qdd_true[0] = 0.2 * (0.5 * t).cos();
                r.nominal_acc[1] = t.sqrt();
                r.dhat[0] = 0.19 * (0.5 * t).cos();
                acc.push(&r);
            }
            acc.finish()
        };
        let bits = |m: &Metrics| -> Vec<u64> {
            [
                &m.tracking.rms_e1,
                &m.tracking.rms_e1_second_half,
                &m.tracking.max_abs_e1_second_half,
                &m.estimation.rms_dtilde_second_half,
                &m.effort.rms_u,
                &m.effort.tv_u,
            ]
            .iter()
            .flat_map(|v| v.iter().map(|x| x.to_bits()))
            .collect()
        };
        let (a, b) = (run(), run());
        assert_eq!(bits(&a), bits(&b));
        assert!(
            bits(&a).iter().all(|&x| x != 0),
            "every metric was computed"
        );
    }

    fn sine(freq: f64, amp: f64, rate: f64, n: usize) -> Vec<f64> {
        (0..n)
            .map(|i| amp * (2.0 * PI * freq * i as f64 / rate).sin())
            .collect()
    }

    #[test]
    fn hf_share_of_low_sine_is_near_zero() {
        let s = hf_share(&sine(5.0, 1.0, 1000.0, 10_000), 1000.0, 20.0);
        assert!(s < 1e-6, "{s}");
    }

    #[test]
    fn hf_share_of_high_sine_is_near_one() {
        let s = hf_share(&sine(100.0, 1.0, 1000.0, 10_000), 1000.0, 20.0);
        assert!(s > 1.0 - 1e-6, "{s}");
    }

    #[test]
    fn hf_share_of_equal_power_mix_is_half() {
        let lo = sine(5.0, 1.0, 1000.0, 10_000);
        let hi = sine(100.0, 1.0, 1000.0, 10_000);
        let mix: Vec<f64> = lo.iter().zip(&hi).map(|(a, b)| a + b + 3.0).collect();
        let s = hf_share(&mix, 1000.0, 20.0);
        assert!((s - 0.5).abs() < 1e-3, "{s}");
    }

    #[test]
    fn hf_share_of_constant_and_degenerate_signals() {
        assert_eq!(hf_share(&[1.234_567; 1000], 1000.0, 20.0), 0.0);
        assert_eq!(hf_share(&[], 1000.0, 20.0), 0.0);
        assert_eq!(hf_share(&[5.0], 1000.0, 20.0), 0.0);
        assert!(hf_share(&[0.0, f64::INFINITY, 1.0], 1000.0, 20.0).is_nan());
    }

    #[test]
    fn hf_share_u_uses_only_records_after_the_start_time() {
        // Joint 0 chatters at 100 Hz only in the first half; joint 1 always at 100 Hz.
        let rate = 1000.0;
        let records: Vec<CycleRecord> = (0..4000u64)
            .map(|k| {
                let mut r = rec(k, 1.0 / rate, 2);
                let hi = (2.0 * PI * 100.0 * r.t).sin();
                let lo = (2.0 * PI * 2.0 * r.t).sin();
                r.u[0] = if r.t < 2.0 { hi } else { lo };
                r.u[1] = hi;
                r
            })
            .collect();
        let s = hf_share_u(&records, rate, 20.0, 2.0);
        assert_eq!(s.len(), 2);
        assert!(s[0] < 1e-4, "{s:?}");
        assert!(s[1] > 0.999, "{s:?}");
    }
}
