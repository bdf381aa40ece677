//! A process's side of the run's announcements (`control`).

use crate::link::{self, Link, Pub, Sub, publish, receive};
use anyhow::Result;
use iceoryx2::prelude::*;
use ipc_types::messages::{Announce, AnnounceKind, Process};
use ipc_types::services::CONTROL_HISTORY;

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
