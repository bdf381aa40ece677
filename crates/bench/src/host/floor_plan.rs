//! How the host's floor is measured around each run: cyclictest, the probe and the
//! steal time, before, during and after it.

use super::{CyclictestRun, HostWindow, Measured, cyclictest, probe_gaps};
use crate::steal::{self, StealTime};
use anyhow::{Context, Result};
use std::path::Path;

/// How the floor is measured around each run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FloorPlan {
    /// The run's duration: cyclictest runs half of it before and half after.
    pub run_s: f64,
    /// The probe's window before and after.
    pub probe_s: f64,
    pub priority: i32,
}

impl FloorPlan {
    pub fn for_run(run_s: f64, priority: i32) -> FloorPlan {
        FloorPlan {
            run_s,
            probe_s: (run_s / 4.0).clamp(1.0, 5.0),
            priority,
        }
    }

    fn cyclictest(&self, period_us: u64, dir: &Path, which: &str) -> Measured<CyclictestRun> {
        let half = (self.run_s / 2.0).round().max(1.0) as u64;
        let json = dir.join(format!("cyclictest-{which}.json"));
        match cyclictest(period_us, period_us, half, self.priority, &json) {
            Ok(run) => Measured::Measured(run),
            Err(e) => {
                let reason = format!("{e:#}");
                crate::progress(&format!("bench: host floor not measured: {reason}"));
                Measured::NotMeasured {
                    not_measured: reason,
                }
            }
        }
    }

    /// Measures the floor around `run`, a real-time run of the loop at `rate_hz` whose
    /// files go to `dir` (created if missing).
    pub fn measure<T>(
        &self,
        rate_hz: f64,
        dir: &Path,
        run: impl FnOnce() -> Result<T>,
    ) -> Result<(T, HostWindow)> {
        let period_us = (1e6 / rate_hz).round().max(1.0) as u64;
        let host_dir = dir.join("host");
        std::fs::create_dir_all(&host_dir)
            .with_context(|| format!("cannot create {}", host_dir.display()))?;
        let since = steal::StealMark::now();
        let cyclictest_before = self.cyclictest(period_us, &host_dir, "before");
        let steal_before = since.ms();
        let probe_before = probe_gaps(self.probe_s, period_us, self.priority)?;
        let since = steal::StealMark::now();
        let result = run()?;
        let steal_run = since.ms();
        let probe_after = probe_gaps(self.probe_s, period_us, self.priority)?;
        let since = steal::StealMark::now();
        let cyclictest_after = self.cyclictest(period_us, &host_dir, "after");
        let steal_after = since.ms();
        let window = HostWindow {
            cyclictest_before,
            cyclictest_after,
            probe_before,
            probe_after,
            steal: StealTime::from_windows(steal_run, steal_before, steal_after),
        };
        runtime::reports::write_json(&host_dir.join("host.json"), &window)?;
        Ok((result, window))
    }
}
