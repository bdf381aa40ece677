"""The serving loop of a controller: wait for a state, answer it, repeat; between states,
watch the plant (the run's end, its death, its silence). The same rules as the built-in
controller (docs/CONTRACT.md, "Rules for a controller"), so a controller written on this
behaves like one of ours:

- joining a running plant (first state after cycle 0), restart from the measurement;
- while the plant says it is braked, restart from the measurement every cycle;
- after a gap in the states, re-synchronise with the measurement;
- answer states in order; a telemetry per torque, `count` from 0 per incarnation.
"""

import json
import os
import signal
import sys
import time
from typing import NamedTuple

import numpy as np

from . import messages
from .clock import now_ns
from .delay import DelayInjector
from .run import ControllerPorts, HilError, Run

#: Between states, the run's end and the plant's liveness are checked this often.
CHECK_EVERY_NS = 20_000_000


class Answer(NamedTuple):
    """One sample's torque and what explains it (sequences of `dof` floats). A torque
    alone (the rest None) sends telemetry of zeros but `u`."""

    u: object
    qd: object = None
    e1: object = None
    dhat: object = None
    xhat: object = None
    nominal_acc: object = None


class Settings(NamedTuple):
    """What a supervisor puts in a controller's environment (runner/src/external.rs)."""

    run_id: str
    scenario: str
    mode: str
    wait: str
    out: str
    inject_delay: str
    mlockall: bool
    startup_timeout: float

    @staticmethod
    def from_env() -> "Settings":
        env = os.environ
        missing = [k for k in ("HIL_RUN_ID", "HIL_SCENARIO") if not env.get(k)]
        if missing:
            raise HilError(
                f"{' and '.join(missing)} not set: start this controller through `hil run "
                f"--controller-cmd`, or by hand for a run started with `--controller external`")
        return Settings(
            run_id=env["HIL_RUN_ID"], scenario=env["HIL_SCENARIO"],
            mode=env.get("HIL_MODE", "realtime"), wait=env.get("HIL_WAIT", "hybrid"),
            out=env.get("HIL_OUT", ""), inject_delay=env.get("HIL_INJECT_DELAY", ""),
            mlockall=env.get("HIL_MLOCKALL") == "1",
            startup_timeout=float(env.get("HIL_STARTUP_TIMEOUT", "10")))


_terminate = False


def _on_signal(_signum, _frame):
    global _terminate
    _terminate = True


def install_signal_handlers() -> None:
    """SIGINT, SIGTERM and SIGHUP end the loop through its normal exit (goodbye said)."""
    for s in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):
        signal.signal(s, _on_signal)


def serve(controller, ports: ControllerPorts, rate_hz: float, settings: Settings,
          name: str, plant_silence_s: float = 0.05, plant_timeout_s: float = 10.0):
    """Answers states until the run ends, the plant is lost, or a signal; returns
    (why it ended, states answered)."""
    run = ports.run
    braked = run.contract.bit("plant_flags", "BRAKED")
    period_ns = round(1e9 / rate_hz) if run.mode == "realtime" else None
    injector = (DelayInjector(settings.inject_delay, run.instance_id)
                if settings.inject_delay else None)
    dof = controller.dof
    torque = messages.Torque(controller_id=run.instance_id, dof=dof)
    telemetry = messages.Telemetry(controller_id=run.instance_id, dof=dof)
    answered, expected_ns, last_seq = 0, None, None
    last_heard = time.monotonic()
    stall_reported = loss_reported = False

    def report(value: int) -> None:
        k = last_seq or 0
        ports.send_event("plant_lost", k, k / rate_hz, value)

    while True:
        if _terminate:
            return "interrupted", answered
        ports.prepare()
        got = ports.wait_state(expected_ns, now_ns() + CHECK_EVERY_NS, lambda: _terminate)
        if got is not None:
            state, received_ns = got
            q = np.array(state.q[:dof])
            dq = np.array(state.dq[:dof])
            if last_seq is None and state.seq > 0 or state.flags & braked:
                controller.reset(dq)
            elif last_seq is not None and state.seq != last_seq + 1:
                controller.resync(dq)
            a = controller.answer(state.t, q, dq)
            torque.answers = telemetry.seq = state.seq
            torque.received_ns = received_ns
            telemetry.t, telemetry.count = state.t, answered
            torque.u[:dof] = telemetry.u[:dof] = _floats(a.u)
            if a.qd is not None:
                telemetry.qd[:dof] = _floats(a.qd)
                telemetry.e1[:dof] = _floats(a.e1)
                telemetry.dhat[:dof] = _floats(a.dhat)
                telemetry.xhat[:dof] = _floats(a.xhat)
                telemetry.nominal_acc[:dof] = _floats(a.nominal_acc)
            if injector:
                injector.delay()
            ports.send(torque, telemetry)
            answered += 1
            last_seq, last_heard, stall_reported = state.seq, time.monotonic(), False
            expected_ns = state.stamp_ns + period_ns if period_ns else None
            continue
        if ports.run_ended():
            return "run ended", answered
        alive, pid = run.peer("plant")
        if alive == "absent" and ports.run_ended():
            # The plant ended the run between the two looks.
            return "run ended", answered
        # Its dead node is removed by the first process that leaves the run: a plant that
        # sent states and is gone without ending the run died.
        if alive == "dead" or alive == "absent" and last_seq is not None:
            how = (f"process {pid} died" if alive == "dead"
                   else "its process ended without ending the run")
            if not loss_reported:
                loss_reported = True
                report(0)
                print(f"{name}: plant lost: {how} after cycle {last_seq or 0}", file=sys.stderr)
            return f"plant lost ({f'pid {pid}' if alive == 'dead' else 'gone'})", answered
        silent = time.monotonic() - last_heard
        if last_seq is None and silent > settings.startup_timeout:
            raise HilError(f"no state from a plant within {settings.startup_timeout:.1f} s "
                           f"(run id `{run.run_id}`): is the plant running?")
        if last_seq is not None and silent > plant_timeout_s:
            return f"plant silent for {silent:.1f} s", answered
        if last_seq is not None and silent > plant_silence_s and not stall_reported:
            # A stopped plant is still alive to iceoryx2: only its silence shows it.
            stall_reported = True
            report(1)
            print(f"{name}: plant silent for {silent * 1e3:.0f} ms after cycle {last_seq} "
                  "(stalled?)", file=sys.stderr)


def _floats(values) -> list:
    """Python floats of a numpy array or any sequence (what a ctypes array takes)."""
    return values.tolist() if isinstance(values, np.ndarray) else [float(x) for x in values]


def write_stats(out: str, name: str, answered: int, end: str, cpu_s: float, wall_s: float):
    """`controller_stats_<pid>.json`, as the built-in controller writes it."""
    if not out:
        return
    path = os.path.join(out, f"controller_stats_{os.getpid()}.json")
    stats = {"controller": name, "answered": answered, "end": end,
             "cpu_share": cpu_s / max(wall_s, 1e-9), "wall_s": wall_s}
    with open(path, "w") as f:
        f.write(json.dumps(stats, indent=2) + "\n")
