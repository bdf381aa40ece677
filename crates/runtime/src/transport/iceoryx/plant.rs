//! The plant's iceoryx2 ports: state out, torque in, truth and events to the monitor,
//! the start-up handshake and the clean end.

use super::{Control, PreloanedPublisher, WaitConfig};
use crate::link::{self, Link, Pub, Sub, publish, receive};
use crate::node::{Answer, AnswerWait};
use crate::transport::PlantPort;
use crate::transport::monitoring::Outgoing;
use crate::wait::{OwedWake, WaitOutcome, Waiter};
use anyhow::{Result, bail};
use iceoryx2::prelude::*;
use ipc_types::CONTRACT_VERSION;
use ipc_types::messages::{
    Announce, AnnounceKind, Event, EventKind, Process, State, Torque, Truth, TruthBatch,
};
use ipc_types::services::{PLANT_TORQUE_BUFFER, Wake};
use std::time::{Duration, Instant};

/// The plant's ports.
pub struct IoxPlantPort<S: Service = link::Ipc> {
    state: PreloanedPublisher<State, S>,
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
            state: PreloanedPublisher::new(link.publisher()?),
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
        self.await_monitors(link, monitors, timeout)
    }

    /// [`IoxPlantPort::handshake`] of a plant whose controller does not use these ports
    /// (it is called in place): announces the plant and waits for the monitors only.
    pub fn handshake_monitors(
        &mut self,
        link: &Link<S>,
        monitors: usize,
        timeout: Duration,
    ) -> Result<()> {
        self.control.say(AnnounceKind::Hello, 0)?;
        self.await_monitors(link, monitors, timeout)
    }

    fn await_monitors(&mut self, link: &Link<S>, monitors: usize, timeout: Duration) -> Result<()> {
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

    fn wait_answer(&mut self, mut wait: AnswerWait<'_>) -> Result<WaitOutcome<Answer>> {
        let torque = &self.torque;
        let owed = Some(&mut self.state_ready);
        self.torque_waiter
            .wait_owing(owed, None, None, Some(wait.until_ns), || {
                while let Some(torque) = receive(torque)? {
                    if let Some(answer) = wait.offer_received(torque) {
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
