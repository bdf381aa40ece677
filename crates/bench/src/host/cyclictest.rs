//! cyclictest (rt-tests) on the loop's cores: its wake-ups later than the loop's
//! deadline, and the deadlines those late wake-ups passed.

use super::CORES;
use crate::check_interrupted;
use anyhow::{Context, Result, bail};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// Histogram range of cyclictest (us): longer wake-ups are counted as overflows.
const HISTOGRAM_US: u64 = 10_000;
/// How to get cyclictest, for the "not measured" rows.
pub const INSTALL_HINT: &str =
    "cyclictest not found: install rt-tests (Debian/Ubuntu: apt-get install rt-tests)";

/// One cyclictest window: both threads' wake-up latencies.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CyclictestRun {
    pub interval_us: u64,
    pub duration_s: u64,
    pub priority: i32,
    /// Wake-ups, both threads.
    pub wakeups: u64,
    pub p50_us: f64,
    pub p99_us: f64,
    pub p999_us: f64,
    pub max_us: f64,
    /// The loop's deadline after its tick (us).
    pub deadline_us: u64,
    /// Wake-ups later than the deadline, both threads summed.
    pub later_than_deadline: u64,
    /// The same for each thread, in core order.
    pub later_than_deadline_per_core: Vec<u64>,
    /// The periods whose deadline those wake-ups passed, both threads summed: a wake-up
    /// 62 ms late at 1 kHz passed 62 deadlines, which a loop that runs every period
    /// (the plant does) misses one by one, while cyclictest skips the missed periods and
    /// counts one late wake-up. Wake-ups beyond the histogram count as at its end (a
    /// lower bound).
    pub deadlines_passed: u64,
    pub command: String,
}

/// Whether cyclictest can be run, and its version line.
pub fn cyclictest_version() -> Result<String, String> {
    match Command::new("cyclictest")
        .arg("--help")
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .output()
    {
        Ok(out) => {
            let text = String::from_utf8_lossy(&out.stdout).to_string()
                + &String::from_utf8_lossy(&out.stderr);
            Ok(text
                .lines()
                .find(|l| l.contains("cyclictest V"))
                .unwrap_or("cyclictest")
                .trim()
                .to_string())
        }
        Err(_) => Err(INSTALL_HINT.to_string()),
    }
}

/// cyclictest's `--json` output, the parts read here.
#[derive(Debug, Deserialize)]
pub(super) struct CyclictestJson {
    pub(super) thread: BTreeMap<String, CyclictestThread>,
}

#[derive(Debug, Deserialize)]
pub(super) struct CyclictestThread {
    pub(super) cycles: u64,
    pub(super) max: u64,
    /// Latency (us, as a string) -> wake-ups; empty bins left out.
    pub(super) histogram: BTreeMap<String, u64>,
}

/// Runs cyclictest on [`CORES`] for `duration_s` at `interval_us`, writing its JSON to
/// `json_path`, and counts wake-ups later than `deadline_us`.
pub fn cyclictest(
    interval_us: u64,
    deadline_us: u64,
    duration_s: u64,
    priority: i32,
    json_path: &Path,
) -> Result<CyclictestRun> {
    let cores = CORES.map(|c| c.to_string()).join(",");
    let args = [
        "-m".to_string(),
        "-q".into(),
        format!("-p{priority}"),
        format!("-t{}", CORES.len()),
        format!("-a{cores}"),
        format!("-i{interval_us}"),
        format!("-D{}", duration_s.max(1)),
        format!("-h{HISTOGRAM_US}"),
        "--histfile=/dev/null".into(),
        format!("--json={}", json_path.display()),
    ];
    let command = format!("cyclictest {}", args.join(" "));
    let mut child = Command::new("cyclictest")
        .args(&args)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .with_context(|| INSTALL_HINT.to_string())?;
    // cyclictest ends itself after -D; a stopped or wedged one is killed, never waited on.
    let give_up = Instant::now() + Duration::from_secs(duration_s + 15);
    let status = loop {
        if let Some(status) = child.try_wait()? {
            break status;
        }
        if Instant::now() > give_up || check_interrupted().is_err() {
            let _ = child.kill();
            let _ = child.wait();
            bail!("`{command}` did not finish");
        }
        std::thread::sleep(Duration::from_millis(50));
    };
    if !status.success() {
        let mut err = String::new();
        if let Some(mut e) = child.stderr.take() {
            use std::io::Read;
            let _ = e.read_to_string(&mut err);
        }
        bail!("`{command}` failed ({status}): {}", err.trim());
    }
    let text = std::fs::read_to_string(json_path)
        .with_context(|| format!("cyclictest wrote no {}", json_path.display()))?;
    let json: CyclictestJson = serde_json::from_str(&text)
        .with_context(|| format!("unexpected cyclictest output in {}", json_path.display()))?;
    Ok(summarise(
        &json,
        interval_us,
        deadline_us,
        duration_s,
        priority,
        command,
    ))
}

pub(super) fn summarise(
    json: &CyclictestJson,
    interval_us: u64,
    deadline_us: u64,
    duration_s: u64,
    priority: i32,
    command: String,
) -> CyclictestRun {
    // One histogram of both threads; overflows (past HISTOGRAM_US) at the thread's max.
    let mut bins: BTreeMap<u64, u64> = BTreeMap::new();
    let mut later_per_core = Vec::new();
    let mut deadlines_passed = 0;
    let mut max_us = 0;
    // Deadlines (one per period from the first) a wake-up `us` late passed.
    let passed = |us: u64| match us.checked_sub(deadline_us) {
        Some(beyond) => beyond.div_ceil(interval_us.max(1)).max(1),
        None => 0,
    };
    for thread in json.thread.values() {
        let mut counted = 0;
        let mut later = 0;
        for (us, &n) in &thread.histogram {
            let us: u64 = us.parse().unwrap_or(HISTOGRAM_US);
            *bins.entry(us).or_default() += n;
            counted += n;
            if us >= deadline_us {
                later += n;
                deadlines_passed += n * passed(us);
            }
        }
        let overflows = thread.cycles.saturating_sub(counted);
        *bins.entry(thread.max.max(HISTOGRAM_US)).or_default() += overflows;
        // An overflow is later than the histogram's end, and no later than the thread's
        // max: later than a deadline past the end only when the max is (then counted
        // as such, an upper bound).
        let overflows_late = if deadline_us <= HISTOGRAM_US || thread.max >= deadline_us {
            overflows
        } else {
            0
        };
        later_per_core.push(later + overflows_late);
        if overflows_late > 0 {
            deadlines_passed += overflows_late * passed(HISTOGRAM_US.max(deadline_us));
        }
        max_us = max_us.max(thread.max);
    }
    let wakeups: u64 = bins.values().sum();
    let quantile = |q: f64| -> f64 {
        let rank = (q * wakeups as f64).ceil().max(1.0) as u64;
        let mut seen = 0;
        for (&us, &n) in &bins {
            seen += n;
            if seen >= rank {
                return us as f64;
            }
        }
        max_us as f64
    };
    CyclictestRun {
        interval_us,
        duration_s,
        priority,
        wakeups,
        p50_us: quantile(0.5),
        p99_us: quantile(0.99),
        p999_us: quantile(0.999),
        max_us: max_us as f64,
        deadline_us,
        later_than_deadline: later_per_core.iter().sum(),
        later_than_deadline_per_core: later_per_core,
        deadlines_passed,
        command,
    }
}
