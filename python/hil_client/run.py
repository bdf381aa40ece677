"""One process's connection to a run: its iceoryx2 node under the run's prefix, ports
with the run's QoS (read from the contract), announcements, waits and liveness.

Every port checks its ctypes class against the contract before it is opened, so a
wrong layout is refused at connect, before a single sample is written."""

import ctypes
import os
import select
import signal
import threading
import time

import iceoryx2 as iox2

from . import messages
from .clock import now_ns
from .contract import Contract, ContractError


class HilError(Exception):
    """A user's or a run's mistake: one line, the process exits non-zero."""


class Run:
    """The run `run_id` in `mode` (`lockstep` or `realtime`), joined as `process`."""

    def __init__(self, contract: Contract, run_id: str, mode: str, process: str = "controller",
                 wait: str = "hybrid", spin_ns: int = 150_000, wake_early_ns: int = 100_000):
        self.contract = contract
        self.run_id = run_id
        self.mode = mode
        self.process = process
        self.services = contract.services
        if wait not in ("hybrid", "event", "spin"):
            raise HilError(f"unknown wait strategy `{wait}` (expected event, spin or hybrid)")
        self.wait, self.spin_ns, self.wake_early_ns = wait, spin_ns, wake_early_ns
        self._check_run_id(run_id)
        self.delivery = next((d for d in self.services["delivery"] if d["mode"] == mode), None)
        if self.delivery is None:
            raise HilError(f"unknown mode `{mode}` (expected lockstep or realtime)")
        self.config = iox2.config.default()
        self.config.global_cfg.prefix = iox2.FileName.new(
            self.services["prefix"].replace("{run_id}", run_id))
        self.instance_id = (os.getpid() << 32) | (now_ns() & 0xFFFF_FFFF)
        self._remove_dead_nodes()
        try:
            self.node = (iox2.NodeBuilder.new()
                         .name(iox2.NodeName.new(process))
                         .config(self.config)
                         .signal_handling_mode(iox2.SignalHandlingMode.Disabled)
                         .create(iox2.ServiceType.Ipc))
        except Exception as e:
            raise HilError(f"cannot create the iceoryx2 node `{process}` of run `{run_id}`: {e!r}")
        self._control_out = self.publisher("control", messages.Announce)
        self._control_in = self.subscriber("control", messages.Announce,
                                           self._buffer("control"))

    # Names and settings ------------------------------------------------------------

    def _check_run_id(self, run_id: str) -> None:
        extra = self.services["run_id_extra_chars"]
        if not (0 < len(run_id) <= self.services["max_run_id_len"]) or any(
                not (c.isascii() and (c.isalnum() or c in extra)) for c in run_id):
            raise HilError(f"run id `{run_id}` must be 1 to {self.services['max_run_id_len']} "
                           f"letters, digits or one of `{extra}`")

    def _name(self, topic: str):
        name = self.services["service_name"].replace("{run_id}", self.run_id)
        return iox2.ServiceName.new(name.replace("{topic}", topic))

    def _buffer(self, role: str) -> int:
        return next(b["value"] for b in self.services["subscriber_buffers"] if b["name"] == role)

    def _service(self, topic: str, cls):
        layout = next((t for t in self.services["topics"] if t["topic"] == topic), None)
        if layout is None:
            raise HilError(f"the contract has no topic `{topic}`")
        self.contract.check(cls, layout["payload"])
        s = self.services
        try:
            return (self.node.service_builder(self._name(topic))
                    .publish_subscribe(cls)
                    .max_publishers(s["max_publishers"])
                    .max_subscribers(s["max_subscribers"])
                    .max_nodes(s["max_nodes"])
                    .history_size(layout["history_size"])
                    .subscriber_max_buffer_size(layout["subscriber_max_buffer_size"])
                    .subscriber_max_borrowed_samples(s["subscriber_max_borrowed_samples"])
                    .enable_safe_overflow(self.delivery["safe_overflow"])
                    .open_or_create()), layout
        except Exception as e:
            raise HilError(f"cannot open service {self._name(topic).to_string()}: {e!r}")

    # Ports -------------------------------------------------------------------------

    def publisher(self, topic: str, cls):
        """A publisher of `cls` (checked against the contract's payload of `topic`)."""
        service, _ = self._service(topic, cls)
        strategy = (iox2.BackpressureStrategy.RetryUntilDelivered
                    if self.delivery["backpressure"] == "retry_until_delivered"
                    else iox2.BackpressureStrategy.DiscardData)
        return (service.publisher_builder()
                .backpressure_strategy(strategy)
                .max_loaned_samples(self.services["publisher_max_loaned_samples"])
                .create())

    def subscriber(self, topic: str, cls, buffer: int):
        service, layout = self._service(topic, cls)
        return (service.subscriber_builder()
                .buffer_size(buffer)
                .history_request(layout["history_size"])
                .create())

    def _event(self, wake: str):
        s = self.services
        try:
            return (self.node.service_builder(self._name(wake)).event()
                    .max_notifiers(s["max_notifiers"])
                    .max_listeners(s["max_listeners"])
                    .max_nodes(s["max_nodes"])
                    .open_or_create())
        except Exception as e:
            raise HilError(f"cannot open event service {self._name(wake).to_string()}: {e!r}")

    def notifier(self, announces: str):
        """The notifier of the wake-up event paired with topic `announces`."""
        return self._event(self._wake(announces)).notifier_builder().create()

    def listener(self, announces: str):
        return self._event(self._wake(announces)).listener_builder().create()

    def _wake(self, topic: str) -> str:
        return next(w["name"] for w in self.services["wake"] if w["announces"] == topic)

    # Announcements and events ------------------------------------------------------

    def announce(self, kind: str, cycles: int = 0) -> None:
        c = self.contract
        publish(self._control_out, messages.Announce(
            process=c.value("Process", self.process), kind=c.value("AnnounceKind", kind),
            pid=os.getpid(), contract=messages.CONTRACT_VERSION,
            instance_id=self.instance_id, stamp_ns=now_ns(), cycles=cycles))

    def announcements(self):
        """Every announcement received since the last call."""
        out = []
        while (a := receive(self._control_in, messages.Announce)) is not None:
            out.append(a)
        return out

    # Liveness ----------------------------------------------------------------------

    def _nodes(self):
        """(name, pid, alive) of every node of the run."""
        found = []
        for state in iox2.Node.list(iox2.ServiceType.Ipc, self.config):
            alive = isinstance(state, iox2.NodeState.Alive)
            if not (alive or isinstance(state, iox2.NodeState.Dead)):
                continue
            details = state[0].details
            if details is not None:
                found.append((details.name.as_str(), details.process_id, alive))
        return found

    def _remove_dead_nodes(self) -> None:
        """What killed processes of this run left behind (their ports hold slots)."""
        for state in iox2.Node.list(iox2.ServiceType.Ipc, self.config):
            if isinstance(state, iox2.NodeState.Dead):
                try:
                    state[0].blocking_remove_stale_resources(iox2.Duration.from_secs(2))
                except Exception:
                    pass  # another process may be cleaning it up

    def peer(self, process: str):
        """('alive', pid), ('dead', pid) or ('absent', None) for `process`'s node."""
        result = ("absent", None)
        for name, pid, alive in self._nodes():
            if name == process and pid != os.getpid():
                if alive and process_running(pid):
                    return ("alive", pid)
                result = ("dead", pid)
        return result


def process_running(pid: int) -> bool:
    """Running, and not a zombie whose node still looks alive."""
    try:
        with open(f"/proc/{pid}/stat") as f:
            state = f.read().rsplit(") ", 1)[1][:1]
    except (OSError, IndexError):
        return False
    return state not in ("Z", "X")


def publish(publisher, payload) -> None:
    publisher.loan_uninit().write_payload(payload).send()


def receive(subscriber, cls):
    """The next sample as a copy (the shared-memory sample is released at once), or None."""
    sample = subscriber.receive()
    if sample is None:
        return None
    value = cls.from_buffer_copy(sample.payload().contents)
    sample.delete()
    return value


class ControllerPorts:
    """The controller's side of a run: states in; torque, telemetry and events out; the
    wake-up events; hello said once the ports exist (the plant starts cycle 0 when they
    are connected, and re-arms only for a controller that announced itself)."""

    def __init__(self, run: Run):
        self.run = run
        self.states = run.subscriber("state", messages.State, run._buffer("controller_state"))
        self.torque = run.publisher("torque", messages.Torque)
        self.telemetry = run.publisher("telemetry", messages.Telemetry)
        self.events = run.publisher("events", messages.Event)
        self.torque_ready = run.notifier("torque")
        self.state_ready = run.listener("state")
        self._loaned = None
        run.announce("hello")

    def prepare(self) -> None:
        """Loans the torque's sample before the wait, so answering is write and send."""
        if self._loaned is None:
            self._loaned = self.torque.loan_uninit()

    def _poll(self):
        state = receive(self.states, messages.State)
        return None if state is None else (state, now_ns())

    def wait_state(self, expected_ns, until_ns, stop=lambda: False):
        """(state, received_ns), or None when `until_ns` passed or `stop()` holds.
        `hybrid` sleeps until shortly before the expected state and spins through its
        arrival; `event` sleeps on the wake-up event; `spin` polls."""
        got = self._poll()
        if got:
            return got
        run = self.run
        if run.wait == "spin":
            spin_until = until_ns
        elif run.wait == "event":
            spin_until = 0
        elif expected_ns is not None:
            # A clock sleep, not the event: the listener's timed wait rounds its timeout
            # to milliseconds, and the state is not due before `expected_ns` anyway.
            ahead = min(expected_ns - run.wake_early_ns, until_ns) - now_ns()
            if ahead > 0:
                time.sleep(ahead / 1e9)
                got = self._poll()
                if got:
                    return got
            spin_until = max(expected_ns, now_ns()) + run.spin_ns
        else:
            spin_until = now_ns() + run.spin_ns
        while True:
            got = self._poll()
            if got:
                return got
            now = now_ns()
            if now >= until_ns or stop():
                return None
            if now < spin_until:
                continue
            # Woken by the state's notification; the timeout only bounds the check.
            timeout = max(min(until_ns - now, 50_000_000), 1_000)
            try:
                self.state_ready.timed_wait(iox2.Duration.from_nanos(timeout))
            except iox2.ListenerWaitError:
                pass  # a signal (e.g. SIGCONT after a stop) ended the sleep

    def send(self, torque, telemetry) -> None:
        """Stamps both with the send time, sends the torque, wakes the plant, then sends
        the telemetry (off the critical path)."""
        stamp = now_ns()
        torque.stamp_ns = stamp
        telemetry.stamp_ns = stamp
        sample, self._loaned = self._loaned, None
        if sample is None:
            sample = self.torque.loan_uninit()
        sample.write_payload(torque).send()
        self.torque_ready.notify()
        publish(self.telemetry, telemetry)

    def send_event(self, kind: str, seq: int, t: float, value: int) -> None:
        c = self.run.contract
        publish(self.events, messages.Event(
            seq=seq, stamp_ns=now_ns(), t=t, kind=c.value("EventKind", kind),
            source=c.value("Process", self.run.process), value=value))

    def run_ended(self) -> bool:
        c = self.run.contract
        plant, end = c.value("Process", "plant"), c.value("AnnounceKind", "run_end")
        return any(a.process == plant and a.kind == end for a in self.run.announcements())

    def close(self) -> None:
        self._loaned = None


def mlockall() -> None:
    """Locks current and future pages (MCL_CURRENT | MCL_FUTURE)."""
    libc = ctypes.CDLL(None, use_errno=True)
    if libc.mlockall(1 | 2) != 0:
        raise OSError(ctypes.get_errno(), "mlockall refused")


def minimise_timer_slack() -> None:
    """A 1 ns timer slack (PR_SET_TIMERSLACK): the default 50 us smears every sleep."""
    libc = ctypes.CDLL(None, use_errno=True)
    libc.prctl(29, ctypes.c_ulong(1), ctypes.c_ulong(0), ctypes.c_ulong(0), ctypes.c_ulong(0))


def die_with_supervisor() -> None:
    """Started by a supervisor (HIL_SUPERVISOR_PID), end with it: SIGTERM when it dies,
    and a supervisor already gone counts too. Started directly, the kernel sends it
    (PR_SET_PDEATHSIG); through a wrapper that stays (a shell without `exec`) the parent
    is the wrapper, so the supervisor is looked for among the ancestors and watched
    through a pidfd."""
    supervisor = os.environ.get("HIL_SUPERVISOR_PID")
    if not supervisor:
        return
    supervisor = int(supervisor)
    libc = ctypes.CDLL(None, use_errno=True)
    libc.prctl(1, ctypes.c_ulong(15), ctypes.c_ulong(0), ctypes.c_ulong(0), ctypes.c_ulong(0))
    if os.getppid() == supervisor:
        return
    # Opened before the ancestry is checked: a supervisor found among the ancestors then
    # is the process the pidfd refers to, not a later one with its pid.
    try:
        pidfd = os.pidfd_open(supervisor)
    except OSError:
        os.kill(os.getpid(), signal.SIGTERM)
        return
    if supervisor not in ancestors():
        os.close(pidfd)
        os.kill(os.getpid(), signal.SIGTERM)
        return

    def watch() -> None:
        select.select([pidfd], [], [])
        os.kill(os.getpid(), signal.SIGTERM)

    threading.Thread(target=watch, name="supervisor-watch", daemon=True).start()


def ancestors() -> list:
    """The pids above this process, its parent first, up to (not including) pid 1."""
    found, pid = [], os.getppid()
    while pid > 1 and pid not in found:
        found.append(pid)
        try:
            with open(f"/proc/{pid}/stat") as f:
                stat = f.read()
        except OSError:
            break
        # `pid (comm) state ppid ...`: the command may hold spaces and parentheses.
        pid = int(stat[stat.rindex(")") + 1:].split()[1])
    return found


__all__ = ["ContractError", "ControllerPorts", "HilError", "Run", "publish", "receive"]
