//! How a process waits for the sample it needs next. The choice matters on two cores
//! shared by three processes: spinning is fastest but starves the third process;
//! sleeping on an event costs a kernel wake-up (~15-25 us) per hop. `Hybrid` spins
//! briefly where the sample is expected and sleeps otherwise.

use crate::clock::now_ns;
use crate::link::{Ipc, termination};
use anyhow::{Result, anyhow};
use iceoryx2::port::listener::{Listener, ListenerWaitError};
use iceoryx2::prelude::FileDescriptorBased;

/// Selectable wait strategy (CLI `--wait`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum WaitStrategy {
    /// Sleep on the paired iceoryx2 event until the sample arrives.
    Event,
    /// Busy-poll the subscriber (lowest latency, one core at 100%).
    Spin,
    /// Spin for a short window where the sample is expected, sleep on the event outside it.
    Hybrid,
}

impl std::str::FromStr for WaitStrategy {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "event" => Ok(WaitStrategy::Event),
            "spin" => Ok(WaitStrategy::Spin),
            "hybrid" => Ok(WaitStrategy::Hybrid),
            other => Err(format!(
                "unknown wait strategy `{other}` (expected event, spin or hybrid)"
            )),
        }
    }
}

impl std::fmt::Display for WaitStrategy {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            WaitStrategy::Event => "event",
            WaitStrategy::Spin => "spin",
            WaitStrategy::Hybrid => "hybrid",
        })
    }
}

/// Outcome of a wait.
pub enum Waited<R> {
    Ready(R),
    /// The deadline passed first.
    TimedOut,
    /// SIGINT/SIGTERM arrived.
    Interrupted,
}

/// Waits with a strategy; `listener` is the event paired with the awaited topic.
pub struct Waiter {
    strategy: WaitStrategy,
    listener: Listener<Ipc>,
    /// Spin window of `Hybrid` after the expected arrival time (or after the start of
    /// the wait when no arrival time is known).
    spin_ns: u64,
    /// How long before an expected arrival `Hybrid` stops sleeping and starts spinning.
    wake_early_ns: u64,
}

impl Waiter {
    pub fn new(
        strategy: WaitStrategy,
        listener: Listener<Ipc>,
        spin_ns: u64,
        wake_early_ns: u64,
    ) -> Waiter {
        Waiter {
            strategy,
            listener,
            spin_ns,
            wake_early_ns,
        }
    }

    /// Polls `poll` until it yields, `deadline_ns` passes or termination is requested.
    /// `expected_ns`, if known, is when the sample should arrive (Hybrid sleeps until
    /// just before it). Always polls again after a wake-up: a notification may be stale.
    pub fn wait<R>(
        &self,
        expected_ns: Option<u64>,
        deadline_ns: Option<u64>,
        mut poll: impl FnMut() -> Result<Option<R>>,
    ) -> Result<Waited<R>> {
        if let Some(r) = poll()? {
            return Ok(Waited::Ready(r));
        }
        let spin_until = match self.strategy {
            WaitStrategy::Event => 0,
            WaitStrategy::Spin => u64::MAX,
            WaitStrategy::Hybrid => {
                let start = match expected_ns {
                    Some(expected) => {
                        // Sleep on the event, not the clock, until just before the sample is
                        // due: one that comes early (a plant catching up after a pause)
                        // wakes us instead of waiting out the sleep.
                        let wake = expected
                            .saturating_sub(self.wake_early_ns)
                            .min(deadline_ns.unwrap_or(u64::MAX));
                        loop {
                            let now = now_ns();
                            if now >= wake {
                                break;
                            }
                            self.sleep_on_event(wake - now)?;
                            if let Some(r) = poll()? {
                                return Ok(Waited::Ready(r));
                            }
                            if termination::requested() {
                                return Ok(Waited::Interrupted);
                            }
                        }
                        expected.max(now_ns())
                    }
                    None => now_ns(),
                };
                start + self.spin_ns
            }
        };
        let mut spins: u32 = 0;
        loop {
            if let Some(r) = poll()? {
                return Ok(Waited::Ready(r));
            }
            let now = now_ns();
            if deadline_ns.is_some_and(|d| now >= d) {
                return Ok(Waited::TimedOut);
            }
            if now < spin_until {
                spins = spins.wrapping_add(1);
                // Checking the flag is a load; doing it every 1024 spins keeps it off the path.
                if spins.is_multiple_of(1024) && termination::requested() {
                    return Ok(Waited::Interrupted);
                }
                std::hint::spin_loop();
                continue;
            }
            if termination::requested() {
                return Ok(Waited::Interrupted);
            }
            // Sleep on the event, but wake at the deadline and at least every 50 ms to
            // notice termination or a dead peer.
            let cap = 50_000_000;
            let timeout = deadline_ns
                .map_or(cap, |d| d.saturating_sub(now).min(cap))
                .max(1_000);
            self.sleep_on_event(timeout)?;
        }
    }

    /// Sleeps until a notification arrives or `timeout_ns` passes (a signal, e.g. the
    /// SIGCONT after a stop, just ends the sleep early). `ppoll` on the listener's file
    /// descriptor, not the listener's own timed wait: that one sets a socket receive
    /// timeout, which the kernel rounds to its tick (1-4 ms), while `ppoll`'s timeout
    /// is a high-resolution timer.
    fn sleep_on_event(&self, timeout_ns: u64) -> Result<()> {
        // SAFETY: the descriptor stays open for the listener's lifetime, which outlives this call.
        let fd = unsafe { self.listener.file_descriptor().native_handle() };
        let mut pollfd = libc::pollfd {
            fd,
            events: libc::POLLIN,
            revents: 0,
        };
        let timeout = libc::timespec {
            tv_sec: (timeout_ns / 1_000_000_000) as libc::time_t,
            tv_nsec: (timeout_ns % 1_000_000_000) as libc::c_long,
        };
        // SAFETY: one valid pollfd, a valid timespec, no signal mask change.
        let ready = unsafe { libc::ppoll(&mut pollfd, 1, &timeout, std::ptr::null()) };
        if ready > 0 {
            // Consume the notification, or the next sleep would return at once.
            match self.listener.try_wait(|_| {}) {
                Ok(_) | Err(ListenerWaitError::InterruptSignal) => {}
                Err(e) => return Err(anyhow!("reading the event failed: {e:?}")),
            }
        }
        Ok(())
    }
}
