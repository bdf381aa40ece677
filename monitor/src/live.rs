//! The monitor's one-line live status.

use std::fmt::Write;

/// One line of progress, e.g.
/// `t  12.3/40.0 s  |e1| 1.2e-4 3.4e-5  p99 5.1 us  misses 0  lost 0`.
/// `abs_e1` is the current |e1| per joint; `latency_p99_us` is None in lockstep or
/// in-process runs (shown as `-`); `lost` counts the samples lost in transport and the
/// cycles the recording does not hold; `recording_stopped` (the recording's writer
/// failed) ends the line with `RECORDING STOPPED`.
pub fn status_line(
    t: f64,
    duration: f64,
    abs_e1: &[f64],
    latency_p99_us: Option<f64>,
    misses: u64,
    lost: u64,
    recording_stopped: bool,
) -> String {
    let mut s = String::with_capacity(96);
    let _ = write!(s, "t {t:5.1}/{duration:.1} s  |e1|");
    for e in abs_e1 {
        let _ = write!(s, " {e:.1e}");
    }
    match latency_p99_us {
        Some(p) => {
            let _ = write!(s, "  p99 {p:.1} us");
        }
        None => s.push_str("  p99 - us"),
    }
    let _ = write!(s, "  misses {misses}  lost {lost}");
    if recording_stopped {
        s.push_str("  RECORDING STOPPED");
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn status_line_shows_every_field() {
        let s = status_line(12.34, 40.0, &[1.23e-4, 3.4e-5], Some(5.12), 3, 7, false);
        assert_eq!(
            s,
            "t  12.3/40.0 s  |e1| 1.2e-4 3.4e-5  p99 5.1 us  misses 3  lost 7"
        );
        let stopped = status_line(1.0, 4.0, &[0.5], None, 0, 9, true);
        assert!(stopped.ends_with("lost 9  RECORDING STOPPED"), "{stopped}");
    }

    #[test]
    fn status_line_without_latency() {
        let s = status_line(0.0, 20.0, &[0.5], None, 0, 0, false);
        assert_eq!(s, "t   0.0/20.0 s  |e1| 5.0e-1  p99 - us  misses 0  lost 0");
    }
}
