//! The iceoryx2 wiring every process uses: one node per process under the run's own
//! prefix, ports with the run's QoS, the start-up handshake and dead-peer detection.
//! Kept in one place so plant, controller and monitor cannot disagree on a setting.

use crate::messages::{Announce, Event, State, Telemetry, Torque, Truth};
use crate::messages::{AnnounceKind, EventKind, Process};
use crate::services::{self, Topic, Wake};
use anyhow::{Result, anyhow, bail};
use iceoryx2::node::NodeView;
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use iceoryx2::service::port_factory::publish_subscribe::PortFactory as PubSubFactory;
use std::fmt::Debug;
use std::time::{Duration, Instant};

/// The iceoryx2 service flavour: inter-process, single-threaded ports.
pub type Ipc = ipc::Service;
/// A publisher of one message type on this run.
pub type Pub<T> = Publisher<Ipc, T, ()>;
/// A subscriber of one message type on this run.
pub type Sub<T> = Subscriber<Ipc, T, ()>;
/// The sending side of a wake-up event.
pub type WakeNotifier = Notifier<Ipc>;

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

/// A message type and the topic it travels on.
pub trait Message: Debug + ZeroCopySend + Copy + 'static {
    const TOPIC: Topic;
}
impl Message for State {
    const TOPIC: Topic = Topic::State;
}
impl Message for Torque {
    const TOPIC: Topic = Topic::Torque;
}
impl Message for Truth {
    const TOPIC: Topic = Topic::Truth;
}
impl Message for Telemetry {
    const TOPIC: Topic = Topic::Telemetry;
}
impl Message for Event {
    const TOPIC: Topic = Topic::Events;
}
impl Message for Announce {
    const TOPIC: Topic = Topic::Control;
}

/// The iceoryx2 config of a run: defaults plus the run's prefix. Built from
/// `Config::default()` so no config file is needed (and no warning printed).
pub fn run_config(run_id: &str) -> Result<Config> {
    services::validate_run_id(run_id).map_err(|e| anyhow!(e))?;
    let mut config = Config::default();
    config.global.prefix = FileName::new(services::run_prefix(run_id).as_bytes())
        .map_err(|e| anyhow!("run id `{run_id}` does not make a valid file prefix: {e:?}"))?;
    Ok(config)
}

/// A node seen in a run's namespace.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct NodeInfo {
    pub name: String,
    pub pid: u32,
    pub alive: bool,
}

/// Lists the nodes of a run (alive and dead).
pub fn list_nodes(run_id: &str) -> Result<Vec<NodeInfo>> {
    let config = run_config(run_id)?;
    let mut nodes = Vec::new();
    Node::<Ipc>::list(&config, |state| {
        let (details, alive) = match &state {
            NodeState::Alive(view) => (view.details().clone(), true),
            NodeState::Dead(view) => (view.details().clone(), false),
            NodeState::Inaccessible(_) | NodeState::Undefined(_) => (None, false),
        };
        if let Some(d) = details {
            nodes.push(NodeInfo {
                name: d.name().as_str().to_string(),
                pid: d.process_id().value() as u32,
                alive,
            });
        }
        CallbackProgression::Continue
    })
    .map_err(|e| anyhow!("cannot list iceoryx2 nodes: {e:?}"))?;
    Ok(nodes)
}

/// Whether `pid` is a running process: not gone, and not a zombie whose node iceoryx2
/// may still report alive until its parent reaps it.
pub fn process_running(pid: u32) -> bool {
    match std::fs::read_to_string(format!("/proc/{pid}/stat")) {
        Ok(stat) => !stat
            .rsplit_once(") ")
            .is_some_and(|(_, rest)| rest.starts_with('Z') || rest.starts_with('X')),
        Err(_) => false,
    }
}

/// Removes what dead (SIGKILLed) nodes of a run left behind; returns how many were removed.
pub fn remove_dead_nodes(run_id: &str) -> Result<usize> {
    let config = run_config(run_id)?;
    let mut dead = Vec::new();
    Node::<Ipc>::list(&config, |state| {
        if let NodeState::Dead(view) = state {
            dead.push(view);
        }
        CallbackProgression::Continue
    })
    .map_err(|e| anyhow!("cannot list iceoryx2 nodes: {e:?}"))?;
    let count = dead.len();
    for view in dead {
        // Another process may be cleaning the same node; that is fine.
        let _ = view.blocking_remove_stale_resources(Duration::from_secs(2));
    }
    Ok(count)
}

/// Every file of a run in `/dev/shm` and `/tmp/iceoryx2` (empty once a run has ended
/// cleanly or its leftovers were removed).
pub fn run_files(run_id: &str) -> Vec<std::path::PathBuf> {
    fn collect(dir: &std::path::Path, prefix: &str, found: &mut Vec<std::path::PathBuf>) {
        let Ok(entries) = std::fs::read_dir(dir) else {
            return;
        };
        for entry in entries.flatten() {
            let path = entry.path();
            if path.is_dir() {
                collect(&path, prefix, found);
            } else if entry.file_name().to_string_lossy().starts_with(prefix) {
                found.push(path);
            }
        }
    }
    let prefix = services::run_prefix(run_id);
    let mut found = Vec::new();
    for dir in ["/dev/shm", "/tmp/iceoryx2"] {
        collect(std::path::Path::new(dir), &prefix, &mut found);
    }
    found
}

/// The run id in the name of one of a run's files: `hil_<id>_<40-hex hash>_...` for
/// service and management files, `hil_<id>_<node id>.<suffix>` for node files.
fn run_id_of_file(name: &str) -> Option<&str> {
    let rest = name.strip_prefix("hil_")?;
    for (i, _) in rest.match_indices('_') {
        let tail = &rest.as_bytes()[i + 1..];
        if tail.len() > 40 && tail[40] == b'_' && tail[..40].iter().all(u8::is_ascii_hexdigit) {
            return Some(&rest[..i]);
        }
    }
    // Node files: the last `_` followed by decimal digits up to a `.`.
    rest.match_indices('_').rev().find_map(|(i, _)| {
        let digits = rest[i + 1..].split('.').next()?;
        (!digits.is_empty() && digits.bytes().all(|b| b.is_ascii_digit())).then(|| &rest[..i])
    })
}

/// Run ids that have files in `/dev/shm` or `/tmp/iceoryx2` (live runs and leftovers).
pub fn runs_with_files() -> Vec<String> {
    let mut ids = std::collections::BTreeSet::new();
    for dir in ["/dev/shm", "/tmp/iceoryx2/nodes", "/tmp/iceoryx2/services"] {
        for entry in std::fs::read_dir(dir).into_iter().flatten().flatten() {
            let name = entry.file_name().to_string_lossy().into_owned();
            if let Some(id) = run_id_of_file(&name)
                && services::validate_run_id(id).is_ok()
            {
                ids.insert(id.to_string());
            }
        }
    }
    ids.into_iter().collect()
}

#[cfg(test)]
mod tests {
    use super::run_id_of_file;

    #[test]
    fn run_ids_are_read_from_every_kind_of_file_name() {
        let hash = "9204dd183d1c4d8e1ff592a30766ffa6765aa8b5";
        assert_eq!(
            run_id_of_file(&format!("hil_r-1_{hash}_node.0_10_0.global_mgmt")),
            Some("r-1")
        );
        assert_eq!(
            run_id_of_file(&format!("hil_a_b_{hash}_1584565315.data")),
            Some("a_b")
        );
        assert_eq!(
            run_id_of_file("hil_t-x-1-2_7526675645277290117417356233367.node_monitor"),
            Some("t-x-1-2")
        );
        assert_eq!(run_id_of_file("iox2_something"), None);
        assert_eq!(run_id_of_file("hil_nodigits_abc.node"), None);
    }
}

/// Removes what runs whose processes are all gone left behind (killed runs). Runs with
/// a live process are left alone. Returns the run ids cleaned.
pub fn clean_stale_runs(filter: impl Fn(&str) -> bool) -> Result<Vec<String>> {
    let mut cleaned = Vec::new();
    for id in runs_with_files().into_iter().filter(|id| filter(id)) {
        if list_nodes(&id)?
            .iter()
            .any(|n| n.alive && process_running(n.pid))
        {
            continue;
        }
        remove_dead_nodes(&id)?;
        remove_run_files(&id)?;
        cleaned.push(id);
    }
    Ok(cleaned)
}

/// Once no node of a run is left, removes the run's remaining files in `/dev/shm` (the
/// per-prefix management counter iceoryx2 keeps after every port is gone). Returns the
/// paths removed; does nothing while any node of the run exists.
pub fn remove_run_files(run_id: &str) -> Result<Vec<std::path::PathBuf>> {
    if !list_nodes(run_id)?.is_empty() {
        return Ok(Vec::new());
    }
    let prefix = services::run_prefix(run_id);
    let mut removed = Vec::new();
    if let Ok(entries) = std::fs::read_dir("/dev/shm") {
        for entry in entries.flatten() {
            if entry.file_name().to_string_lossy().starts_with(&prefix)
                && std::fs::remove_file(entry.path()).is_ok()
            {
                removed.push(entry.path());
            }
        }
    }
    Ok(removed)
}

/// One process's connection to a run.
pub struct Link {
    run_id: String,
    delivery: Delivery,
    node: Node<Ipc>,
}

impl Link {
    /// Creates this process's node in the run's namespace, after removing resources that
    /// dead processes of an earlier, killed run left behind.
    pub fn open(run_id: &str, process: Process, delivery: Delivery) -> Result<Link> {
        let config = run_config(run_id)?;
        remove_dead_nodes(run_id)?;
        let name = NodeName::new(process.as_str()).map_err(|e| anyhow!("bad node name: {e:?}"))?;
        let node = NodeBuilder::new()
            .name(&name)
            .config(&config)
            // We handle SIGINT/SIGTERM ourselves (see `termination`), uniformly in all loops.
            .signal_handling_mode(SignalHandlingMode::Disabled)
            .create::<Ipc>()
            .map_err(|e| anyhow!("cannot create iceoryx2 node for {process}: {e:?}"))?;
        Ok(Link {
            run_id: run_id.to_string(),
            delivery,
            node,
        })
    }

    fn service_name(&self, topic: &str) -> Result<ServiceName> {
        ServiceName::new(&services::service_name(&self.run_id, topic))
            .map_err(|e| anyhow!("bad service name for topic {topic}: {e:?}"))
    }

    /// Opens (or creates) the pub-sub service of `T` with the run's QoS. Every process
    /// asks for the same settings, so whoever comes first creates it.
    pub fn service<T: Message>(&self) -> Result<PubSubFactory<Ipc, T, ()>> {
        let name = self.service_name(T::TOPIC.as_str())?;
        let lossless = self.delivery == Delivery::Lossless;
        let history = if T::TOPIC == Topic::Control {
            services::CONTROL_HISTORY
        } else {
            0
        };
        self.node
            .service_builder(&name)
            .publish_subscribe::<T>()
            .max_publishers(4)
            .max_subscribers(4)
            .max_nodes(8)
            .history_size(history)
            .subscriber_max_buffer_size(services::MONITOR_BUFFER)
            .subscriber_max_borrowed_samples(2)
            .enable_safe_overflow(!lossless)
            .open_or_create()
            .map_err(|e| anyhow!("cannot open service {}: {e:?}", name.as_str()))
    }

    pub fn publisher<T: Message>(&self) -> Result<Publisher<Ipc, T, ()>> {
        let strategy = match self.delivery {
            Delivery::Lossless => BackpressureStrategy::RetryUntilDelivered,
            Delivery::DropWhenFull => BackpressureStrategy::DiscardData,
        };
        self.service::<T>()?
            .publisher_builder()
            .backpressure_strategy(strategy)
            .max_loaned_samples(2)
            .create()
            .map_err(|e| anyhow!("cannot create {} publisher: {e:?}", T::TOPIC.as_str()))
    }

    /// A subscriber queueing up to `buffer` samples (history is requested on `control`).
    pub fn subscriber<T: Message>(&self, buffer: usize) -> Result<Subscriber<Ipc, T, ()>> {
        let history = if T::TOPIC == Topic::Control {
            services::CONTROL_HISTORY
        } else {
            0
        };
        self.service::<T>()?
            .subscriber_builder()
            .buffer_size(buffer)
            .history_request(history)
            .create()
            .map_err(|e| anyhow!("cannot create {} subscriber: {e:?}", T::TOPIC.as_str()))
    }

    fn event_service(
        &self,
        wake: Wake,
    ) -> Result<iceoryx2::service::port_factory::event::PortFactory<Ipc>> {
        let name = self.service_name(wake.as_str())?;
        self.node
            .service_builder(&name)
            .event()
            .max_notifiers(4)
            .max_listeners(4)
            .max_nodes(8)
            .open_or_create()
            .map_err(|e| anyhow!("cannot open event service {}: {e:?}", name.as_str()))
    }

    pub fn notifier(&self, wake: Wake) -> Result<Notifier<Ipc>> {
        self.event_service(wake)?
            .notifier_builder()
            .create()
            .map_err(|e| anyhow!("cannot create {} notifier: {e:?}", wake.as_str()))
    }

    pub fn listener(&self, wake: Wake) -> Result<Listener<Ipc>> {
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

    /// Whether a peer process's node is alive, dead (killed without cleanup) or absent.
    pub fn peer(&self, process: Process) -> Result<PeerState> {
        let mut state = PeerState::Absent;
        for node in list_nodes(&self.run_id)? {
            if node.name == process.as_str() && node.pid != std::process::id() {
                if node.alive && process_running(node.pid) {
                    return Ok(PeerState::Alive(node.pid));
                }
                state = PeerState::Dead(node.pid);
            }
        }
        Ok(state)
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

/// State of a peer process as iceoryx2 sees it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PeerState {
    Alive(u32),
    Dead(u32),
    Absent,
}

/// Publishes one message in place: loan, write, send. No serialisation.
#[inline]
pub fn publish<T: Message>(publisher: &Publisher<Ipc, T, ()>, message: T) -> Result<()> {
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
pub fn receive<T: Message>(subscriber: &Subscriber<Ipc, T, ()>) -> Result<Option<T>> {
    match subscriber.receive() {
        Ok(Some(sample)) => Ok(Some(*sample.payload())),
        Ok(None) => Ok(None),
        Err(e) => Err(anyhow!("cannot receive {}: {e:?}", T::TOPIC.as_str())),
    }
}

/// An announcement from this process.
pub fn announce(process: Process, kind: AnnounceKind, instance_id: u64, cycles: u64) -> Announce {
    Announce {
        process: process as u32,
        kind: kind as u32,
        pid: std::process::id(),
        _reserved: 0,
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

/// SIGINT/SIGTERM as a flag every loop polls, so each process leaves through its normal
/// exit path (ports dropped, files flushed) instead of dying mid-write.
pub mod termination {
    use std::sync::atomic::{AtomicBool, Ordering};

    static REQUESTED: AtomicBool = AtomicBool::new(false);

    extern "C" fn on_signal(_: libc::c_int) {
        REQUESTED.store(true, Ordering::Relaxed);
    }

    /// Installs the handler for SIGINT and SIGTERM.
    pub fn install() {
        // SAFETY: the handler only stores to an atomic, which is async-signal-safe.
        unsafe {
            libc::signal(libc::SIGINT, on_signal as *const () as libc::sighandler_t);
            libc::signal(libc::SIGTERM, on_signal as *const () as libc::sighandler_t);
        }
    }

    #[inline]
    pub fn requested() -> bool {
        REQUESTED.load(Ordering::Relaxed)
    }
}
