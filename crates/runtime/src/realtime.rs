//! Real-time knobs of a process: CPU pinning, SCHED_FIFO, mlockall and timer slack.
//! Each is optional; what the OS granted or refused is reported, never silently ignored.

use serde::{Deserialize, Serialize};

/// What a process asked for.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct RealtimeRequest {
    /// Pin the process to this CPU.
    pub cpu: Option<usize>,
    /// SCHED_FIFO priority (1-99).
    pub fifo_priority: Option<i32>,
    /// Lock current and future pages in RAM (no page faults on the hot path).
    pub mlockall: bool,
    /// Hold a PM QoS request on `/dev/cpu_dma_latency` (us) for the process's life,
    /// keeping idle CPUs out of sleep states whose exit costs more than this.
    pub cpu_dma_latency_us: Option<i32>,
}

/// What the OS granted, one line per knob (reported in summaries and bench results).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct RealtimeReport {
    pub cpu: Option<String>,
    pub fifo: Option<String>,
    pub mlockall: Option<String>,
    pub cpu_dma_latency: Option<String>,
    pub timer_slack: String,
}

fn os_error() -> String {
    std::io::Error::last_os_error().to_string()
}

/// Pins the calling thread (and so a single-threaded process) to `cpu`.
pub fn pin_to_cpu(cpu: usize) -> Result<(), String> {
    // SAFETY: cpu_set_t is plain data; CPU_SET stays within its bounds for cpu < CPU_SETSIZE.
    unsafe {
        if cpu >= libc::CPU_SETSIZE as usize {
            return Err(format!("cpu {cpu} is out of range"));
        }
        let mut set: libc::cpu_set_t = std::mem::zeroed();
        libc::CPU_SET(cpu, &mut set);
        if libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &set) != 0 {
            return Err(format!("cannot pin to cpu {cpu}: {}", os_error()));
        }
    }
    Ok(())
}

/// Switches the calling thread to SCHED_FIFO at `priority`.
pub fn set_fifo(priority: i32) -> Result<(), String> {
    let param = libc::sched_param {
        sched_priority: priority,
    };
    // SAFETY: valid sched_param pointer for the calling thread (pid 0).
    if unsafe { libc::sched_setscheduler(0, libc::SCHED_FIFO, &param) } != 0 {
        return Err(format!(
            "SCHED_FIFO priority {priority} refused: {} (needs root or CAP_SYS_NICE)",
            os_error()
        ));
    }
    Ok(())
}

/// Locks all current and future pages.
pub fn lock_memory() -> Result<(), String> {
    // SAFETY: plain syscall with flag constants.
    if unsafe { libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE) } != 0 {
        return Err(format!(
            "mlockall refused: {} (raise RLIMIT_MEMLOCK or run as root)",
            os_error()
        ));
    }
    Ok(())
}

/// Sets the timer slack to 1 ns: the default 50 us slack of normal threads would smear
/// every absolute sleep of a 10 kHz loop by up to half a period.
pub fn minimise_timer_slack() -> Result<(), String> {
    // SAFETY: prctl with PR_SET_TIMERSLACK takes an unsigned long.
    if unsafe { libc::prctl(libc::PR_SET_TIMERSLACK, 1 as libc::c_ulong) } != 0 {
        return Err(format!("timer slack unchanged: {}", os_error()));
    }
    Ok(())
}

/// Requests a CPU wake-up latency of at most `us` microseconds from the kernel's PM QoS.
/// On a VM whose idle vCPUs halt (cpuidle haltpoll with polling off), a request of 0
/// makes the idle loop poll, and timer and event wake-ups several times faster
/// (docs/REALTIME.md, "Costs behind the defaults"). The request lasts while the file is
/// open.
pub fn hold_cpu_dma_latency(us: i32) -> Result<(), String> {
    use std::io::Write;
    static HELD: std::sync::OnceLock<std::fs::File> = std::sync::OnceLock::new();
    let mut file = std::fs::OpenOptions::new()
        .write(true)
        .open("/dev/cpu_dma_latency")
        .map_err(|e| format!("cannot open /dev/cpu_dma_latency: {e} (needs root)"))?;
    file.write_all(&us.to_ne_bytes())
        .map_err(|e| format!("PM QoS request refused: {e}"))?;
    let _ = HELD.set(file);
    Ok(())
}

/// Applies a request. Refusals are reported in the result and on stderr, not fatal: a
/// HIL run on a desktop without privileges still runs, and says what it lacked.
pub fn apply(request: &RealtimeRequest, process: &str) -> RealtimeReport {
    let describe = |r: Result<(), String>, granted: String| match r {
        Ok(()) => granted,
        Err(e) => {
            crate::say!("{process}: warning: {e}");
            format!("refused: {e}")
        }
    };
    RealtimeReport {
        cpu: request
            .cpu
            .map(|cpu| describe(pin_to_cpu(cpu), format!("pinned to cpu {cpu}"))),
        fifo: request
            .fifo_priority
            .map(|p| describe(set_fifo(p), format!("SCHED_FIFO {p}"))),
        mlockall: request
            .mlockall
            .then(|| describe(lock_memory(), "locked".to_string())),
        cpu_dma_latency: request
            .cpu_dma_latency_us
            .map(|us| describe(hold_cpu_dma_latency(us), format!("held at {us} us"))),
        timer_slack: describe(minimise_timer_slack(), "1 ns".to_string()),
    }
}

/// What the kernel's real-time throttling does to a SCHED_FIFO thread that never sleeps
/// (`--wait spin`) at `priority`, from `/proc/sys/kernel/sched_rt_{runtime,period}_us`:
/// `None` if it is off or unreadable, or this user will not get SCHED_FIFO. A thread that sleeps between cycles, as the hybrid wait does,
/// never reaches the limit.
pub fn throttling_of_a_spinning_thread(priority: i32) -> Option<String> {
    // SAFETY: geteuid has no preconditions; getrlimit writes one plain struct.
    let (euid, rtprio) = unsafe {
        let mut limit: libc::rlimit = std::mem::zeroed();
        let rtprio =
            (libc::getrlimit(libc::RLIMIT_RTPRIO, &mut limit) == 0).then_some(limit.rlim_cur);
        (libc::geteuid(), rtprio)
    };
    if !fifo_granted(euid, rtprio, priority) {
        return None;
    }
    let read = |name: &str| std::fs::read_to_string(format!("/proc/sys/kernel/{name}")).ok();
    throttling_note(&read("sched_rt_runtime_us")?, &read("sched_rt_period_us")?)
}

/// Whether the kernel grants SCHED_FIFO at `priority`: to root, or up to the
/// `RLIMIT_RTPRIO` limit (CAP_SYS_NICE alone is not looked at). Only a loop that gets
/// SCHED_FIFO is throttled; one refused it runs as a normal thread.
fn fifo_granted(euid: u32, rtprio_limit: Option<libc::rlim_t>, priority: i32) -> bool {
    euid == 0 || rtprio_limit.is_some_and(|limit| limit >= priority.max(0) as libc::rlim_t)
}

fn throttling_note(runtime_us: &str, period_us: &str) -> Option<String> {
    let runtime: i64 = runtime_us.trim().parse().ok()?;
    let period: i64 = period_us.trim().parse().ok()?;
    if runtime < 0 || runtime >= period {
        return None;
    }
    Some(format!(
        "the kernel parks a real-time thread that never sleeps for {} ms of every {} ms \
         (kernel.sched_rt_runtime_us = {runtime}): a spinning loop misses every cycle in \
         them; `sysctl -w kernel.sched_rt_runtime_us=-1` lifts the limit (as root)",
        (period - runtime) / 1000,
        period / 1000
    ))
}

/// Number of online CPUs.
pub fn online_cpus() -> usize {
    std::thread::available_parallelism()
        .map(|n| n.get())
        .unwrap_or(1)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_a_loop_granted_fifo_is_throttled() {
        assert!(fifo_granted(0, Some(0), 80), "root");
        assert!(
            fifo_granted(1000, Some(99), 80),
            "a user allowed priority 99"
        );
        assert!(!fifo_granted(1000, Some(50), 80), "a user allowed up to 50");
        assert!(
            !fifo_granted(1000, Some(0), 80),
            "a user with no real-time limit"
        );
        assert!(!fifo_granted(1000, None, 80));
    }

    #[test]
    fn throttling_is_named_only_when_it_parks_a_spinning_thread() {
        let note = throttling_note("950000\n", "1000000\n").unwrap();
        assert!(note.contains("50 ms of every 1000 ms"), "{note}");
        assert!(note.contains("sched_rt_runtime_us = 950000"), "{note}");
        assert_eq!(throttling_note("-1\n", "1000000\n"), None, "off");
        assert_eq!(
            throttling_note("1000000", "1000000"),
            None,
            "the whole period"
        );
        assert_eq!(throttling_note("garbage", "1000000"), None);
    }
}
