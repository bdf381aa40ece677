//! A bound on iceoryx2 calls that can wait forever on a file another process made.
//! iceoryx2 opens a run's shared memory by waiting until it is initialised, and waits
//! without end for a file of size zero (one somebody truncated, or made empty before
//! the run): no error comes back to turn into a message. A [`StallGuard`] held across
//! such a call ends the process with one line naming the call and the run's empty
//! files, once the call has taken longer than its bound (docs/ARCHITECTURE.md, "Run
//! namespaces").

use std::sync::{Mutex, OnceLock};
use std::time::{Duration, Instant};

/// How long node creation or a service's opening may take before it is a stall: they
/// take milliseconds, a loaded host a little more.
pub const DEFAULT_BOUND: Duration = Duration::from_secs(10);

/// Environment variable overriding [`DEFAULT_BOUND`] (seconds): tests of the bound.
pub const BOUND_ENV: &str = "HIL_IOX_STALL_S";

/// The bound in force: [`BOUND_ENV`] or [`DEFAULT_BOUND`].
pub fn bound() -> Duration {
    std::env::var(BOUND_ENV)
        .ok()
        .and_then(|s| s.parse::<f64>().ok())
        .filter(|s| s.is_finite() && *s > 0.0)
        .map_or(DEFAULT_BOUND, Duration::from_secs_f64)
}

struct Armed {
    id: u64,
    deadline: Instant,
    what: String,
    local_id: String,
}

fn armed() -> &'static Mutex<Vec<Armed>> {
    static ARMED: OnceLock<Mutex<Vec<Armed>>> = OnceLock::new();
    ARMED.get_or_init(|| {
        std::thread::Builder::new()
            .name("iceoryx2-stall-guard".into())
            .spawn(watch)
            .expect("spawn the stall guard thread");
        Mutex::new(Vec::new())
    })
}

fn watch() {
    loop {
        std::thread::sleep(Duration::from_millis(100));
        let now = Instant::now();
        let stalled = armed()
            .lock()
            .ok()
            .and_then(|a| a.iter().find(|a| a.deadline <= now).map(describe));
        if let Some(line) = stalled {
            crate::say!("error: {line}");
            std::process::exit(1);
        }
    }
}

fn describe(a: &Armed) -> String {
    let empty: Vec<String> = std::fs::read_dir(crate::run_files::SHM_DIR)
        .into_iter()
        .flatten()
        .flatten()
        .filter(|e| crate::run_files::is_of_run(&e.file_name().to_string_lossy(), &a.local_id))
        .filter(|e| e.metadata().is_ok_and(|m| m.len() == 0))
        .map(|e| e.path().display().to_string())
        .collect();
    let cause = if empty.is_empty() {
        "none of its files in /dev/shm is empty".to_string()
    } else {
        format!(
            "{} is empty (truncated, or made before the run by another process): remove \
             it when no process of the run is live, or choose another --run-id",
            empty.join(", ")
        )
    };
    format!(
        "{} did not finish within {:.1} s; {cause}",
        a.what,
        bound().as_secs_f64()
    )
}

/// Held across one iceoryx2 call that may stall; disarmed when dropped.
pub struct StallGuard {
    id: u64,
}

impl StallGuard {
    /// Arms the bound for `what` (named in the message) in the namespace `local_id`.
    pub fn arm(what: impl Into<String>, local_id: &str) -> StallGuard {
        static NEXT: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);
        let id = NEXT.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        if let Ok(mut a) = armed().lock() {
            a.push(Armed {
                id,
                deadline: Instant::now() + bound(),
                what: what.into(),
                local_id: local_id.to_string(),
            });
        }
        StallGuard { id }
    }
}

impl Drop for StallGuard {
    fn drop(&mut self) {
        if let Ok(mut a) = armed().lock() {
            a.retain(|a| a.id != self.id);
        }
    }
}
