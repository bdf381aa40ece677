//! iceoryx2 zero-copy services: each message is written in place in shared memory and
//! never serialised. Each pub-sub topic is paired with an event service so a waiting
//! side can sleep until its sample arrives ([`crate::wait`]). Generic over the service
//! flavour: `Ipc` between the processes of a run, `Local` between threads of one process.
//!
//! Besides carrying cycles, the ends hold the run's start-up handshake (cycle 0 waits
//! until the peers' ports are connected: a sample sent before its subscriber exists is
//! lost), the announcements (hello, started, run end, goodbye) and the clean end.
//!
//! One port type per file: [`IoxPlantPort`], [`IoxControllerPort`], [`IoxTapPort`] (the
//! monitor), [`IoxViewPort`] (a read-only viewer); [`Control`] is every process's side
//! of the announcements, [`PreloanedPublisher`] a publisher that loans ahead.

mod control;
mod controller;
mod plant;
mod preloaned;
mod tap;
mod view;

pub use control::Control;
pub use controller::IoxControllerPort;
pub use plant::IoxPlantPort;
pub use preloaned::PreloanedPublisher;
pub use tap::{DrainReport, IoxTapPort};
pub use view::IoxViewPort;

use crate::link::Link;
use crate::margin::{MarginMode, WakeMargin};
use crate::namespace::PeerState;
use crate::wait::{WaitStrategy, Waiter};
use anyhow::Result;
use iceoryx2::prelude::*;
use ipc_types::messages::Process;
use ipc_types::services::Wake;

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
    pub(crate) fn waiter<S: Service>(self, link: &Link<S>, wake: Wake) -> Result<Waiter<S>>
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

/// Whether `process` of the run is alive (the plant's `finish` waits for its peers).
pub fn alive(link: &Link, process: Process) -> Result<bool> {
    Ok(matches!(link.peer(process)?, PeerState::Alive(_)))
}
