//! The floor the host's pauses put under the loop's round-trip tail.

use super::gap_probe::PAUSE_GRID_US;
use serde::Serialize;

/// The latency the host's pauses alone add to a round trip of two hops, one landing on
/// each core at a random instant, at p99 and p99.9 (us). Each is a range: `together`
/// if the host pauses both cores at once (one pause delays the round trip once),
/// `independent` if it pauses each on its own (either hop may wait).
/// `None`: beyond the probe's longest pause length (10 ms), e.g. a stall of the whole
/// window.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct PauseFloor {
    pub p99_together_us: Option<f64>,
    pub p99_independent_us: Option<f64>,
    pub p999_together_us: Option<f64>,
    pub p999_independent_us: Option<f64>,
}

impl PauseFloor {
    /// The p99 range as the tables print it (`> 10000` beyond the probe's grid).
    pub fn p99_range(&self) -> String {
        let us = |x: Option<f64>| match x {
            Some(x) if x >= 100.0 => format!("{x:.0}"),
            Some(x) => format!("{x:.2}"),
            None => format!("> {:.0}", PAUSE_GRID_US[PAUSE_GRID_US.len() - 1]),
        };
        format!(
            "{}-{}",
            us(self.p99_together_us),
            us(self.p99_independent_us)
        )
    }

    /// From each core's pause share (the same grid on every core).
    pub fn from_shares(cores: &[Vec<(f64, f64)>]) -> Option<PauseFloor> {
        let first = cores.first()?;
        let combined = |combine: fn(f64, f64) -> f64| -> Vec<(f64, f64)> {
            first
                .iter()
                .enumerate()
                .map(|(i, &(x, _))| {
                    let share = cores.iter().map(|c| c.get(i).map_or(0.0, |p| p.1));
                    (x, share.fold(0.0, combine).min(1.0))
                })
                .collect()
        };
        let (together, independent) = (combined(f64::max), combined(|a, b| a + b));
        Some(PauseFloor {
            p99_together_us: exceeded_by(&together, 0.01),
            p99_independent_us: exceeded_by(&independent, 0.01),
            p999_together_us: exceeded_by(&together, 0.001),
            p999_independent_us: exceeded_by(&independent, 0.001),
        })
    }
}

/// The smallest pause `x` (us) that only a `tail` share of instants wait longer than, by
/// linear interpolation on `share` (non-increasing in `x`); 0 if even the first point is
/// within the tail, `None` if no point is.
fn exceeded_by(share: &[(f64, f64)], tail: f64) -> Option<f64> {
    let i = share.iter().position(|&(_, s)| s <= tail)?;
    if i == 0 {
        return Some(0.0);
    }
    let ((x0, s0), (x1, s1)) = (share[i - 1], share[i]);
    Some(x0 + (s0 - tail) / (s0 - s1) * (x1 - x0))
}
