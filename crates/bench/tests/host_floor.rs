//! The host's floor with the field's own tools: cyclictest (rt-tests) and stress-ng run
//! for real, the clock-gap probe on both cores. Counts and consistency only, never a
//! latency threshold. Without the tools the tests say why they are skipped, except in
//! CI (`CI` set), which installs them and must run them.

use bench::hog::StressNg;
use bench::host::{cyclictest, cyclictest_version, probe_gaps};
use std::sync::{Mutex, MutexGuard};

static SERIAL: Mutex<()> = Mutex::new(());

fn serial() -> MutexGuard<'static, ()> {
    SERIAL.lock().unwrap_or_else(|e| e.into_inner())
}

/// `Some(reason)` when `tool` is missing here and this is not CI (where it must exist).
fn skip(tool: Result<String, String>) -> Option<String> {
    match tool {
        Ok(_) => None,
        Err(why) if std::env::var_os("CI").is_none() => Some(why),
        Err(why) => panic!("CI must have the tool: {why}"),
    }
}

#[test]
fn cyclictest_counts_every_wakeup_of_both_threads() {
    let _serial = serial();
    if let Some(why) = skip(cyclictest_version()) {
        eprintln!("skipped: {why}");
        return;
    }
    let json = std::env::temp_dir().join(format!("hil-cyclictest-{}.json", std::process::id()));
    // 1 kHz for 1 s on two threads; a deadline of 0 us makes every wake-up "late".
    let all_late = cyclictest(1000, 0, 1, 80, &json).unwrap();
    assert!(json.exists(), "its JSON is kept");
    // One wake-up per period and thread, give or take the start and a loaded machine.
    assert!(
        (1000..=2100).contains(&all_late.wakeups),
        "{} wake-ups",
        all_late.wakeups
    );
    assert_eq!(all_late.later_than_deadline_per_core.len(), 2);
    assert_eq!(
        all_late.later_than_deadline_per_core.iter().sum::<u64>(),
        all_late.later_than_deadline
    );
    assert_eq!(all_late.later_than_deadline, all_late.wakeups);
    assert!(
        all_late.p50_us <= all_late.p99_us
            && all_late.p99_us <= all_late.p999_us
            && all_late.p999_us <= all_late.max_us,
        "{all_late:?}"
    );
    // With a deadline of a whole second no wake-up is late.
    let none_late = cyclictest(1000, 1_000_000, 1, 80, &json).unwrap();
    std::fs::remove_file(&json).unwrap();
    assert_eq!(none_late.later_than_deadline, 0, "{none_late:?}");
}

#[test]
fn the_gap_probe_reads_the_clock_on_both_cores() {
    let _serial = serial();
    let probe = probe_gaps(0.3, 1000, 80).unwrap();
    assert_eq!(probe.cores.len(), 2);
    for core in &probe.cores {
        assert!(core.reads > 10_000, "{core:?}");
        assert!(core.gaps_over_deadline <= core.gaps_over_stall, "{core:?}");
        assert!(core.longest_gap_us >= 0.0);
        // It rests a tenth of the time (no real-time throttling), and the rests are not gaps.
        assert!(core.spun_s > 0.1 && core.spun_s <= 0.3, "{core:?}");
        let shares: Vec<f64> = core.pause_share.iter().map(|p| p.1).collect();
        assert!(!shares.is_empty() && shares.iter().all(|s| (0.0..=1.0).contains(s)));
        assert!(shares.windows(2).all(|w| w[0] >= w[1]), "{shares:?}");
    }
    assert!(probe.longest_gap_us() >= probe.cores[0].longest_gap_us);
}

#[test]
fn stress_ng_dies_with_its_handle() {
    let _serial = serial();
    if let Some(why) = skip(StressNg::version()) {
        eprintln!("skipped: {why}");
        return;
    }
    let stress = StressNg::start(1, 30).unwrap();
    let group = stress.process_group() as libc::pid_t;
    // SAFETY: signal 0 only checks that the group exists.
    assert_eq!(unsafe { libc::kill(-group, 0) }, 0, "its workers run");
    drop(stress);
    // Workers reaped by init may linger an instant after the group's leader is gone.
    let gone = (0..100).any(|_| {
        std::thread::sleep(std::time::Duration::from_millis(20));
        // SAFETY: as above.
        (unsafe { libc::kill(-group, 0) }) != 0
    });
    assert!(gone, "stress-ng's process group survived its handle");
}
