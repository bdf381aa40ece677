"""hil_client: a controller in Python, in the loop of a hil run (docs/CONTRACT.md).

    import hil_client

    class MyController:
        def __init__(self, scenario): self.dof = len(scenario["controller"]["reference"])
        def reset(self, dq): ...            # restart from the measurement
        def resync(self, dq): ...           # states were lost: re-synchronise
        def answer(self, t, q, dq):         # -> hil_client.Answer(u, qd, e1, dhat, xhat, nominal_acc)
            ...

    hil_client.main(MyController)

A controller with `borrows_state = True` gets q and dq as read-only views of the
library's state, valid until `answer` returns (no copies: keep a copy to remember them).

Importing the package reads the contract of the hil build (`hil contract --json`) and
checks the ctypes mirrors against it: a mismatch is an error naming the field. Errors of
this package (`HilError`, `ContractError`) end the process with one line, not a traceback.
"""

import os
import sys
import time


def _one_line_errors(kind, value, tb, _default=sys.excepthook):
    if isinstance(value, (HilError, ContractError)):
        name = os.path.basename(sys.argv[0]) if sys.argv and sys.argv[0] else "hil_client"
        print(f"{name}: error: {value}", file=sys.stderr)
    else:
        _default(kind, value, tb)


sys.excepthook = _one_line_errors

from . import contract, delay, messages, native, scenario  # noqa: E402
from .contract import ContractError  # noqa: E402
from .run import (ControllerPorts, HilError, Run, die_with_supervisor,  # noqa: E402
                  minimise_timer_slack, mlockall)
from .serve import Answer, Settings, install_signal_handlers, serve, write_stats  # noqa: E402

#: The contract of the hil build, checked against the mirrors.
CONTRACT = contract.load_checked()


def connect(settings: Settings = None, process: str = "controller") -> Run:
    """The run the environment names (or `settings`), joined as `process`."""
    settings = settings or Settings.from_env()
    return Run(CONTRACT, settings.run_id, settings.mode, process=process, wait=settings.wait)


#: `HIL_CLIENT_BACKEND`: `native` (the client library), `iceoryx2` (iceoryx2-python,
#: this package's own ports); unset, the library when it is found.
BACKEND_ENV = "HIL_CLIENT_BACKEND"


def _backend(name: str) -> str:
    chosen = os.environ.get(BACKEND_ENV, "")
    if chosen not in ("", "native", "iceoryx2"):
        raise HilError(f"{BACKEND_ENV}={chosen}: expected native or iceoryx2")
    if chosen:
        return chosen
    if native.library_path() is not None:
        return "native"
    print(f"{name}: note: {native.LIBRARY_FILE} not found, serving through iceoryx2-python "
          f"(build it with `cargo build --release -p hil-client` for the faster path)",
          file=sys.stderr)
    return "iceoryx2"


def main(make_controller, name: str = None) -> None:
    """Runs `make_controller(scenario)` as the controller of the run the environment
    names (`HIL_RUN_ID`, `HIL_SCENARIO`, `HIL_MODE`, ...) until the run ends."""
    name = name or os.path.basename(sys.argv[0])
    settings = Settings.from_env()
    backend = _backend(name)
    lib = native.load() if backend == "native" else None
    config = scenario.load(settings.scenario)
    controller = make_controller(config)
    if lib is not None:
        # The library joins the run as the built-in controller does: signals, the
        # supervisor's death, timer slack, mlockall, one live controller per run.
        client = native.NativeController(lib, name)
        braked = CONTRACT.bit("plant_flags", "BRAKED")
        try:
            end, answered = native.serve(controller, client, braked, name)
        finally:
            client.close()
    else:
        end, answered = _serve_iceoryx2(controller, config, settings, name)
    if end == "interrupted":
        raise HilError(f"interrupted after {answered} cycles")


def _serve_iceoryx2(controller, config, settings: Settings, name: str):
    install_signal_handlers()
    die_with_supervisor()
    minimise_timer_slack()
    if settings.mlockall:
        try:
            mlockall()
        except OSError as e:
            print(f"{name}: warning: {e.strerror or e} (raise RLIMIT_MEMLOCK or run as root)",
                  file=sys.stderr)
    run = connect(settings)
    alive, pid = run.peer("controller")
    if alive == "alive":
        raise HilError(f"run `{run.run_id}` already has a live controller (pid {pid}); "
                       "refusing to join it")
    ports = ControllerPorts(run)
    cpu0, wall0 = time.process_time(), time.monotonic()
    end, answered = serve(controller, ports, config["run"]["rate_hz"], settings, name)
    run.announce("goodbye", answered)
    ports.close()
    write_stats(settings.out, name, answered, end, time.process_time() - cpu0,
                time.monotonic() - wall0)
    return end, answered


__all__ = ["Answer", "CONTRACT", "ContractError", "ControllerPorts", "HilError", "Run",
           "Settings", "connect", "main", "serve"]
