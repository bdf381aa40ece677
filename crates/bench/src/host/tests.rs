//! cyclictest's summary, the probe's counts, the pause floor and the window.

use super::cyclictest::{CyclictestJson, CyclictestThread, summarise};
use super::gap_probe::count_gaps;
use super::*;
use crate::steal::StealTime;
use std::cell::Cell;

/// (cycles, max us, histogram bins as (us, count)) of one cyclictest thread.
type Thread<'a> = (u64, u64, &'a [(u64, u64)]);

fn json(threads: &[Thread]) -> CyclictestJson {
    CyclictestJson {
        thread: threads
            .iter()
            .enumerate()
            .map(|(i, &(cycles, max, bins))| {
                (
                    i.to_string(),
                    CyclictestThread {
                        cycles,
                        max,
                        histogram: bins.iter().map(|&(us, n)| (us.to_string(), n)).collect(),
                    },
                )
            })
            .collect(),
    }
}

#[test]
fn wakeups_later_than_the_deadline_include_overflows_and_both_threads() {
    // Thread 0: 997 at 20 us, 2 at 1500 us, 1 overflow (max 12 ms).
    // Thread 1: 999 at 30 us, 1 at 999 us (not later than a 1000 us deadline).
    let j = json(&[
        (1000, 12_000, &[(20, 997), (1500, 2)]),
        (1000, 999, &[(30, 999), (999, 1)]),
    ]);
    // A deadline past the histogram's end (10 ms) and past thread 0's max: the
    // overflow was no later than 12 ms, so nothing is later than 20 ms.
    let past_the_end = summarise(&j, 1000, 20_000, 10, 80, String::new());
    assert_eq!(past_the_end.later_than_deadline_per_core, vec![0, 0]);
    assert_eq!(past_the_end.deadlines_passed, 0);
    let r = summarise(&j, 1000, 1000, 10, 80, String::new());
    // The two at 1500 us passed one deadline each; the overflow, counted at the
    // histogram's end (10 ms), nine.
    assert_eq!(r.deadlines_passed, 2 + 9);
    assert_eq!(r.wakeups, 2000);
    assert_eq!(r.later_than_deadline_per_core, vec![3, 0]);
    assert_eq!(r.later_than_deadline, 3);
    // Rank 1000 of 2000 is past thread 0's 997 wake-ups at 20 us.
    assert_eq!((r.p50_us, r.max_us), (30.0, 12_000.0));
    // Rank 1998 of 2000 is in the 1500 us bin; rank 2000 the overflow at max.
    assert_eq!(r.p999_us, 1500.0);
    assert_eq!(r.p99_us, 30.0);
}

#[test]
fn the_window_expects_both_halves_and_nothing_when_one_is_missing() {
    let run = |later| {
        summarise(
            &json(&[(10, 5, &[(5, 10 - later), (2000, later)])]),
            1000,
            1000,
            5,
            80,
            String::new(),
        )
    };
    let probe = GapProbe {
        duration_s: 2.0,
        priority: 80,
        deadline_us: 1000,
        stall_us: STALL_US,
        cores: vec![],
        periodic_stalls: None,
    };
    let mut w = HostWindow {
        cyclictest_before: Measured::Measured(run(2)),
        cyclictest_after: Measured::Measured(run(3)),
        probe_before: probe.clone(),
        probe_after: probe,
        steal: StealTime::from_windows(Some(120.0), Some(40.0), Some(20.0)),
    };
    assert_eq!(w.misses_expected(), Some(5));
    // The host took twice as much during the run as beside it: twice the deadlines.
    let e = HostFloor::default().with_window(&w, 10.0);
    let passed = w.deadlines_passed().unwrap();
    assert_eq!(e.deadlines_at_run_steal, Some(2.0 * passed as f64));
    w.steal = None;
    assert_eq!(
        HostFloor::default()
            .with_window(&w, 10.0)
            .deadlines_at_run_steal,
        None
    );
    w.cyclictest_after = Measured::NotMeasured {
        not_measured: INSTALL_HINT.into(),
    };
    assert_eq!(w.misses_expected(), None);
}

#[test]
fn the_probe_counts_gaps_by_threshold() {
    // A clock read every 20 ns for 10 ms, with a 60 us, a 150 us and a 3 ms jump, and
    // a rest of 2 ms after every spin window (not a gap).
    let jumps = [(1_000, 60_000), (2_000, 150_000), (3_000, 3_000_000)];
    let (t, mut i) = (Cell::new(0u64), 0u64);
    let clock = || {
        i += 1;
        t.set(t.get() + jumps.iter().find(|j| j.0 == i).map_or(20, |j| j.1));
        t.get()
    };
    let rest = || t.set(t.get() + 2_000_000);
    let g = count_gaps(clock, rest, 10_000_000, 100_000, 0, String::new());
    assert_eq!(
        (g.gaps_over_stall, g.gaps_over_deadline, g.gaps_over_1ms),
        (3, 2, 1)
    );
    assert_eq!(g.longest_gap_us, 3_000.0);
    assert!(g.reads > 50_000);
    // Spin windows of 0.9 ms (one of them 3 ms longer) and rests of 2 ms in 10 ms.
    assert!(g.spun_s > 0.0035 && g.spun_s < 0.006, "{}", g.spun_s);
}

#[test]
fn the_pause_share_is_the_pause_left_at_a_random_instant() {
    // One 100 us pause among 20 ns reads.
    let (t, mut i) = (Cell::new(0u64), 0u64);
    let clock = || {
        i += 1;
        t.set(t.get() + if i == 5_000 { 100_000 } else { 20 });
        t.get()
    };
    let g = count_gaps(clock, || {}, 5_000_000, 1_000_000, 0, String::new());
    let spun_ns = g.spun_s * 1e9;
    let share = |x: f64| g.pause_share.iter().find(|p| p.0 == x).unwrap().1;
    assert!((share(1.0) - 99_000.0 / spun_ns).abs() < 1e-12);
    assert!((share(50.0) - 50_000.0 / spun_ns).abs() < 1e-12);
    assert_eq!(share(100.0), 0.0);
    assert_eq!(share(10_000.0), 0.0);
}

#[test]
fn the_pause_floor_is_where_the_tail_share_is_left() {
    let core = vec![(10.0, 0.02), (20.0, 0.01), (30.0, 0.0)];
    let floor = PauseFloor::from_shares(&[core.clone(), core]).unwrap();
    // Together, the pauses are one core's; independent, either hop waits (twice the share).
    assert_eq!(floor.p99_together_us, Some(20.0));
    assert_eq!(floor.p99_independent_us, Some(25.0));
    assert!((floor.p999_together_us.unwrap() - 29.0).abs() < 1e-9);
    assert!((floor.p999_independent_us.unwrap() - 29.5).abs() < 1e-9);
    // A host that never pauses puts no floor; one paused beyond the grid, none known.
    let calm = PauseFloor::from_shares(&[vec![(1.0, 0.0), (2.0, 0.0)]]).unwrap();
    assert_eq!(calm.p99_independent_us, Some(0.0));
    let stuck = PauseFloor::from_shares(&[vec![(1.0, 0.5), (2.0, 0.5)]]).unwrap();
    assert_eq!(stuck.p999_together_us, None);
    assert_eq!(PauseFloor::from_shares(&[]), None);
}

#[test]
fn the_probe_reports_every_core() {
    let p = probe_gaps(0.02, 1000, 1).unwrap();
    assert_eq!(p.cores.iter().map(|c| c.cpu).collect::<Vec<_>>(), CORES);
    assert!(p.cores.iter().all(|c| c.reads > 1000));
}
