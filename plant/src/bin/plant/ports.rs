//! The plant's ports, its start-up handshake and its clean end of run.

use crate::Args;
use anyhow::{Result, anyhow};
use ipc_types::link::{self, Link, PeerState, Pub, Sub, WakeNotifier, publish, receive};
use ipc_types::messages::{Announce, AnnounceKind, Event, Process, State, Torque, Truth};
use ipc_types::services::{CONTROL_HISTORY, PLANT_TORQUE_BUFFER, Wake};
use ipc_types::wait::Waiter;
use std::time::{Duration, Instant};

pub struct Ports {
    pub state: Pub<State>,
    pub truth: Pub<Truth>,
    pub events: Pub<Event>,
    pub announce: Pub<Announce>,
    pub torque: Sub<Torque>,
    pub control: Sub<Announce>,
    pub state_ready: WakeNotifier,
    pub torque_waiter: Waiter,
    pub instance_id: u64,
    /// Controller ids announced so far, newest last (for the safety policy).
    pub announced_controllers: Vec<u64>,
}

impl Ports {
    pub fn open(link: &Link, args: &Args) -> Result<Ports> {
        let listener = link.listener(Wake::TorqueReady)?;
        Ok(Ports {
            state: link.publisher()?,
            truth: link.publisher()?,
            events: link.publisher()?,
            announce: link.publisher()?,
            torque: link.subscriber(PLANT_TORQUE_BUFFER)?,
            control: link.subscriber(CONTROL_HISTORY)?,
            state_ready: link.notifier(Wake::StateReady)?,
            torque_waiter: Waiter::new(args.looping.wait, listener, args.torque_spin_us * 1000, 0),
            instance_id: link::instance_id(),
            announced_controllers: Vec::new(),
        })
    }

    /// Announcements that arrived since the last call; returns new controller ids.
    pub fn poll_announcements(&mut self) -> Result<Option<u64>> {
        let mut newest = None;
        while let Some(a) = receive(&self.control)? {
            if a.process == Process::Controller as u32 && a.kind == AnnounceKind::Hello as u32 {
                self.announced_controllers.push(a.instance_id);
                newest = Some(a.instance_id);
            }
        }
        Ok(newest)
    }

    /// Samples sent before a subscriber is connected are lost, so cycle 0 waits until
    /// the controller (and the monitor, if expected) have their ports up. Port counts,
    /// not the controller's hello, are the gate: a hello sent before this plant
    /// subscribed reaches it only with the controller's next announcement.
    pub fn handshake(&mut self, link: &Link, args: &Args) -> Result<()> {
        publish(
            &self.announce,
            link::announce(Process::Plant, AnnounceKind::Hello, self.instance_id, 0),
        )?;
        let timeout = Duration::from_secs_f64(args.run.startup_timeout);
        let monitors = usize::from(args.expect_monitor);
        link.wait_until("the controller", timeout, || {
            self.poll_announcements()?;
            Ok(link.publishers_of::<Torque>()? >= 1 && link.subscribers_of::<State>()? > monitors)
        })?;
        if args.expect_monitor {
            link.wait_until("the monitor", timeout, || {
                Ok(link.subscribers_of::<Truth>()? >= 1 && link.subscribers_of::<Event>()? >= 1)
            })?;
        }
        Ok(())
    }

    pub fn announce_start(&self, t0_ns: u64) -> Result<()> {
        let mut a = link::announce(Process::Plant, AnnounceKind::Started, self.instance_id, 0);
        a.stamp_ns = t0_ns;
        publish(&self.announce, a)
    }

    /// Announces the end, then waits until the controller and (if expected) the monitor
    /// said goodbye or are gone: samples of a publisher that has left can no longer be
    /// read, so leaving at once would cut the monitor's last cycles and the controller's
    /// view of the end.
    pub fn finish(&mut self, link: &Link, args: &Args, cycles: u64) -> Result<()> {
        publish(
            &self.announce,
            link::announce(
                Process::Plant,
                AnnounceKind::RunEnd,
                self.instance_id,
                cycles,
            ),
        )?;
        let mut waiting: Vec<Process> = vec![Process::Controller];
        if args.expect_monitor {
            waiting.push(Process::Monitor);
        }
        let start = Instant::now();
        while !waiting.is_empty() {
            while let Some(a) = receive(&self.control)? {
                if a.kind == AnnounceKind::Goodbye as u32 {
                    waiting.retain(|p| *p as u32 != a.process);
                }
            }
            let mut still = Vec::new();
            for p in waiting {
                if matches!(link.peer(p)?, PeerState::Alive(_)) {
                    still.push(p);
                }
            }
            waiting = still;
            if start.elapsed() > Duration::from_secs(20) {
                return Err(anyhow!(
                    "{} did not confirm the end of the run within 20 s",
                    waiting[0]
                ));
            }
            std::thread::sleep(Duration::from_millis(2));
        }
        Ok(())
    }

    pub fn event(
        &self,
        kind: ipc_types::messages::EventKind,
        seq: u64,
        t: f64,
        value: u64,
    ) -> Result<Event> {
        let e = link::event(Process::Plant, kind, seq, t, value);
        publish(&self.events, e)?;
        Ok(e)
    }
}
