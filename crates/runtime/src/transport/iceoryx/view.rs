//! A read-only viewer's iceoryx2 ports (`hil top`).

use crate::link::{self, Link, Sub, receive};
use crate::transport::Tap;
use crate::transport::monitoring::Incoming;
use anyhow::Result;
use iceoryx2::prelude::*;
use ipc_types::messages::{Event, State, Telemetry, Torque, Truth};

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
    pub fn drain(&self, tap: &mut impl Tap) -> Result<u64> {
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
