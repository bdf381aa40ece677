//! The controller's iceoryx2 ports: state in, torque and telemetry out, its events and
//! announcements.

use super::{Control, PreloanedPublisher, WaitConfig};
use crate::clock::now_ns;
use crate::link::{self, Link, Pub, Sub, publish, receive};
use crate::node::ControllerReply;
use crate::transport::monitoring::Outgoing;
use crate::transport::{ControllerPort, stamp};
use crate::wait::{OwedWake, WaitOutcome, Waiter};
use anyhow::Result;
use iceoryx2::prelude::*;
use ipc_types::messages::{AnnounceKind, Event, Process, State, Telemetry, Torque, torque_flags};
use ipc_types::services::{CONTROLLER_STATE_BUFFER, Wake};

/// The controller's ports.
pub struct IoxControllerPort<S: Service = link::Ipc> {
    states: Sub<State, S>,
    torque: PreloanedPublisher<Torque, S>,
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
            torque: PreloanedPublisher::new(link.publisher()?),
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

    /// Sends a reply's telemetry alone (its torque went by another transport).
    pub fn send_telemetry(&mut self, telemetry: &Telemetry) -> Result<()> {
        self.telemetry.send(telemetry)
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

    fn wait_state_warming(
        &mut self,
        expected_ns: Option<u64>,
        until_ns: u64,
        warm: &mut dyn FnMut(),
    ) -> Result<WaitOutcome<(State, u64)>> {
        let states = &self.states;
        let owed = Some(&mut self.torque_ready);
        self.state_waiter
            .wait_owing(owed, Some(warm), expected_ns, Some(until_ns), || {
                Ok(receive(states)?.map(|state| (state, now_ns())))
            })
    }

    fn send_answer(&mut self, answered: &mut ControllerReply) -> Result<()> {
        if self.state_waiter.take_stall_ns() > 0 {
            answered.torque.flags |= torque_flags::HOST_STALL;
        }
        stamp(answered, now_ns());
        self.torque.send(answered.torque)?;
        self.torque_ready.owe();
        self.telemetry.send(&answered.telemetry)
    }
}
