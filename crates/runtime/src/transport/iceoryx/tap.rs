//! The monitor's iceoryx2 ports.

use super::Control;
use crate::link::{self, Link, Sub, receive_with};
use crate::transport::Tap;
use crate::transport::monitoring::Incoming;
use anyhow::Result;
use iceoryx2::prelude::*;
use ipc_types::messages::{Announce, Event, Process, Telemetry, Truth};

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
pub struct DrainReport {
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
        tap: &mut impl Tap,
        mut announced: impl FnMut(&Announce),
    ) -> Result<DrainReport> {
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
        Ok(DrainReport {
            plant_data: truths > 0,
            newest_tick_ns,
        })
    }
}
