//! The records a run's figures are drawn from when not every record is kept: every
//! `stride`-th cycle, the stride set from the cycles the run should have and doubled
//! whenever the sample outgrows its bound. It is a function of the cycle numbers
//! alone, so the live monitor and a report from the recording keep the same records,
//! and its size does not grow with the length of the run.

use crate::record::CycleRecord;

/// Points a sample aims at (the figures decimate further when they draw).
pub const FIGURE_POINTS: u64 = 20_000;

#[derive(Debug, Clone)]
pub struct FigureSample {
    stride: u64,
    /// The stride doubles when this many records are kept (`None`: every record is
    /// kept).
    bound: Option<usize>,
    records: Vec<CycleRecord>,
}

impl FigureSample {
    /// About [`FIGURE_POINTS`] records of a run of `cycles`, at most twice that whatever
    /// the run turns out to hold.
    pub fn for_run(cycles: u64) -> Self {
        FigureSample {
            stride: (cycles / FIGURE_POINTS).max(1),
            bound: Some(2 * FIGURE_POINTS as usize),
            records: Vec::new(),
        }
    }

    /// Every record (a run that returns them all).
    pub fn every() -> Self {
        FigureSample {
            stride: 1,
            bound: None,
            records: Vec::new(),
        }
    }

    /// Offers a record (records come in cycle order).
    pub fn push(&mut self, r: &CycleRecord) {
        if !r.cycle.is_multiple_of(self.stride) {
            return;
        }
        self.records.push(*r);
        if self.bound.is_some_and(|b| self.records.len() >= b) {
            self.stride *= 2;
            let stride = self.stride;
            self.records.retain(|r| r.cycle.is_multiple_of(stride));
        }
    }

    pub fn records(&self) -> &[CycleRecord] {
        &self.records
    }

    pub fn into_records(self) -> Vec<CycleRecord> {
        self.records
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_sample_stays_bounded_and_evenly_spaced_whatever_the_run_holds() {
        // Planned for 1000 cycles (every cycle kept), given 10x more.
        let mut s = FigureSample::for_run(1000);
        for k in 0..10 * 2 * FIGURE_POINTS {
            s.push(&CycleRecord::zeroed(k, k as f64, 1));
        }
        let kept = s.records();
        assert!(kept.len() < 2 * FIGURE_POINTS as usize, "{}", kept.len());
        assert!(kept.len() >= FIGURE_POINTS as usize / 2, "{}", kept.len());
        let step = kept[1].cycle - kept[0].cycle;
        assert!(kept.windows(2).all(|w| w[1].cycle - w[0].cycle == step));
        let mut all = FigureSample::every();
        for k in 0..5 {
            all.push(&CycleRecord::zeroed(k, 0.0, 1));
        }
        assert_eq!(all.records().len(), 5);
    }
}
