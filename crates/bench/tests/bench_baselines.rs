//! The latency baselines and the control loop over each transport run end to end with
//! real peer processes (the `bench-peer` binary). Each test starts processes pinned to cores 0 and 1,
//! so they are serialised: overlapping real-time measurements on two cores would only
//! measure each other. No wall-clock thresholds: only counts, order and cleanup.

use bench::loops::{LoopResult, LoopSpec};
use bench::{LatencyResult, RawWait, floor, hog, iceoryx_raw, loops, uds};
use runtime::wait::WaitStrategy;
use std::path::{Path, PathBuf};
use std::sync::{Mutex, MutexGuard};

const N: usize = 2_000;

static SERIAL: Mutex<()> = Mutex::new(());

fn serial() -> MutexGuard<'static, ()> {
    bench::peer::set_peer_executable(env!("CARGO_BIN_EXE_bench-peer"));
    // A failed test poisons the lock; the others still run, one at a time.
    SERIAL.lock().unwrap_or_else(|e| e.into_inner())
}

fn scenario() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/two_link.toml")
}

/// In real time both sides of a transport's loop are scheduled as `hil run` schedules
/// them: the plant SCHED_FIFO 80, the controller 79 (or say why the OS refused).
fn assert_scheduled_as_a_run(r: &LatencyResult) {
    let (plant, controller) = r.pinned.split_once("; ").expect("two sides");
    for (side, fifo) in [(plant, "SCHED_FIFO 80"), (controller, "SCHED_FIFO 79")] {
        assert!(
            side.ends_with(fifo) || side.contains("refused"),
            "{}: {}",
            r.name,
            r.pinned
        );
    }
}

fn assert_ordered(r: &LatencyResult, samples: u64) {
    assert_eq!(r.samples, samples, "{}: samples", r.name);
    assert!(
        0.0 < r.p50_us
            && r.p50_us <= r.p99_us
            && r.p99_us <= r.p999_us
            && r.p999_us <= r.p9999_us
            && r.p9999_us <= r.max_us,
        "{}: percentiles out of order: {r:?}",
        r.name
    );
    assert!(
        r.curve
            .windows(2)
            .all(|w| w[0].0 < w[1].0 && w[0].1 <= w[1].1),
        "{}: curve not monotonic: {:?}",
        r.name,
        r.curve
    );
    assert!(r.pinned.contains("parent:") && r.pinned.contains("peer:"));
    if runtime::realtime::online_cpus() >= 2 {
        assert_eq!(r.pinned, "parent: cpu 0; peer: cpu 1", "{}", r.name);
    }
}

/// Entries of `dir` (recursively) whose name contains `needle`.
fn leftovers(dir: &Path, needle: &str) -> Vec<PathBuf> {
    let mut found = Vec::new();
    let Ok(entries) = std::fs::read_dir(dir) else {
        return found;
    };
    for entry in entries.flatten() {
        let path = entry.path();
        if entry.file_name().to_string_lossy().contains(needle) {
            found.push(path.clone());
        }
        if entry.file_type().is_ok_and(|t| t.is_dir()) {
            found.extend(leftovers(&path, needle));
        }
    }
    found
}

fn ours(prefix: &str) -> String {
    format!("{prefix}{}-", std::process::id())
}

/// A loop at 1 kHz for `duration_s`, paced by the clock or in lockstep.
fn at_1khz(duration_s: f64, realtime: bool) -> LoopSpec {
    LoopSpec {
        rate_hz: 1000.0,
        duration_s,
        realtime,
    }
}

/// A real-time loop ran `ticks` cycles at 1 kHz, each on time or counted as missed,
/// paced by the clock, and scheduled as `hil run` schedules its processes.
fn assert_one_cycle_per_tick(r: &LoopResult, ticks: u64) {
    assert!(r.realtime);
    assert_eq!(r.cycles, ticks);
    assert_eq!(r.on_time + r.misses, r.cycles);
    assert!(r.on_time > 0, "no torque arrived in time: {r:?}");
    assert_eq!(r.latency.samples, r.on_time);
    // Ticks of 1 ms: the last one comes a period before the run's end at the soonest.
    let paced_s = (ticks - 1) as f64 / 1000.0;
    assert!(r.wall_s >= paced_s, "wall {} s", r.wall_s);
    assert_scheduled_as_a_run(&r.latency);
}

/// The Unix-socket measurements removed their socket directories.
fn assert_no_socket_dir_left() {
    assert_eq!(
        leftovers(&std::env::temp_dir(), &ours(uds::DIR_PREFIX)),
        Vec::<PathBuf>::new()
    );
}

#[test]
fn floor_records_every_round_trip_in_order_and_removes_its_file() {
    let _serial = serial();
    let r = floor::measure(N).unwrap();
    assert_ordered(&r, N as u64);
    assert_eq!(r.name, "floor");
    assert_eq!(
        leftovers(Path::new("/dev/shm"), &ours(floor::SHM_PREFIX)),
        Vec::<PathBuf>::new()
    );
}

#[test]
fn iceoryx_spin_and_event_record_every_round_trip_and_leave_no_files() {
    let _serial = serial();
    for wait in [RawWait::Spin, RawWait::Event] {
        let r = iceoryx_raw::measure(N, wait).unwrap();
        assert_ordered(&r, N as u64);
        assert_eq!(r.name, format!("iceoryx2-{}", wait.as_str()));
    }
    let needle = ours(iceoryx_raw::RUN_ID_PREFIX);
    for dir in ["/dev/shm", "/tmp/iceoryx2"] {
        assert_eq!(
            leftovers(Path::new(dir), &needle),
            Vec::<PathBuf>::new(),
            "{dir}"
        );
    }
}

#[test]
fn uds_records_every_round_trip_and_removes_its_socket_dir() {
    let _serial = serial();
    let r = uds::measure(N).unwrap();
    assert_ordered(&r, N as u64);
    assert_no_socket_dir_left();
}

#[test]
fn uds_control_loop_in_lockstep_runs_exactly_the_requested_cycles() {
    let _serial = serial();
    // 1.5 s of simulated time: 1500 cycles, as fast as the round trips allow.
    let r = loops::over_uds(&scenario(), "smdob", at_1khz(1.5, false)).unwrap();
    assert_eq!((r.cycles, r.on_time, r.misses), (1500, 1500, 0));
    assert!(!r.realtime && !r.safe_stop);
    assert_ordered(&r.latency, 1500);
    assert!(r.cycles_per_s > 0.0 && r.cycles_per_s.is_finite());
    assert!(r.plant_cpu_share > 0.0 && r.controller_cpu_share > 0.0);
    assert_no_socket_dir_left();
}

#[test]
fn uds_control_loop_in_realtime_runs_one_cycle_per_tick_with_latency() {
    let _serial = serial();
    let r = loops::over_uds(&scenario(), "smdob", at_1khz(0.5, true)).unwrap();
    assert_one_cycle_per_tick(&r, 500);
    assert!(r.latency.p50_us > 0.0 && r.latency.p50_us <= r.latency.max_us);
    assert!(r.plant_cpu_share > 0.0 && r.controller_cpu_share > 0.0);
    assert_no_socket_dir_left();
}

#[test]
fn uds_control_loop_rejects_an_unknown_controller_before_starting_a_peer() {
    let _serial = serial();
    let e = loops::over_uds(&scenario(), "no-such-observer", at_1khz(0.1, false)).unwrap_err();
    assert!(format!("{e:#}").contains("no-such-observer"), "{e:#}");
}

#[test]
fn thread_control_loop_runs_one_cycle_per_tick_and_lockstep_runs_them_all() {
    let _serial = serial();
    let r = loops::over_local(
        &scenario(),
        "smdob",
        at_1khz(0.5, true),
        WaitStrategy::Hybrid,
    )
    .unwrap();
    assert_eq!(r.transport, "iceoryx2-local");
    assert_one_cycle_per_tick(&r, 500);
    let r = loops::over_local(
        &scenario(),
        "smdob",
        at_1khz(1.5, false),
        WaitStrategy::Hybrid,
    )
    .unwrap();
    assert_eq!((r.cycles, r.on_time, r.misses), (1500, 1500, 0));
    assert!(r.cycles_per_s > 0.0 && r.controller_cpu_share > 0.0);
}

#[test]
fn hog_processes_run_until_dropped_and_are_reaped() {
    let _serial = serial();
    let mut hog = hog::Hog::start(2).unwrap();
    assert_eq!(hog.processes(), 2);
    std::thread::sleep(std::time::Duration::from_millis(50));
    assert_eq!(hog.running(), 2);
    let pids = hog.pids();
    drop(hog);
    for pid in pids {
        assert!(
            !Path::new(&format!("/proc/{pid}")).exists(),
            "hog {pid} survived its drop"
        );
    }
}
