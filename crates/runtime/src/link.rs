//! The iceoryx2 wiring every process uses: one node per process under the run's own
//! prefix, and ports with the run's QoS. Kept in one place so plant, controller and
//! monitor cannot disagree on a setting. Generic over the iceoryx2 service flavour:
//! [`Ipc`] between processes (what runs use), [`Local`] between threads of one process
//! (a benchmark row).

use crate::namespace::{self, PeerState};
use crate::stall_guard::StallGuard;
use crate::{run_files, termination};
use anyhow::{Result, anyhow, bail};
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use iceoryx2::service::port_factory::publish_subscribe::PortFactory as PubSubFactory;
use ipc_types::messages::{
    Announce, Event, State, Telemetry, TelemetryBatch, Torque, Truth, TruthBatch,
};
use ipc_types::messages::{AnnounceKind, EventKind, Process};
use ipc_types::services::{self, Topic, Wake};
use std::fmt::Debug;
use std::time::{Duration, Instant};

/// Inter-process, single-threaded ports: the flavour of every run.
pub type Ipc = ipc::Service;
/// Ports between threads of one process.
pub type Local = local::Service;
/// A publisher of one message type on this run.
pub type Pub<T, S = Ipc> = Publisher<S, T, ()>;
/// A subscriber of one message type on this run.
pub type Sub<T, S = Ipc> = Subscriber<S, T, ()>;

/// How monitoring streams behave when the monitor falls behind.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Delivery {
    /// Lockstep: nothing may be lost (the metrics must match the in-process run bit for
    /// bit), so a full monitor buffer makes the sender wait.
    Lossless,
    /// Real time: the loop must never wait for the monitor; a full buffer drops the
    /// sample and the monitor reports the gap (by sequence number) as `lost`.
    DropWhenFull,
}

impl Delivery {
    /// The services' settings for this delivery, as the contract states them.
    pub fn qos(self) -> services::DeliveryQos {
        match self {
            Delivery::Lossless => services::LOCKSTEP_DELIVERY,
            Delivery::DropWhenFull => services::REALTIME_DELIVERY,
        }
    }
}

/// A message type and the topic it travels on.
pub trait Message: Debug + ZeroCopySend + Copy + 'static {
    const TOPIC: Topic;
}
macro_rules! on_topic {
    ($($message:ty => $topic:ident),+) => {
        $(impl Message for $message {
            const TOPIC: Topic = Topic::$topic;
        })+
    };
}
on_topic!(State => State, Torque => Torque, Truth => Truth, Telemetry => Telemetry,
          TruthBatch => TruthBatch, TelemetryBatch => TelemetryBatch, Event => Events,
          Announce => Control);

/// One process's (or thread's) connection to a run.
pub struct Link<S: Service = Ipc> {
    run_id: String,
    /// The run's iceoryx2 namespace on this host ([`namespace::local_id`]).
    local_id: String,
    delivery: Delivery,
    node: Node<S>,
}

impl Link<Ipc> {
    /// Creates this process's node in the run's namespace, after refusing a namespace
    /// with another user's files in it and removing resources that dead processes of an
    /// earlier, killed run left behind. The run's shared memory is then closed to other
    /// users (iceoryx2 leaves one file writable by everyone).
    pub fn open(run_id: &str, process: Process, delivery: Delivery) -> Result<Link> {
        namespace::check_owned(run_id)?;
        namespace::remove_dead_nodes(run_id)?;
        let link = Link::open_as(run_id, process, delivery)?;
        run_files::close_to_others(&link.local_id)?;
        Ok(link)
    }

    /// Whether a peer process's node is alive, dead (killed without cleanup) or absent.
    pub fn peer(&self, process: Process) -> Result<PeerState> {
        namespace::peer(&self.run_id, process)
    }
}

impl<S: Service> Link<S> {
    /// A node of flavour `S` in the run's namespace.
    pub fn open_as(run_id: &str, process: Process, delivery: Delivery) -> Result<Link<S>> {
        let config = namespace::run_config(run_id)?;
        let local_id = namespace::local_id(run_id)?;
        let name = NodeName::new(process.as_str()).map_err(|e| anyhow!("bad node name: {e:?}"))?;
        let _bound = StallGuard::arm(
            format!("creating the iceoryx2 node of {process} in run `{run_id}`"),
            &local_id,
        );
        let node = NodeBuilder::new()
            .name(&name)
            .config(&config)
            // We handle SIGINT/SIGTERM ourselves (see `termination`), uniformly in all loops.
            .signal_handling_mode(SignalHandlingMode::Disabled)
            .create::<S>()
            .map_err(|e| anyhow!("cannot create iceoryx2 node for {process}: {e:?}"))?;
        Ok(Link {
            run_id: run_id.to_string(),
            local_id,
            delivery,
            node,
        })
    }

    pub fn run_id(&self) -> &str {
        &self.run_id
    }

    /// Cycles of truth and telemetry sent in one sample in this run's mode (1: each at
    /// once, on the per-cycle topics).
    pub fn monitor_batch(&self) -> usize {
        self.delivery.qos().monitor_batch
    }

    fn service_name(&self, topic: &str) -> Result<ServiceName> {
        ServiceName::new(&services::service_name(&self.run_id, topic))
            .map_err(|e| anyhow!("bad service name for topic {topic}: {e:?}"))
    }

    /// Opens (or creates) the pub-sub service of `T` with the run's QoS. Every process
    /// asks for the same settings, so whoever comes first creates it.
    pub fn service<T: Message>(&self) -> Result<PubSubFactory<S, T, ()>> {
        let name = self.service_name(T::TOPIC.as_str())?;
        let _bound = StallGuard::arm(
            format!("opening service {} of run `{}`", name.as_str(), self.run_id),
            &self.local_id,
        );
        self.node
            .service_builder(&name)
            .publish_subscribe::<T>()
            .max_publishers(services::MAX_PUBLISHERS)
            .max_subscribers(services::MAX_SUBSCRIBERS)
            .max_nodes(services::MAX_NODES)
            .history_size(T::TOPIC.history_size())
            .subscriber_max_buffer_size(T::TOPIC.max_buffer())
            .subscriber_max_borrowed_samples(services::SUBSCRIBER_MAX_BORROWED_SAMPLES)
            .enable_safe_overflow(self.delivery.qos().safe_overflow)
            .open_or_create()
            .map_err(|e| anyhow!("cannot open service {}: {e:?}", name.as_str()))
    }

    pub fn publisher<T: Message>(&self) -> Result<Pub<T, S>> {
        let strategy = if self.delivery.qos().retry_until_delivered {
            BackpressureStrategy::RetryUntilDelivered
        } else {
            BackpressureStrategy::DiscardData
        };
        self.service::<T>()?
            .publisher_builder()
            .backpressure_strategy(strategy)
            .max_loaned_samples(services::PUBLISHER_MAX_LOANED_SAMPLES)
            .create()
            .map_err(|e| anyhow!("cannot create {} publisher: {e:?}", T::TOPIC.as_str()))
    }

    /// A subscriber queueing up to `buffer` samples (history is requested on `control`).
    pub fn subscriber<T: Message>(&self, buffer: usize) -> Result<Sub<T, S>> {
        self.service::<T>()?
            .subscriber_builder()
            .buffer_size(buffer)
            .history_request(T::TOPIC.history_size())
            .create()
            .map_err(|e| anyhow!("cannot create {} subscriber: {e:?}", T::TOPIC.as_str()))
    }

    fn event_service(
        &self,
        wake: Wake,
    ) -> Result<iceoryx2::service::port_factory::event::PortFactory<S>> {
        let name = self.service_name(wake.as_str())?;
        let _bound = StallGuard::arm(
            format!(
                "opening event service {} of run `{}`",
                name.as_str(),
                self.run_id
            ),
            &self.local_id,
        );
        self.node
            .service_builder(&name)
            .event()
            .max_notifiers(services::MAX_NOTIFIERS)
            .max_listeners(services::MAX_LISTENERS)
            .max_nodes(services::MAX_NODES)
            .open_or_create()
            .map_err(|e| anyhow!("cannot open event service {}: {e:?}", name.as_str()))
    }

    pub fn notifier(&self, wake: Wake) -> Result<Notifier<S>> {
        self.event_service(wake)?
            .notifier_builder()
            .create()
            .map_err(|e| anyhow!("cannot create {} notifier: {e:?}", wake.as_str()))
    }

    pub fn listener(&self, wake: Wake) -> Result<Listener<S>> {
        self.event_service(wake)?
            .listener_builder()
            .create()
            .map_err(|e| anyhow!("cannot create {} listener: {e:?}", wake.as_str()))
    }

    /// Subscribers currently connected to `T`'s service.
    pub fn subscribers_of<T: Message>(&self) -> Result<usize> {
        Ok(self
            .service::<T>()?
            .dynamic_config()
            .number_of_subscribers())
    }

    /// Publishers currently connected to `T`'s service.
    pub fn publishers_of<T: Message>(&self) -> Result<usize> {
        Ok(self.service::<T>()?.dynamic_config().number_of_publishers())
    }

    /// Polls `ready` every millisecond until it holds; a peer that does not show up in
    /// `timeout` is an error naming what was awaited, never a hang.
    pub fn wait_until(
        &self,
        what: &str,
        timeout: Duration,
        mut ready: impl FnMut() -> Result<bool>,
    ) -> Result<()> {
        let start = Instant::now();
        loop {
            if ready()? {
                return Ok(());
            }
            if termination::requested() {
                bail!("interrupted while waiting for {what}");
            }
            if start.elapsed() > timeout {
                bail!(
                    "timed out after {:.1} s waiting for {what} (run id `{}`): is it running?",
                    timeout.as_secs_f64(),
                    self.run_id
                );
            }
            std::thread::sleep(Duration::from_millis(1));
        }
    }
}

/// Publishes one message in place: loan, write, send. No serialisation.
#[inline]
pub fn publish<T: Message, S: Service>(publisher: &Pub<T, S>, message: T) -> Result<()> {
    let sample = publisher
        .loan_uninit()
        .map_err(|e| anyhow!("cannot loan a {} sample: {e:?}", T::TOPIC.as_str()))?;
    sample
        .write_payload(message)
        .send()
        .map_err(|e| anyhow!("cannot send {}: {e:?}", T::TOPIC.as_str()))?;
    Ok(())
}

/// Receives one message by value, if any.
#[inline]
pub fn receive<T: Message, S: Service>(subscriber: &Sub<T, S>) -> Result<Option<T>> {
    match subscriber.receive() {
        Ok(Some(sample)) => Ok(Some(*sample.payload())),
        Ok(None) => Ok(None),
        Err(e) => Err(anyhow!("cannot receive {}: {e:?}", T::TOPIC.as_str())),
    }
}

/// Hands the next message to `take` where it lies in shared memory, if there is one
/// (`false` when there was none): a watcher that keeps only parts of a message saves
/// the copy [`receive`] makes.
#[inline]
pub fn receive_with<T: Message, S: Service>(
    subscriber: &Sub<T, S>,
    take: impl FnOnce(&T),
) -> Result<bool> {
    match subscriber.receive() {
        Ok(Some(sample)) => {
            take(sample.payload());
            Ok(true)
        }
        Ok(None) => Ok(false),
        Err(e) => Err(anyhow!("cannot receive {}: {e:?}", T::TOPIC.as_str())),
    }
}

/// An announcement from this process.
pub fn announce(process: Process, kind: AnnounceKind, instance_id: u64, cycles: u64) -> Announce {
    Announce {
        process: process as u32,
        kind: kind as u32,
        pid: std::process::id(),
        contract: ipc_types::CONTRACT_VERSION,
        instance_id,
        stamp_ns: crate::clock::now_ns(),
        cycles,
    }
}

/// An event raised by `source` at cycle `seq`.
pub fn event(source: Process, kind: EventKind, seq: u64, t: f64, value: u64) -> Event {
    Event {
        seq,
        stamp_ns: crate::clock::now_ns(),
        t,
        kind: kind as u32,
        source: source as u32,
        value,
    }
}

/// A number unique to this process incarnation: pid in the high half, start time below.
pub fn instance_id() -> u64 {
    (u64::from(std::process::id()) << 32) | (crate::clock::now_ns() & 0xffff_ffff)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The topic each message is sent on is the one the contract names for its type
    /// (`hil contract --json` lists `Topic::payload`; a foreign process follows that).
    #[test]
    fn every_message_travels_on_the_topic_the_contract_names() {
        fn check<T: Message>() {
            // SAFETY: reading the name has no precondition.
            let name = unsafe { <T as ZeroCopySend>::type_name() };
            assert_eq!(Some(T::TOPIC.payload()), name.strip_prefix("hil::"));
        }
        check::<State>();
        check::<Torque>();
        check::<Truth>();
        check::<Telemetry>();
        check::<TruthBatch>();
        check::<TelemetryBatch>();
        check::<Event>();
        check::<Announce>();
    }
}
