//! iceoryx2 zero-copy services: each message is written in place in shared memory and
//! never serialised. Each pub-sub topic is paired with an event service so a waiting
//! side can sleep until its sample arrives ([`crate::wait`]). Generic over the service
//! flavour: `Ipc` between the processes of a run, `Local` between threads of one process.
//!
//! Besides carrying cycles, the ends hold the run's start-up handshake (cycle 0 waits
//! until the peers' ports are connected: a sample sent before its subscriber exists is
//! lost), the announcements (hello, started, run end, goodbye) and the clean end.

use super::monitoring::{Incoming, Outgoing};
use super::{ControllerPort, PlantPort, stamp};
use crate::clock::now_ns;
use crate::link::{self, Link, Pub, Sub, publish, receive, receive_with};
use crate::margin::{MarginMode, WakeMargin};
use crate::namespace::PeerState;
use crate::node::{Answer, Answered, Unmatched};
use crate::wait::{OwedWake, WaitStrategy, Waited, Waiter};
use anyhow::{Result, anyhow, bail};
use iceoryx2::prelude::*;
use iceoryx2::sample_mut_uninit::SampleMutUninit;
use ipc_types::CONTRACT_VERSION;
use ipc_types::messages::{
    Announce, AnnounceKind, Event, EventKind, Process, State, Telemetry, Torque, Truth, TruthBatch,
    torque_flags,
};
use ipc_types::services::{CONTROL_HISTORY, CONTROLLER_STATE_BUFFER, PLANT_TORQUE_BUFFER, Wake};
use std::mem::MaybeUninit;
use std::time::{Duration, Instant};

/// A publisher whose next sample can be loaned ahead of time, off the critical path, so
/// that sending is only the write and the send.
struct Preloaned<T: link::Message, S: Service> {
    publisher: Pub<T, S>,
    loaned: Option<SampleMutUninit<S, MaybeUninit<T>, ()>>,
}

impl<T: link::Message, S: Service> Preloaned<T, S> {
    fn new(publisher: Pub<T, S>) -> Self {
        Preloaned {
            publisher,
            loaned: None,
        }
    }

    fn loan(&self) -> Result<SampleMutUninit<S, MaybeUninit<T>, ()>> {
        self.publisher
            .loan_uninit()
            .map_err(|e| anyhow!("cannot loan a {} sample: {e:?}", T::TOPIC.as_str()))
    }

    /// Loans the next sample now, if none is waiting.
    fn prepare(&mut self) -> Result<()> {
        if self.loaned.is_none() {
            self.loaned = Some(self.loan()?);
        }
        Ok(())
    }

    fn send(&mut self, message: T) -> Result<()> {
        let sample = match self.loaned.take() {
            Some(sample) => sample,
            None => self.loan()?,
        };
        sample
            .write_payload(message)
            .send()
            .map_err(|e| anyhow!("cannot send {}: {e:?}", T::TOPIC.as_str()))?;
        Ok(())
    }
}

/// How long a waiting side spins, and how early it wakes, when its wait is `hybrid`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct WaitConfig {
    pub strategy: WaitStrategy,
    /// Spin this long past the expected arrival (or the start of the wait) before sleeping.
    pub spin_ns: u64,
    /// Stop sleeping this long before an expected arrival and spin: the margin's cap
    /// when it adapts, the margin itself when fixed.
    pub wake_early_ns: u64,
    pub margin: MarginMode,
}

impl WaitConfig {
    /// A waiter for the samples `wake` announces.
    fn waiter<S: Service>(self, link: &Link<S>, wake: Wake) -> Result<Waiter<S>>
    where
        iceoryx2::port::listener::Listener<S>: FileDescriptorBased,
    {
        Ok(Waiter::new(
            self.strategy,
            link.listener(wake)?,
            self.spin_ns,
            WakeMargin::new(self.margin, self.wake_early_ns),
        ))
    }
}

/// A process's side of the `control` service: its own announcements out, everyone's in.
pub struct Control<S: Service = link::Ipc> {
    process: Process,
    pub instance_id: u64,
    out: Pub<Announce, S>,
    incoming: Sub<Announce, S>,
}

impl<S: Service> Control<S> {
    pub fn open(link: &Link<S>, process: Process, instance_id: u64) -> Result<Self> {
        Ok(Control {
            process,
            instance_id,
            out: link.publisher()?,
            incoming: link.subscriber(CONTROL_HISTORY)?,
        })
    }

    /// Announces `kind` now (`cycles`: for a run end or a goodbye, how many).
    pub fn say(&self, kind: AnnounceKind, cycles: u64) -> Result<()> {
        publish(
            &self.out,
            link::announce(self.process, kind, self.instance_id, cycles),
        )
    }

    /// Announces `kind` for the instant `stamp_ns` (cycle 0's start).
    pub fn say_at(&self, kind: AnnounceKind, stamp_ns: u64) -> Result<()> {
        let mut a = link::announce(self.process, kind, self.instance_id, 0);
        a.stamp_ns = stamp_ns;
        publish(&self.out, a)
    }

    /// The next announcement received, if any.
    pub fn next(&self) -> Result<Option<Announce>> {
        receive(&self.incoming)
    }
}

/// The plant's ports.
pub struct IoxPlantPort<S: Service = link::Ipc> {
    state: Preloaned<State, S>,
    truth: Outgoing<Truth, S>,
    events: Pub<Event, S>,
    torque: Sub<Torque, S>,
    control: Control<S>,
    /// The controller's wake-up for the last state sent, until its torque comes.
    state_ready: OwedWake<S>,
    torque_waiter: Waiter<S>,
    /// Controller ids seen in hellos and not yet handed to the node.
    hellos: Vec<u64>,
    /// The last state sent (cycle, time): what a refusal between cycles refers to.
    last_state: (u64, f64),
}

impl<S: Service> IoxPlantPort<S>
where
    iceoryx2::port::listener::Listener<S>: FileDescriptorBased,
{
    pub fn open(link: &Link<S>, wait: WaitConfig) -> Result<Self> {
        Ok(IoxPlantPort {
            state: Preloaned::new(link.publisher()?),
            truth: Outgoing::open(link)?,
            events: link.publisher()?,
            torque: link.subscriber(PLANT_TORQUE_BUFFER)?,
            control: Control::open(link, Process::Plant, link::instance_id())?,
            state_ready: OwedWake::new(link.notifier(Wake::StateReady)?, wait.strategy),
            torque_waiter: wait.waiter(link, Wake::TorqueReady)?,
            hellos: Vec::new(),
            last_state: (0, 0.0),
        })
    }

    /// The controller's wake-ups owed after each state, sent and skipped.
    pub fn wake_ups(&self) -> crate::reports::WakeUps {
        self.state_ready.counts()
    }

    fn read_control(&mut self) -> Result<Vec<Announce>> {
        let mut seen = Vec::new();
        while let Some(a) = self.control.next()? {
            if a.process == Process::Controller as u32 && a.kind == AnnounceKind::Hello as u32 {
                if a.contract == CONTRACT_VERSION {
                    self.hellos.push(a.instance_id);
                } else {
                    self.refuse(&a)?;
                }
            }
            seen.push(a);
        }
        Ok(seen)
    }

    /// A controller of another contract reads and writes the messages differently: its
    /// hello is not passed on, so it can never re-arm the plant, and the refusal is
    /// reported (log line and event).
    fn refuse(&mut self, hello: &Announce) -> Result<()> {
        crate::say!(
            "plant: refusing the controller of pid {}: it speaks contract version {}, this \
             plant speaks {}; it cannot re-arm the plant",
            hello.pid,
            hello.contract,
            CONTRACT_VERSION
        );
        let (seq, t) = self.last_state;
        publish(
            &self.events,
            link::event(
                Process::Plant,
                EventKind::ContractRefused,
                seq,
                t,
                u64::from(hello.contract),
            ),
        )
    }

    /// Announces the plant, then waits until the controller (and `monitors` monitors)
    /// have their ports up. Port counts, not the controller's hello, are the gate: a
    /// hello sent before this plant subscribed reaches it only with the next one.
    pub fn handshake(&mut self, link: &Link<S>, monitors: usize, timeout: Duration) -> Result<()> {
        self.control.say(AnnounceKind::Hello, 0)?;
        link.wait_until("the controller", timeout, || {
            self.read_control()?;
            Ok(link.publishers_of::<Torque>()? >= 1 && link.subscribers_of::<State>()? >= 1)
        })?;
        if monitors > 0 {
            let batched = self.truth.batch() > 1;
            link.wait_until("the monitor", timeout, || {
                let truths = if batched {
                    link.subscribers_of::<TruthBatch>()?
                } else {
                    link.subscribers_of::<Truth>()?
                };
                Ok(truths >= 1 && link.subscribers_of::<Event>()? >= 1)
            })?;
        }
        Ok(())
    }

    /// Sends the truths a batch still holds, announces the end (`cycles` run), then
    /// waits until the controller and the `peers` said goodbye or are gone: samples of a
    /// publisher that has left can no longer be read, so leaving at once would cut the
    /// monitor's last cycles.
    pub fn finish(
        &mut self,
        cycles: u64,
        peers: &[Process],
        alive: impl Fn(Process) -> Result<bool>,
    ) -> Result<()> {
        self.truth.flush()?;
        self.control.say(AnnounceKind::RunEnd, cycles)?;
        let mut waiting: Vec<Process> = peers.to_vec();
        let start = Instant::now();
        while !waiting.is_empty() {
            for a in self.read_control()? {
                if a.kind == AnnounceKind::Goodbye as u32 {
                    waiting.retain(|p| *p as u32 != a.process);
                }
            }
            let mut still = Vec::new();
            for p in waiting {
                if alive(p)? {
                    still.push(p);
                }
            }
            waiting = still;
            if start.elapsed() > Duration::from_secs(20) {
                bail!(
                    "{} did not confirm the end of the run within 20 s",
                    waiting[0]
                );
            }
            std::thread::sleep(Duration::from_millis(2));
        }
        Ok(())
    }
}

impl<S: Service> PlantPort for IoxPlantPort<S>
where
    iceoryx2::port::listener::Listener<S>: FileDescriptorBased,
{
    fn prepare(&mut self) -> Result<()> {
        self.state.prepare()
    }

    fn send_state(&mut self, state: State) -> Result<()> {
        self.last_state = (state.seq, state.t);
        self.state.send(state)?;
        self.state_ready.owe();
        Ok(())
    }

    fn wait_answer(
        &mut self,
        seq: u64,
        until_ns: u64,
        unmatched: &mut Unmatched,
    ) -> Result<Waited<Answer>> {
        let torque = &self.torque;
        let owed = Some(&mut self.state_ready);
        self.torque_waiter
            .wait_owing(owed, None, None, Some(until_ns), || {
                while let Some(torque) = receive(torque)? {
                    let answer = Answer {
                        torque,
                        seen_ns: now_ns(),
                    };
                    if let Some(answer) = unmatched.sort(seq, answer) {
                        return Ok(Some(answer));
                    }
                }
                Ok(None)
            })
    }

    fn take_stall_ns(&mut self) -> u64 {
        self.torque_waiter.take_stall_ns()
    }

    fn send_truth(&mut self, truth: &Truth) -> Result<()> {
        self.truth.send(truth)
    }

    fn send_event(&mut self, event: &Event) -> Result<()> {
        publish(&self.events, *event)
    }

    fn poll_announced(&mut self, hello: &mut dyn FnMut(u64)) -> Result<()> {
        self.read_control()?;
        for id in self.hellos.drain(..) {
            hello(id);
        }
        Ok(())
    }

    fn started(&mut self, t0_ns: u64) -> Result<()> {
        self.control.say_at(AnnounceKind::Started, t0_ns)
    }
}

/// The controller's ports.
pub struct IoxControllerPort<S: Service = link::Ipc> {
    states: Sub<State, S>,
    torque: Preloaned<Torque, S>,
    telemetry: Outgoing<Telemetry, S>,
    events: Pub<Event, S>,
    pub control: Control<S>,
    /// The plant's wake-up for the last torque sent, until the next state comes.
    torque_ready: OwedWake<S>,
    state_waiter: Waiter<S>,
}

impl<S: Service> IoxControllerPort<S>
where
    iceoryx2::port::listener::Listener<S>: FileDescriptorBased,
{
    /// Opens the ports and says hello (the plant's policy re-arms only for a controller
    /// that announced itself).
    pub fn open(link: &Link<S>, wait: WaitConfig, instance_id: u64) -> Result<Self> {
        let port = IoxControllerPort {
            states: link.subscriber(CONTROLLER_STATE_BUFFER)?,
            torque: Preloaned::new(link.publisher()?),
            telemetry: Outgoing::open(link)?,
            events: link.publisher()?,
            control: Control::open(link, Process::Controller, instance_id)?,
            torque_ready: OwedWake::new(link.notifier(Wake::TorqueReady)?, wait.strategy),
            state_waiter: wait.waiter(link, Wake::StateReady)?,
        };
        port.control.say(AnnounceKind::Hello, 0)?;
        Ok(port)
    }

    pub fn send_event(&self, event: Event) -> Result<()> {
        publish(&self.events, event)
    }

    /// The plant's wake-ups owed after each torque, sent and skipped.
    pub fn wake_ups(&self) -> crate::reports::WakeUps {
        self.torque_ready.counts()
    }

    /// Sends the telemetry a batch still holds: before saying goodbye, so the monitor
    /// has the last cycles' telemetry before it hears the controller is done.
    pub fn flush(&mut self) -> Result<()> {
        self.telemetry.flush()
    }

    /// The hybrid wait's early wake-up margin now (ns).
    pub fn wake_early_ns(&self) -> u64 {
        self.state_waiter.margin_ns()
    }

    /// Whether the plant announced the end of the run since the last call.
    pub fn run_ended(&self) -> Result<bool> {
        let mut ended = false;
        while let Some(a) = self.control.next()? {
            ended |= a.process == Process::Plant as u32 && a.kind == AnnounceKind::RunEnd as u32;
        }
        Ok(ended)
    }
}

impl<S: Service> ControllerPort for IoxControllerPort<S>
where
    iceoryx2::port::listener::Listener<S>: FileDescriptorBased,
{
    /// The torque sample is loaned before waiting, so answering costs only the write
    /// and the send (the loan touches the publisher's memory while we would idle anyway).
    fn prepare(&mut self) -> Result<()> {
        self.torque.prepare()
    }

    fn wait_state(
        &mut self,
        expected_ns: Option<u64>,
        until_ns: u64,
    ) -> Result<Waited<(State, u64)>> {
        self.wait_state_warming(expected_ns, until_ns, &mut || {})
    }

    fn wait_state_warming(
        &mut self,
        expected_ns: Option<u64>,
        until_ns: u64,
        warm: &mut dyn FnMut(),
    ) -> Result<Waited<(State, u64)>> {
        let states = &self.states;
        let owed = Some(&mut self.torque_ready);
        self.state_waiter
            .wait_owing(owed, Some(warm), expected_ns, Some(until_ns), || {
                Ok(receive(states)?.map(|state| (state, now_ns())))
            })
    }

    fn send_answer(&mut self, answered: &mut Answered) -> Result<()> {
        if self.state_waiter.take_stall_ns() > 0 {
            answered.torque.flags |= torque_flags::HOST_STALL;
        }
        stamp(answered, now_ns());
        self.torque.send(answered.torque)?;
        self.torque_ready.owe();
        self.telemetry.send(&answered.telemetry)
    }
}

/// Whether `process` of the run is alive (the plant's `finish` waits for its peers).
pub fn alive(link: &Link, process: Process) -> Result<bool> {
    Ok(matches!(link.peer(process)?, PeerState::Alive(_)))
}

/// The monitor's ports: every stream of the run but `state` and `torque`, subscribed
/// with deep buffers, and its own announcements. Each `Truth` carries its cycle's state
/// and applied torque, each `Telemetry` the commanded one: subscribing to `torque` as
/// well made every torque a second delivery on the loop's critical hop (0.5 us of its
/// 1.5 us median at 1 kHz).
pub struct IoxTapPort<S: Service = link::Ipc> {
    truths: Incoming<Truth, S>,
    telemetry: Incoming<Telemetry, S>,
    events: Sub<Event, S>,
    pub control: Control<S>,
}

/// What one drain of the streams saw.
#[derive(Debug, Default, Clone, Copy, PartialEq, Eq)]
pub struct Drained {
    /// Truths arrived: the plant is alive and running.
    pub plant_data: bool,
    /// The latest tick among them (`CLOCK_MONOTONIC` ns): the loop's phase.
    pub newest_tick_ns: Option<u64>,
}

impl<S: Service> IoxTapPort<S> {
    /// Subscribes to the streams as `process` (the monitor).
    pub fn open(link: &Link<S>, process: Process, buffer: usize) -> Result<Self> {
        let port = IoxTapPort {
            truths: Incoming::open(link, buffer, false)?,
            // In lockstep a controller of another language may send its telemetry one
            // by one: the monitor takes both.
            telemetry: Incoming::open(link, buffer, true)?,
            events: link.subscriber(buffer)?,
            control: Control::open(link, process, link::instance_id())?,
        };
        Ok(port)
    }

    /// Hands every queued sample to `tap` (in data-path order: truths with their states,
    /// telemetry, events) and every announcement to `announced`.
    pub fn drain(
        &self,
        tap: &mut impl super::Tap,
        mut announced: impl FnMut(&Announce),
    ) -> Result<Drained> {
        // By reference: the tap copies what it keeps, once.
        let mut newest_tick_ns = None;
        let truths = self.truths.drain(|t| {
            newest_tick_ns = newest_tick_ns.max(Some(t.stamps.tick_ns));
            tap.state(&t.state);
            tap.truth(t)
        })?;
        self.telemetry.drain(|m| tap.telemetry(m))?;
        while receive_with(&self.events, |e| tap.event(e))? {}
        while let Some(a) = self.control.next()? {
            announced(&a);
        }
        Ok(Drained {
            plant_data: truths > 0,
            newest_tick_ns,
        })
    }
}

/// A read-only viewer's ports (`hil top`): every stream of the run and nothing else. It
/// publishes nothing, not even on `control`, whose publisher and subscriber slots the
/// run's own processes use up; one more subscriber per stream is its whole cost to the
/// loop (in real time a full viewer queue overwrites its oldest sample, never blocks).
pub struct IoxViewPort<S: Service = link::Ipc> {
    states: Sub<State, S>,
    torques: Sub<Torque, S>,
    truths: Incoming<Truth, S>,
    telemetry: Incoming<Telemetry, S>,
    events: Sub<Event, S>,
}

impl<S: Service> IoxViewPort<S> {
    pub fn open(link: &Link<S>, buffer: usize) -> Result<Self> {
        Ok(IoxViewPort {
            states: link.subscriber(buffer)?,
            torques: link.subscriber(buffer)?,
            truths: Incoming::open(link, buffer, false)?,
            telemetry: Incoming::open(link, buffer, true)?,
            events: link.subscriber(buffer)?,
        })
    }

    /// Hands every queued sample to `tap`, in data-path order; the number of samples.
    pub fn drain(&self, tap: &mut impl super::Tap) -> Result<u64> {
        let mut n = 0;
        while let Some(s) = receive(&self.states)? {
            tap.state(&s);
            n += 1;
        }
        while let Some(t) = receive(&self.torques)? {
            tap.torque(&t);
            n += 1;
        }
        n += self.truths.drain(|t| tap.truth(t))?;
        n += self.telemetry.drain(|m| tap.telemetry(m))?;
        while let Some(e) = receive(&self.events)? {
            tap.event(&e);
            n += 1;
        }
        Ok(n)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::link::{Delivery, Local};
    use crate::wait::WaitStrategy;

    /// A hello of another contract version never reaches the plant's policy (so it cannot
    /// re-arm it) and is reported with the peer's version; one of this version is passed on.
    #[test]
    fn a_hello_of_another_contract_is_refused_and_reported() -> Result<()> {
        let run = format!("t-contract-{}", std::process::id());
        let link = Link::<Local>::open_as(&run, Process::Plant, Delivery::DropWhenFull)?;
        let wait = WaitConfig {
            strategy: WaitStrategy::Spin,
            spin_ns: 0,
            wake_early_ns: 0,
            margin: crate::margin::MarginMode::Fixed,
        };
        let mut plant = IoxPlantPort::open(&link, wait)?;
        let peer = Link::<Local>::open_as(&run, Process::Controller, Delivery::DropWhenFull)?;
        let control: Pub<Announce, Local> = peer.publisher()?;
        let events: Sub<Event, Local> = peer.subscriber(16)?;
        let hello = |id, contract| Announce {
            instance_id: id,
            contract,
            ..link::announce(Process::Controller, AnnounceKind::Hello, id, 0)
        };
        publish(&control, hello(7, CONTRACT_VERSION + 1))?;
        publish(&control, hello(8, CONTRACT_VERSION))?;
        let mut announced = Vec::new();
        plant.poll_announced(&mut |id| announced.push(id))?;
        assert_eq!(announced, [8]);
        let refused = receive(&events)?.expect("a refusal event");
        assert_eq!(refused.kind, EventKind::ContractRefused as u32);
        assert_eq!(refused.value, u64::from(CONTRACT_VERSION + 1));
        assert!(receive(&events)?.is_none(), "one refusal only");
        Ok(())
    }
}
