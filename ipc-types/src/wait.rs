//! How a process waits for the sample it needs next. The choice matters on two cores
//! shared by three processes: spinning is fastest but starves the third process;
//! sleeping on an event costs a kernel wake-up (~15-25 us) per hop. `Hybrid` spins
//! briefly where the sample is expected and sleeps otherwise.

use crate::clock::{now_ns, sleep_until_ns};
use crate::link::{Ipc, termination};
use anyhow::{Result, anyhow};
use iceoryx2::port::listener::{Listener, ListenerWaitError};
use std::time::Duration;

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

    pub fn strategy(&self) -> WaitStrategy {
        self.strategy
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
                        let wake = expected.saturating_sub(self.wake_early_ns);
                        if now_ns() < wake {
                            sleep_until_ns(wake.min(deadline_ns.unwrap_or(u64::MAX)));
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
            match self
                .listener
                .timed_wait(|_| {}, Duration::from_nanos(timeout))
            {
                Ok(_) | Err(ListenerWaitError::InterruptSignal) => {}
                Err(e) => return Err(anyhow!("waiting on event failed: {e:?}")),
            }
        }
    }

    /// Drops notifications that piled up (e.g. during a stall) so the next wait sleeps.
    pub fn drain(&self) {
        let _ = self.listener.try_wait(|_| {});
    }
}
