"""A Python controller on the client library (`libhil_client.so`, crates/client): the
built-in controller's own ports, hybrid wait and plant watch behind the C ABI
(docs/CONTRACT.md, "The C ABI"), called through ctypes. Python only runs the law.

The library is found at, in order: `$HIL_CLIENT_LIB`, beside `$HIL_BIN` (the supervisor
sets it), the repository's `target/release` or `target/debug`, then the system's
library path. `main` in `hil_client` uses it when it is found.
"""

import ctypes
import ctypes.util
import json
import os
import pathlib
import sys

import numpy as np

from . import messages
from .run import HilError

LIBRARY_ENV = "HIL_CLIENT_LIB"
LIBRARY_FILE = "libhil_client.so"

#: The ABI's statuses (`hil_status_t` in crates/client/include/hil_client.h).
STATUS = {
    "HIL_OK": 0,
    "HIL_END_OF_RUN": -1,
    "HIL_PLANT_LOST": -2,
    "HIL_TIMEOUT": -3,
    "HIL_INTERRUPTED": -4,
    "HIL_INVALID_ARGUMENT": -10,
    "HIL_ENVIRONMENT": -11,
    "HIL_SCENARIO": -12,
    "HIL_TRANSPORT": -13,
    "HIL_ORDER": -14,
    "HIL_PANIC": -15,
    "HIL_ROBOT": -16,
}
OK, END_OF_RUN, PLANT_LOST, INTERRUPTED = (STATUS[k] for k in (
    "HIL_OK", "HIL_END_OF_RUN", "HIL_PLANT_LOST", "HIL_INTERRUPTED"))
#: `hil_controller_wait_state_for`'s "never give up" (the library watches the plant).
FOREVER = 2**64 - 1


def _candidates():
    if os.environ.get("HIL_BIN"):
        yield pathlib.Path(os.environ["HIL_BIN"]).resolve().parent / LIBRARY_FILE
    repo = pathlib.Path(__file__).resolve().parents[2]
    for profile in ("release", "debug"):
        yield repo / "target" / profile / LIBRARY_FILE
    found = ctypes.util.find_library("hil_client")
    if found:
        yield pathlib.Path(found)


def library_path():
    """Where the client library is, or None. `$HIL_CLIENT_LIB` is taken as given (a
    wrong one is an error naming it, not a search elsewhere)."""
    if os.environ.get(LIBRARY_ENV):
        return pathlib.Path(os.environ[LIBRARY_ENV])
    for path in _candidates():
        if path.is_file() or not path.is_absolute():
            return path
    return None


def load(path=None) -> ctypes.CDLL:
    """The client library with its prototypes declared; `HilError` when it cannot load."""
    path = path or library_path()
    if path is None:
        raise HilError(f"{LIBRARY_FILE} not found: build it with `cargo build --release -p "
                       f"hil-client` or set {LIBRARY_ENV} to its path")
    try:
        lib = ctypes.CDLL(str(path))
    except OSError as e:
        raise HilError(f"cannot load the client library {path}: {e}") from None
    handle = ctypes.c_void_p
    prototypes = {
        "hil_last_error": (ctypes.c_char_p, []),
        "hil_contract_json": (ctypes.c_char_p, []),
        "hil_controller_open": (ctypes.c_int, [ctypes.c_char_p, ctypes.c_char_p,
                                               ctypes.POINTER(handle)]),
        "hil_controller_set_name": (ctypes.c_int, [handle, ctypes.c_char_p]),
        "hil_controller_wait_state_for": (ctypes.c_int, [handle, ctypes.c_uint64,
                                                         ctypes.POINTER(messages.State)]),
        "hil_controller_send": (ctypes.c_int, [handle, ctypes.POINTER(messages.Torque),
                                               ctypes.POINTER(messages.Telemetry)]),
        "hil_controller_close": (ctypes.c_int, [handle]),
    }
    for name, (restype, argtypes) in prototypes.items():
        try:
            function = getattr(lib, name)
        except AttributeError:
            raise HilError(f"{path} has no `{name}`: is it an older build of the client "
                           "library?") from None
        function.restype, function.argtypes = restype, argtypes
    _check_contract(path, json.loads(lib.hil_contract_json() or b"{}"))
    return lib


def _check_contract(path, built: dict) -> None:
    """The classes of `messages` were built from a contract (`hil contract --json` of
    `$HIL_CONTRACT` or `$HIL_BIN`); the library's structs are its own build's. Refuses
    two different contracts, whose structs could differ in layout."""
    if built == messages.RAW:
        return
    ours, theirs = messages.RAW.get("contract_version"), built.get("contract_version")
    if ours != theirs:
        raise HilError(f"this hil_client's contract is version {ours}, the client library "
                       f"{path} speaks {theirs}: use the library of the same hil build")
    raise HilError(f"this hil_client's contract differs from the client library's ({path}), "
                   "same version: use the library of the same hil build")


class NativeController:
    """A controller joined to the run the environment names, through the library. The
    state of every wait is written into one `State` (its arrays are viewed, not copied,
    by `q` and `dq`); torque and telemetry are reused the same way."""

    def __init__(self, lib: ctypes.CDLL, name: str):
        self._lib = lib
        self.handle = ctypes.c_void_p()
        self._check(lib.hil_controller_open(None, None, ctypes.byref(self.handle)))
        self._check(lib.hil_controller_set_name(self.handle, name.encode()))
        self.state = messages.State()
        self.torque = messages.Torque()
        self.telemetry = messages.Telemetry()
        self.state_ref = ctypes.byref(self.state)
        self.torque_ref = ctypes.byref(self.torque)
        self.telemetry_ref = ctypes.byref(self.telemetry)
        self.q = np.ctypeslib.as_array(self.state.q)
        self.dq = np.ctypeslib.as_array(self.state.dq)
        self.u = np.ctypeslib.as_array(self.torque.u)
        self.claims = {field: np.ctypeslib.as_array(getattr(self.telemetry, field))
                       for field in ("qd", "e1", "dhat", "xhat", "nominal_acc")}

    def last_error(self) -> str:
        return (self._lib.hil_last_error() or b"").decode(errors="replace")

    def _check(self, status: int) -> None:
        if status != OK:
            raise HilError(self.last_error() or f"status {status}")

    def calls(self):
        """(wait, send): `hil_controller_wait_state_for(handle, timeout_ns, state)` and
        `hil_controller_send(handle, torque, telemetry)`, as the loop calls them."""
        return self._lib.hil_controller_wait_state_for, self._lib.hil_controller_send

    def close(self) -> None:
        if self.handle:
            status = self._lib.hil_controller_close(self.handle)
            self.handle = ctypes.c_void_p()
            self._check(status)


def serve(controller, client: NativeController, braked_bit: int, name: str):
    """Answers states until the run ends, the plant is lost, or a signal; returns
    (why it ended, states answered). The rules are the pure path's (`serve.serve`); the
    library waits out `HIL_INJECT_DELAY` before each send. The loop between a state and
    its torque is the latency Python adds, so it binds everything it uses to locals."""
    dof = controller.dof
    state = client.state
    q, dq, u = client.q[:dof], client.dq[:dof], client.u[:dof]
    # A controller that keeps no reference to q and dq past `answer` may take them as
    # read-only views of the library's state, without the copies.
    borrows = bool(getattr(controller, "borrows_state", False))
    q.flags.writeable = dq.flags.writeable = False
    claims = [(field, view[:dof]) for field, view in client.claims.items()]
    client.torque.dof = dof
    wait, send = client.calls()
    handle, state_ref = client.handle, client.state_ref
    torque_ref, telemetry_ref = client.torque_ref, client.telemetry_ref
    answer, reset, resync = controller.answer, controller.reset, controller.resync
    answered, next_seq = 0, 0
    while True:
        status = wait(handle, FOREVER, state_ref)
        if status != OK:
            return _ended(client, status, answered, name)
        seq = state.seq
        if seq != next_seq or state.flags & braked_bit:
            # Joined mid-run or braked: restart; a gap: re-synchronise.
            if answered == 0 or state.flags & braked_bit:
                reset(dq.copy())
            else:
                resync(dq.copy())
        a = answer(state.t, q, dq) if borrows else answer(state.t, q.copy(), dq.copy())
        u[:] = a.u
        if a.qd is None:
            status = send(handle, torque_ref, None)
        else:
            for field, view in claims:
                view[:] = getattr(a, field)
            status = send(handle, torque_ref, telemetry_ref)
        if status != OK:
            raise HilError(client.last_error() or f"status {status}")
        answered += 1
        next_seq = seq + 1


def _ended(client: NativeController, status: int, answered: int, name: str):
    """(why serving ended, states answered) for a wait's status other than `OK`."""
    if status == END_OF_RUN:
        return "run ended", answered
    if status == INTERRUPTED:
        return "interrupted", answered
    message = client.last_error()
    if status == PLANT_LOST:
        print(f"{name}: plant lost: {message}", file=sys.stderr)
        return f"plant lost ({message})", answered
    raise HilError(message or f"status {status}")
