//! How a process waits for the sample it needs next. The choice matters on two cores
//! shared by three processes: spinning is fastest but starves the third process;
//! sleeping on an event costs a kernel wake-up per hop (docs/REALTIME.md, "Costs behind
//! the defaults"). `Hybrid` spins briefly where the sample is expected and sleeps
//! otherwise.

use crate::clock::now_ns;
use crate::margin::{GUARD_NS, WakeMargin};
use crate::termination;
use anyhow::{Result, anyhow};
use iceoryx2::port::listener::{Listener, ListenerWaitError};
use iceoryx2::port::notifier::Notifier;
use iceoryx2::prelude::{FileDescriptorBased, Service};
use std::cell::RefCell;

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

impl serde::Serialize for WaitStrategy {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.collect_str(self)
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
pub enum WaitOutcome<R> {
    Ready(R),
    /// The deadline passed first.
    TimedOut,
    /// SIGINT/SIGTERM arrived.
    Interrupted,
    /// The other side ended the stream (a socket at end of file); shared memory has no
    /// such end, its peers are watched through their nodes instead.
    PeerClosed,
}

/// A gap this long between two clock reads of a spin loop (a few tens of nanoseconds
/// apart when the thread runs) means the thread did not run: the host paused it.
pub const STALL_NS: u64 = 50_000;

/// How long after sending a sample its sender spins for the reply before it notifies
/// the wake-up event anyway. A peer that answers in this time was awake and polling, so
/// the notification (a `sendto` per listener, on the critical path and comparable to the
/// whole busy-poll round trip) is skipped; a sleeping peer is woken this much later
/// than at once.
pub const NOTIFY_AFTER_NS: u64 = 10_000;

/// The wake-up a sender owes the peer its sample went to. The sender's next wait pays
/// it [`NOTIFY_AFTER_NS`] after the send, before the wait sleeps and when the wait ends
/// without the reply, or forgives it when the reply comes first: the reply proves the
/// peer took the sample. So a peer is never left asleep on a sample it was not told of.
pub struct OwedWake<S: Service> {
    notifier: Notifier<S>,
    /// 0: notify at the send (a sender that sleeps on events expects a sleeping peer).
    after_ns: u64,
    due_ns: Option<u64>,
    sent: u64,
    skipped: u64,
}

impl<S: Service> OwedWake<S> {
    pub fn new(notifier: Notifier<S>, strategy: WaitStrategy) -> OwedWake<S> {
        let after_ns = match strategy {
            WaitStrategy::Event => 0,
            WaitStrategy::Spin | WaitStrategy::Hybrid => NOTIFY_AFTER_NS,
        };
        OwedWake {
            notifier,
            after_ns,
            due_ns: None,
            sent: 0,
            skipped: 0,
        }
    }

    /// A sample was sent: the wake-up is owed from now.
    pub fn owe(&mut self) {
        // A wake-up still owed for an earlier sample is paid first: one per sample.
        self.pay();
        if self.after_ns == 0 {
            self.notify();
        } else {
            self.due_ns = Some(now_ns() + self.after_ns);
        }
    }

    /// Notifies now if a wake-up is owed.
    pub fn pay(&mut self) {
        if self.due_ns.take().is_some() {
            self.notify();
        }
    }

    fn pay_if_due(&mut self, now: u64) {
        if self.due_ns.is_some_and(|due| now >= due) {
            self.pay();
        }
    }

    /// Wake-ups sent and skipped so far.
    pub fn counts(&self) -> crate::reports::WakeUps {
        crate::reports::WakeUps {
            sent: self.sent,
            skipped: self.skipped,
        }
    }

    /// The reply came: the peer was awake.
    fn forgive(&mut self) {
        if self.due_ns.take().is_some() {
            self.skipped += 1;
        }
    }

    fn notify(&mut self) {
        let _ = self.notifier.notify();
        self.sent += 1;
    }
}

/// Waits with a strategy; `listener` is the event paired with the awaited topic.
pub struct Waiter<S: Service = crate::link::Ipc> {
    strategy: WaitStrategy,
    listener: Listener<S>,
    /// The longest stall seen while spinning since [`Waiter::take_stall_ns`] last asked.
    stall_ns: std::cell::Cell<u64>,
    /// Spin window of `Hybrid` after the expected arrival time (or after the start of
    /// the wait when no arrival time is known).
    spin_ns: u64,
    /// How long before an expected arrival `Hybrid` stops sleeping and starts spinning
    /// (adaptive below the configured `wake_early_ns`, or fixed at it).
    margin: RefCell<WakeMargin>,
}

/// About how long after a sample arrives a sleeping waiter runs (an event wake-up on a
/// VM with PM QoS held); the adaptive margin adds it when a sample woke the waiter.
const EVENT_WAKE_NS: u64 = 20_000;

impl<S: Service> Waiter<S>
where
    Listener<S>: FileDescriptorBased,
{
    pub fn new(
        strategy: WaitStrategy,
        listener: Listener<S>,
        spin_ns: u64,
        margin: WakeMargin,
    ) -> Waiter<S> {
        Waiter {
            strategy,
            listener,
            stall_ns: std::cell::Cell::new(0),
            spin_ns,
            margin: RefCell::new(margin),
        }
    }

    /// The hybrid wait's current early wake-up margin.
    pub fn margin_ns(&self) -> u64 {
        self.margin.borrow().ns()
    }

    /// The longest stall (a gap over [`STALL_NS`] between two clock reads while spinning)
    /// since the last call; 0 if there was none.
    pub fn take_stall_ns(&self) -> u64 {
        self.stall_ns.replace(0)
    }

    /// Polls `poll` until it yields, `deadline_ns` passes or termination is requested.
    /// `expected_ns`, if known, is when the sample should arrive (Hybrid sleeps until
    /// the margin before it). Always polls again after a wake-up: a notification may be
    /// stale.
    pub fn wait<R>(
        &self,
        expected_ns: Option<u64>,
        deadline_ns: Option<u64>,
        poll: impl FnMut() -> Result<Option<R>>,
    ) -> Result<WaitOutcome<R>> {
        self.wait_owing(None, None, expected_ns, deadline_ns, poll)
    }

    /// [`Waiter::wait`] for the reply to a sample whose wake-up `owed` is still owed
    /// (see [`OwedWake`]): paid when due, before any sleep and unless the reply came.
    /// `warm` runs once when a hybrid sleep ends before the expected arrival.
    pub fn wait_owing<R>(
        &self,
        mut owed: Option<&mut OwedWake<S>>,
        warm: Option<&mut dyn FnMut()>,
        expected_ns: Option<u64>,
        deadline_ns: Option<u64>,
        poll: impl FnMut() -> Result<Option<R>>,
    ) -> Result<WaitOutcome<R>> {
        let waited = self.wait_inner(&mut owed, warm, expected_ns, deadline_ns, poll);
        if let Some(owed) = owed {
            match &waited {
                Ok(WaitOutcome::Ready(_)) => owed.forgive(),
                _ => owed.pay(),
            }
        }
        waited
    }

    fn wait_inner<R>(
        &self,
        owed: &mut Option<&mut OwedWake<S>>,
        warm: Option<&mut dyn FnMut()>,
        expected_ns: Option<u64>,
        deadline_ns: Option<u64>,
        mut poll: impl FnMut() -> Result<Option<R>>,
    ) -> Result<WaitOutcome<R>> {
        if let Some(r) = poll()? {
            return Ok(WaitOutcome::Ready(r));
        }
        // (when the sample is due, how much later than asked the sleep ended)
        let mut woke: Option<(u64, u64)> = None;
        let spin_until = match (self.strategy, expected_ns) {
            (WaitStrategy::Event, _) => 0,
            (WaitStrategy::Spin, _) => u64::MAX,
            (WaitStrategy::Hybrid, None) => now_ns() + self.spin_ns,
            (WaitStrategy::Hybrid, Some(expected)) => {
                // Spin at most half of the time left: at 10 kHz a margin as long as the
                // period would never sleep.
                let margin = self
                    .margin
                    .borrow()
                    .ns()
                    .min(expected.saturating_sub(now_ns()) / 2);
                let planned = expected
                    .saturating_sub(margin)
                    .min(deadline_ns.unwrap_or(u64::MAX));
                if let Some(owed) = owed.as_deref_mut()
                    && planned > now_ns()
                {
                    owed.pay();
                }
                if let Some(early) = self.sleep_on_event_until(planned, &mut poll)? {
                    if let WaitOutcome::Ready(_) = early {
                        // It came while we slept and woke us, about one event wake-up
                        // after it arrived; the sleep would have ended after its arrival,
                        // so what was needed is more than the margin used.
                        let need = (expected + EVENT_WAKE_NS)
                            .saturating_sub(now_ns())
                            .max(margin + GUARD_NS);
                        self.margin.borrow_mut().observe(need);
                    }
                    return Ok(early);
                }
                let now = now_ns();
                woke = Some((expected, now.saturating_sub(planned)));
                if let Some(warm) = warm
                    && now < expected
                {
                    warm();
                }
                expected.max(now) + self.spin_ns
            }
        };
        let waited = self.spin_then_sleep(owed, spin_until, deadline_ns, &mut poll)?;
        if let (WaitOutcome::Ready(_), Some((expected, overslept))) = (&waited, woke) {
            // Awake since the sleep ended, the sample seen now: waking earlier than
            // `expected + overslept - now` before its due time would not have helped.
            let need = (expected + overslept).saturating_sub(now_ns());
            self.margin.borrow_mut().observe(need);
        }
        Ok(waited)
    }

    /// Sleeps on the event until `wake_ns`, polling after every notification; `None`
    /// when `wake_ns` came with nothing to take.
    fn sleep_on_event_until<R>(
        &self,
        wake_ns: u64,
        poll: &mut impl FnMut() -> Result<Option<R>>,
    ) -> Result<Option<WaitOutcome<R>>> {
        loop {
            let now = now_ns();
            if now >= wake_ns {
                return Ok(None);
            }
            // Sleep on the event, not the clock: a sample that comes early (a plant
            // catching up after a pause) wakes us instead of waiting out the sleep.
            self.sleep_on_event(wake_ns - now)?;
            if let Some(r) = poll()? {
                return Ok(Some(WaitOutcome::Ready(r)));
            }
            if termination::requested() {
                return Ok(Some(WaitOutcome::Interrupted));
            }
        }
    }

    /// Spins until `spin_until`, then sleeps on the event, until the sample, the
    /// deadline or termination.
    fn spin_then_sleep<R>(
        &self,
        owed: &mut Option<&mut OwedWake<S>>,
        spin_until: u64,
        deadline_ns: Option<u64>,
        poll: &mut impl FnMut() -> Result<Option<R>>,
    ) -> Result<WaitOutcome<R>> {
        let mut spins: u32 = 0;
        let mut last = now_ns();
        loop {
            if let Some(r) = poll()? {
                return Ok(WaitOutcome::Ready(r));
            }
            let now = now_ns();
            // Noticing a pause costs one comparison: the clock is read anyway.
            if now - last > STALL_NS && now - last > self.stall_ns.get() {
                self.stall_ns.set(now - last);
            }
            last = now;
            if let Some(owed) = owed.as_deref_mut() {
                owed.pay_if_due(now);
            }
            if deadline_ns.is_some_and(|d| now >= d) {
                return Ok(WaitOutcome::TimedOut);
            }
            if now < spin_until {
                spins = spins.wrapping_add(1);
                // Checking the flag is a load; doing it every 1024 spins keeps it off the path.
                if spins.is_multiple_of(1024) && termination::requested() {
                    return Ok(WaitOutcome::Interrupted);
                }
                std::hint::spin_loop();
                continue;
            }
            if termination::requested() {
                return Ok(WaitOutcome::Interrupted);
            }
            if let Some(owed) = owed.as_deref_mut() {
                owed.pay();
            }
            // Sleep on the event, but wake at the deadline and at least every 50 ms to
            // notice termination or a dead peer.
            let cap = 50_000_000;
            let timeout = deadline_ns
                .map_or(cap, |d| d.saturating_sub(now).min(cap))
                .max(1_000);
            self.sleep_on_event(timeout)?;
            // A sleep is not a stall.
            last = now_ns();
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::link::{Delivery, Link, Local};
    use crate::margin::{MarginMode, WakeMargin};
    use ipc_types::messages::Process;
    use ipc_types::services::Wake;

    /// A sender owing `StateReady` wake-ups, waiting with `strategy`, and its peer's listener.
    struct Sender {
        owed: OwedWake<Local>,
        waiter: Waiter<Local>,
        peer: Listener<Local>,
        _links: (Link<Local>, Link<Local>),
    }

    impl Sender {
        fn new(name: &str, strategy: WaitStrategy) -> Result<Sender> {
            let run = format!("t-owed-{name}-{}", std::process::id());
            let me = Link::<Local>::open_as(&run, Process::Plant, Delivery::DropWhenFull)?;
            let peer = Link::<Local>::open_as(&run, Process::Controller, Delivery::DropWhenFull)?;
            Ok(Sender {
                owed: OwedWake::new(me.notifier(Wake::StateReady)?, strategy),
                waiter: Waiter::new(
                    strategy,
                    me.listener(Wake::TorqueReady)?,
                    2_000_000,
                    WakeMargin::new(MarginMode::Fixed, 0),
                ),
                peer: peer.listener(Wake::StateReady)?,
                _links: (me, peer),
            })
        }

        /// Notifications the peer has received since the last call.
        fn peer_woken(&self) -> usize {
            let mut n = 0;
            self.peer
                .try_wait(|_| n += 1)
                .expect("reading the peer's events");
            n
        }

        /// Waits for a reply that `poll` gives, owing the wake-up of the last send.
        fn wait(
            &mut self,
            expected_ns: Option<u64>,
            for_ns: u64,
            poll: impl FnMut() -> Result<Option<()>>,
        ) -> Result<WaitOutcome<()>> {
            self.waiter.wait_owing(
                Some(&mut self.owed),
                None,
                expected_ns,
                Some(now_ns() + for_ns),
                poll,
            )
        }
    }

    #[test]
    fn a_reply_before_the_grace_skips_the_notification() -> Result<()> {
        let mut s = Sender::new("skip", WaitStrategy::Spin)?;
        s.owed.owe();
        assert!(matches!(
            s.wait(None, 1_000_000_000, || Ok(Some(())))?,
            WaitOutcome::Ready(())
        ));
        assert_eq!((s.peer_woken(), s.owed.sent, s.owed.skipped), (0, 0, 1));
        Ok(())
    }

    #[test]
    fn a_reply_after_the_grace_was_paid_for_once() -> Result<()> {
        let mut s = Sender::new("late", WaitStrategy::Spin)?;
        s.owed.owe();
        // A peer that was asleep answers only once woken, so the reply comes after the
        // grace however the host schedules this thread (a reply at a fixed time could
        // be seen first after a pause and look early).
        let Sender {
            owed, waiter, peer, ..
        } = &mut s;
        let mut woken = 0;
        let deadline = now_ns() + 1_000_000_000;
        let waited = waiter.wait_owing(Some(owed), None, None, Some(deadline), || {
            peer.try_wait(|_| woken += 1)
                .expect("reading the peer's events");
            Ok((woken > 0).then_some(()))
        })?;
        assert!(matches!(waited, WaitOutcome::Ready(())));
        assert_eq!((woken, s.owed.sent, s.owed.skipped), (1, 1, 0));
        assert_eq!(s.peer_woken(), 0, "woken once, not again");
        Ok(())
    }

    #[test]
    fn no_reply_pays_the_wake_up_even_when_the_wait_ends_before_it_is_due() -> Result<()> {
        let mut s = Sender::new("timeout", WaitStrategy::Spin)?;
        s.owed.owe();
        // The wait gives up after 1 us, well before the wake-up is due.
        assert!(matches!(
            s.wait(None, 1_000, || Ok(None))?,
            WaitOutcome::TimedOut
        ));
        assert_eq!((s.peer_woken(), s.owed.sent), (1, 1));
        Ok(())
    }

    #[test]
    fn a_wait_that_goes_to_sleep_pays_first() -> Result<()> {
        // Hybrid, the reply expected 50 ms away: the waiter sleeps at once, so the
        // wake-up cannot wait for its due time (a sleeping peer would never answer).
        let mut s = Sender::new("sleep", WaitStrategy::Hybrid)?;
        s.owed.owe();
        let expected = now_ns() + 50_000_000;
        let waited = s.wait(Some(expected), 1_000_000_000, || {
            Ok((now_ns() >= expected).then_some(()))
        })?;
        // The reply came, yet the wake-up was paid: before the sleep, not forgiven after.
        assert!(matches!(waited, WaitOutcome::Ready(())));
        assert_eq!((s.peer_woken(), s.owed.sent, s.owed.skipped), (1, 1, 0));
        Ok(())
    }

    /// `warm` runs once when a hybrid sleep ends before the sample is due, and not when
    /// the sample is already there or no sleep was planned.
    #[test]
    fn a_hybrid_wait_warms_once_when_its_sleep_ends_before_the_sample() -> Result<()> {
        let s = Sender::new("warm", WaitStrategy::Hybrid)?;
        // Waking 20 ms before the sample is due, and the sample 200 ms late: long
        // enough that a loaded host's late wake-up still ends the sleep before it.
        let waiter = Waiter::new(
            WaitStrategy::Hybrid,
            s._links.0.listener(Wake::TorqueReady)?,
            2_000_000,
            WakeMargin::new(MarginMode::Fixed, 20_000_000),
        );
        let warmed = std::cell::Cell::new(0);
        let mut warm = || warmed.set(warmed.get() + 1);
        let due = now_ns() + 50_000_000;
        let waited = waiter.wait_owing(
            None,
            Some(&mut warm),
            Some(due),
            Some(due + 1_000_000_000),
            || Ok((now_ns() >= due + 200_000_000).then_some(())),
        )?;
        assert!(matches!(waited, WaitOutcome::Ready(())));
        assert_eq!(warmed.get(), 1, "one warm-up after the sleep");
        // The sample already waiting: no sleep, no warm-up.
        let mut warm = || warmed.set(warmed.get() + 1);
        waiter.wait_owing(
            None,
            Some(&mut warm),
            Some(now_ns() + 2_000_000),
            None,
            || Ok(Some(())),
        )?;
        assert_eq!(warmed.get(), 1);
        Ok(())
    }

    #[test]
    fn a_sender_that_sleeps_on_events_notifies_at_the_send() -> Result<()> {
        let mut s = Sender::new("event", WaitStrategy::Event)?;
        s.owed.owe();
        assert_eq!(s.peer_woken(), 1, "notified before any wait");
        assert!(matches!(
            s.wait(None, 1_000_000_000, || Ok(Some(())))?,
            WaitOutcome::Ready(())
        ));
        assert_eq!((s.peer_woken(), s.owed.sent, s.owed.skipped), (0, 1, 0));
        Ok(())
    }

    #[test]
    fn a_second_send_pays_what_the_first_still_owes() -> Result<()> {
        let mut s = Sender::new("twice", WaitStrategy::Spin)?;
        s.owed.owe();
        s.owed.owe();
        assert_eq!((s.peer_woken(), s.owed.sent), (1, 1));
        Ok(())
    }
}
