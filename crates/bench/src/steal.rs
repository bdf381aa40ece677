//! The host's own account of the time it took from the loop's cores: each core's steal
//! time, which a guest kernel on a paravirtual clock (KVM, Xen, Hyper-V) keeps in
//! `/proc/stat` as time its vCPU wanted to run and the hypervisor ran something else.
//!
//! cyclictest and the probe measure the host before and after a run; steal time is
//! read across the run itself at no cost to it, so it tells a window in which the host
//! took more from the loop than it took from cyclictest beside it. Its unit is the
//! kernel's clock tick (`USER_HZ`, 10 ms): a window's total is exact to a tick per core.

use serde::Serialize;
use std::path::Path;

/// Below this much steal in cyclictest's windows (both cores, ms) its deadlines passed
/// per stolen ms are too few ticks to scale by.
pub const MIN_STEAL_MS: f64 = 50.0;

/// Each of `cores`' steal time so far (ms), from a `/proc/stat` under `root` (`/` on a
/// live system); `None` if it cannot be read or lacks a core or the steal field.
pub fn read_ms(root: &Path, cores: &[usize]) -> Option<Vec<f64>> {
    let stat = std::fs::read_to_string(root.join("proc/stat")).ok()?;
    let ms_per_tick = 1e3 / user_hz();
    cores
        .iter()
        .map(|core| {
            let label = format!("cpu{core}");
            let line = stat
                .lines()
                .find(|l| l.split_whitespace().next() == Some(label.as_str()))?;
            // cpuN user nice system idle iowait irq softirq steal ...
            let ticks: f64 = line.split_whitespace().nth(8)?.parse().ok()?;
            Some(ticks * ms_per_tick)
        })
        .collect()
}

fn user_hz() -> f64 {
    // SAFETY: sysconf only reads a constant of the running kernel.
    let hz = unsafe { libc::sysconf(libc::_SC_CLK_TCK) };
    if hz > 0 { hz as f64 } else { 100.0 }
}

/// Steal time read at the start of a window.
#[derive(Debug, Clone)]
pub struct StealMark(Option<Vec<f64>>);

impl StealMark {
    pub fn now() -> StealMark {
        StealMark(read_ms(Path::new("/"), &crate::host::CORES))
    }

    /// The steal since then, the loop's cores summed (ms); `None` if unreadable.
    pub fn ms(&self) -> Option<f64> {
        let now = StealMark::now().0?;
        let then = self.0.as_ref()?;
        Some(now.iter().zip(then).map(|(n, t)| (n - t).max(0.0)).sum())
    }
}

/// The host's steal from the loop's cores during a run and during cyclictest's windows
/// beside it (both cores summed, ms).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct StealTime {
    pub run_ms: f64,
    pub cyclictest_ms: f64,
}

impl StealTime {
    /// From the three windows' readings; `None` if any was unreadable.
    pub fn from_windows(
        run: Option<f64>,
        before: Option<f64>,
        after: Option<f64>,
    ) -> Option<StealTime> {
        Some(StealTime {
            run_ms: run?,
            cyclictest_ms: before? + after?,
        })
    }

    /// `count`, measured over cyclictest's windows, scaled to the steal of the run's own
    /// window: what cyclictest would have counted had the host taken as much from it as
    /// it took from the loop. `None` when cyclictest's windows saw too little steal.
    pub fn scale(&self, count: u64) -> Option<f64> {
        (self.cyclictest_ms >= MIN_STEAL_MS)
            .then(|| count as f64 * self.run_ms / self.cyclictest_ms)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tree(stat: &str) -> std::path::PathBuf {
        crate::fake_root(&[("proc/stat", stat)])
    }

    #[test]
    fn reads_each_cores_steal_field_in_ms() {
        let dir = tree(
            "cpu  10 0 10 10 0 0 0 99 0 0\n\
             cpu0 1 2 3 4 5 6 7 13 0 0\n\
             cpu1 1 2 3 4 5 6 7 5 0 0\n\
             intr 1 2 3\n",
        );
        let ms_per_tick = 1e3 / user_hz();
        assert_eq!(
            read_ms(&dir, &[1, 0]),
            Some(vec![5.0 * ms_per_tick, 13.0 * ms_per_tick])
        );
    }

    #[test]
    fn a_missing_core_or_field_or_file_reads_as_none() {
        let dir = tree("cpu0 1 2 3 4 5 6 7 13\ncpu1 1 2 3 4\n");
        assert_eq!(read_ms(&dir, &[2]), None);
        assert_eq!(read_ms(&dir, &[1]), None, "no steal field");
        assert!(read_ms(&dir, &[0]).is_some());
        assert_eq!(read_ms(&crate::fake_root(&[]), &[0]), None);
    }

    #[test]
    fn this_hosts_steal_is_read_per_core_and_never_runs_backwards() {
        // Every Linux since 2.6.11 writes the steal field, in a VM or not.
        let first = read_ms(Path::new("/"), &crate::host::CORES).expect("/proc/stat steal");
        assert_eq!(first.len(), crate::host::CORES.len());
        let second = read_ms(Path::new("/"), &crate::host::CORES).unwrap();
        assert!(
            first.iter().zip(&second).all(|(a, b)| a <= b),
            "{first:?} {second:?}"
        );
        assert!(StealMark::now().ms().is_some());
    }

    #[test]
    fn counts_scale_with_the_runs_steal_and_not_from_too_little() {
        let s = StealTime::from_windows(Some(300.0), Some(100.0), Some(50.0)).unwrap();
        assert_eq!(s.cyclictest_ms, 150.0);
        assert_eq!(s.scale(60), Some(120.0));
        let quiet = StealTime::from_windows(Some(300.0), Some(20.0), Some(20.0)).unwrap();
        assert_eq!(quiet.scale(60), None);
        assert_eq!(StealTime::from_windows(None, Some(1.0), Some(1.0)), None);
    }
}
