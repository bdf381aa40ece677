"""Unit tests of hil_client without a run: the contract check, delay specs, settings,
the reference. Run by `cargo test` (tests/tests/python.rs) or
`.venv/bin/python -m unittest discover -s python/tests`."""

import ctypes
import math
import os
import pathlib
import signal
import subprocess
import sys
import tempfile
import time
import unittest
from unittest import mock

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1]))

import hil_client  # noqa: E402
from hil_client import contract, delay, messages, native  # noqa: E402
from hil_client.scenario import Reference  # noqa: E402


def torque_like(fields):
    class Torque(ctypes.Structure):
        _fields_ = fields

        @classmethod
        def type_name(cls):
            return "hil::Torque"

    return Torque


RIGHT = list(messages.Torque._fields_)


class ContractCheck(unittest.TestCase):
    def setUp(self):
        self.contract = hil_client.CONTRACT

    def test_the_mirrors_match_the_contract_of_this_build(self):
        self.contract.check_mirrors()
        self.assertEqual(self.contract.version, messages.CONTRACT_VERSION)
        self.assertEqual(set(self.contract.types), set(messages.MIRRORS))

    def test_the_classes_are_built_from_the_contracts_field_list(self):
        torque = next(dict(t) for t in self.contract.raw["types"] if t["name"] == "Torque")
        size = torque["size"]
        gain = {"name": "gain", "offset": size, "size": 8, "type": "f64", "count": 1}
        torque.update(fields=torque["fields"] + [gain], size=size + 8)
        built = messages.build([torque])["Torque"]
        self.assertEqual(ctypes.sizeof(built), size + 8)
        self.assertEqual(built.gain.offset, size)
        self.assertEqual(built.type_name(), "hil::Torque")
        self.assertEqual([f[0] for f in built._fields_][-2:], ["u", "gain"])
        # An offset C packing does not give is refused, naming the field.
        torque["fields"][-1] = dict(gain, offset=size + 8)
        with self.assertRaises(contract.ContractError) as e:
            messages.build([torque])
        self.assertIn(f"Torque.gain: offset {size} in the mirror, {size + 8} in the contract",
                      str(e.exception))

    def test_swapped_fields_are_named_with_their_offsets(self):
        swapped = torque_like([RIGHT[1], RIGHT[0]] + RIGHT[2:])
        self.assertEqual(ctypes.sizeof(swapped), ctypes.sizeof(messages.Torque))
        with self.assertRaises(contract.ContractError) as e:
            self.contract.check(swapped, "Torque")
        text = str(e.exception)
        self.assertIn("Torque.answers: offset 8 in the mirror, 0 in the contract", text)
        self.assertIn("Torque.stamp_ns: offset 0 in the mirror, 8 in the contract", text)

    def test_a_wrong_element_type_a_missing_and_an_extra_field_are_named(self):
        wrong = [f if f[0] != "u" else ("u", ctypes.c_float * 7) for f in RIGHT]
        with self.assertRaises(contract.ContractError) as e:
            self.contract.check(torque_like(wrong), "Torque")
        self.assertIn("Torque.u: f32[7] in the mirror, f64[7] in the contract", str(e.exception))
        missing = [f for f in RIGHT if f[0] != "flags"] + [("extra", ctypes.c_uint32)]
        with self.assertRaises(contract.ContractError) as e:
            self.contract.check(torque_like(missing), "Torque")
        self.assertIn("Torque.flags: missing from the mirror", str(e.exception))
        self.assertIn("Torque.extra: in the mirror, not in the contract", str(e.exception))

    def test_a_wrong_type_name_is_named(self):
        class Torque(ctypes.Structure):
            _fields_ = RIGHT
            TYPE_NAME = "Torque"

            @classmethod
            def type_name(cls):
                return cls.TYPE_NAME

        with self.assertRaises(contract.ContractError) as e:
            self.contract.check(Torque, "Torque")
        self.assertIn("iceoryx2 type name 'Torque' in the mirror, 'hil::Torque'", str(e.exception))

    def test_another_contract_version_is_refused(self):
        raw = dict(self.contract.raw, contract_version=messages.CONTRACT_VERSION + 1)
        with self.assertRaises(contract.ContractError) as e:
            contract.Contract(raw).check_mirrors()
        self.assertIn(f"the hil build speaks {messages.CONTRACT_VERSION + 1}", str(e.exception))

    def test_enum_values_and_flags_come_from_the_contract(self):
        c = self.contract
        processes = {v["name"]: v["value"] for e in c.raw["enums"] if e["name"] == "Process"
                     for v in e["values"]}
        self.assertEqual(c.value("Process", "controller"), processes["controller"])
        self.assertGreater(c.bit("plant_flags", "BRAKED"), 0)
        with self.assertRaises(contract.ContractError):
            c.value("Process", "no-such-process")


class ClientLibrary(unittest.TestCase):
    HEADER = pathlib.Path(__file__).resolve().parents[2] / "crates/client/include/hil_client.h"

    def test_the_statuses_are_the_headers(self):
        import re
        declared = dict((name, int(value)) for name, value in
                        re.findall(r"^\s*(HIL_[A-Z_]+) = (-?\d+),", self.HEADER.read_text(),
                                   re.MULTILINE))
        self.assertEqual(native.STATUS, declared)

    def test_the_library_loads_with_every_prototype(self):
        lib = native.load()
        self.assertIsInstance(lib.hil_last_error(), bytes)
        self.assertEqual(len(lib.hil_controller_send.argtypes), 3)

    def test_a_library_of_another_contract_is_refused(self):
        native._check_contract("lib.so", dict(messages.RAW))
        with self.assertRaises(hil_client.HilError) as raised:
            native._check_contract("lib.so", dict(messages.RAW, contract_version=99))
        self.assertIn("lib.so speaks 99", str(raised.exception))
        with self.assertRaises(hil_client.HilError) as raised:
            native._check_contract("lib.so", dict(messages.RAW, batch=messages.BATCH + 1))
        self.assertIn("differs from the client library's (lib.so), same version",
                      str(raised.exception))

    def test_a_missing_library_is_one_line_naming_the_variable(self):
        with mock.patch.dict(os.environ, {native.LIBRARY_ENV: "/nonexistent/libhil_client.so"}):
            with self.assertRaises(hil_client.HilError) as raised:
                native.load()
        self.assertIn("/nonexistent/libhil_client.so", str(raised.exception))

    def test_opening_outside_a_run_names_the_missing_variable(self):
        env = {k: v for k, v in os.environ.items() if not k.startswith("HIL_RUN")}
        with mock.patch.dict(os.environ, env, clear=True):
            with self.assertRaises(hil_client.HilError) as raised:
                native.NativeController(native.load(), "test")
        self.assertIn("HIL_RUN_ID", str(raised.exception))

    def test_an_unknown_backend_is_refused(self):
        with mock.patch.dict(os.environ, {hil_client.BACKEND_ENV: "grpc"}):
            with self.assertRaises(hil_client.HilError) as raised:
                hil_client._backend("test")
        self.assertIn("expected native or iceoryx2", str(raised.exception))


class FakeClient:
    """What `native.serve` uses of a `NativeController`, fed a list of (seq, flags)."""

    def __init__(self, states):
        import numpy as np
        self.state, self.torque = messages.State(), messages.Torque()
        self.telemetry = messages.Telemetry()
        self.q = np.ctypeslib.as_array(self.state.q)
        self.dq = np.ctypeslib.as_array(self.state.dq)
        self.u = np.ctypeslib.as_array(self.torque.u)
        self.claims = {f: np.ctypeslib.as_array(getattr(self.telemetry, f))
                       for f in ("qd", "e1", "dhat", "xhat", "nominal_acc")}
        self.handle = self.state_ref = self.torque_ref = self.telemetry_ref = None
        self.states, self.sent = iter(states), []

    def calls(self):
        def wait(_handle, _timeout, _ref):
            try:
                seq, flags = next(self.states)
            except StopIteration:
                return native.END_OF_RUN
            self.state.seq, self.state.flags, self.state.q[0] = seq, flags, float(seq)
            return native.OK

        def send(_handle, _torque, telemetry):
            self.sent.append((self.state.seq, float(self.u[0]), telemetry is not None))
            return native.OK
        return wait, send

    def last_error(self):
        return ""


class Recorder:
    dof = 1

    def __init__(self, borrows):
        self.borrows_state, self.calls, self.seen = borrows, [], []

    def reset(self, dq):
        self.calls.append("reset")

    def resync(self, dq):
        self.calls.append("resync")

    def answer(self, t, q, dq):
        self.calls.append("answer")
        self.seen.append((q.flags.writeable, float(q[0])))
        return hil_client.Answer([2.0 * q[0]])


class NativeServe(unittest.TestCase):
    def serve(self, borrows, states):
        controller, client = Recorder(borrows), FakeClient(states)
        braked = hil_client.CONTRACT.bit("plant_flags", "BRAKED")
        end = native.serve(controller, client, braked, "test")
        return controller, client, end

    def test_a_late_join_resets_a_gap_resyncs_and_a_brake_resets(self):
        braked = hil_client.CONTRACT.bit("plant_flags", "BRAKED")
        controller, client, end = self.serve(False, [(3, 0), (4, 0), (6, 0), (7, braked)])
        self.assertEqual(end, ("run ended", 4))
        self.assertEqual(controller.calls, ["reset", "answer", "answer", "resync", "answer",
                                            "reset", "answer"])
        # Each torque answers its state, without telemetry (the answer has only u).
        self.assertEqual(client.sent, [(3, 6.0, False), (4, 8.0, False), (6, 12.0, False),
                                       (7, 14.0, False)])

    def test_a_run_from_cycle_0_in_order_neither_resets_nor_resyncs(self):
        controller, _, end = self.serve(False, [(0, 0), (1, 0), (2, 0)])
        self.assertEqual(end, ("run ended", 3))
        self.assertEqual(controller.calls, ["answer"] * 3)

    def test_a_borrowing_controller_gets_read_only_views_the_others_copies(self):
        controller, _, _ = self.serve(True, [(0, 0), (1, 0)])
        self.assertEqual(controller.seen, [(False, 0.0), (False, 1.0)])
        controller, _, _ = self.serve(False, [(0, 0), (1, 0)])
        self.assertEqual(controller.seen, [(True, 0.0), (True, 1.0)])


class DelaySpecs(unittest.TestCase):
    def test_specs_parse_like_the_built_in_controllers(self):
        self.assertEqual(delay.parse_spec("fixed:200us"), (200_000, 200_000))
        self.assertEqual(delay.parse_spec("uniform:50us..300us"), (50_000, 300_000))
        # What the supervisor passes on (the spec as the built-in controller prints it).
        self.assertEqual(delay.parse_spec("uniform:50000ns..300000ns"), (50_000, 300_000))
        self.assertEqual(delay.parse_spec("fixed:0.5ms"), (500_000, 500_000))
        for bad, why in [("fixed:200", "unit"), ("uniform:2ms..1ms", "MIN"),
                         ("gauss:1ms", "gauss"), ("200us", "expected")]:
            with self.assertRaises(ValueError) as e:
                delay.parse_spec(bad)
            self.assertIn(why, str(e.exception))

    def test_uniform_draws_stay_in_range_and_spread(self):
        d = delay.DelayInjector("uniform:100ns..200ns", 7)
        draws = [d.draw_ns() for _ in range(1000)]
        self.assertTrue(all(100 <= x <= 200 for x in draws))
        self.assertTrue(any(x < 120 for x in draws) and any(x > 180 for x in draws))


class Settings(unittest.TestCase):
    def test_a_controller_outside_a_run_says_how_to_start_it(self):
        with mock.patch.dict(os.environ, {}, clear=True):
            with self.assertRaises(hil_client.HilError) as e:
                hil_client.Settings.from_env()
        self.assertIn("HIL_RUN_ID and HIL_SCENARIO not set", str(e.exception))

    def test_a_bad_run_id_is_refused_before_any_node_exists(self):
        with self.assertRaises(hil_client.HilError) as e:
            hil_client.Run(hil_client.CONTRACT, "a/b", "lockstep")
        self.assertIn("run id `a/b`", str(e.exception))


class References(unittest.TestCase):
    def test_the_reference_and_its_derivatives(self):
        r = Reference([{"offset": 0.2, "shape": "sin", "amplitude": 0.2, "omega": 0.5},
                       {"shape": "constant", "offset": 0.4}])
        t, eps = 1.3, 1e-6
        qd, dqd, qdd = r.at(t)
        self.assertEqual(qd[0], 0.2 + 0.2 * math.sin(0.5 * t))
        self.assertEqual((qd[1], dqd[1], qdd[1]), (0.4, 0.0, 0.0))
        numeric = (r.at(t + eps)[0][0] - r.at(t - eps)[0][0]) / (2 * eps)
        self.assertAlmostEqual(numeric, dqd[0], places=8)


# A stand-in supervisor: starts the client behind a shell that stays (no `exec`), then
# waits to be killed. The client says "ready" once supervised and "terminated" on SIGTERM.
SUPERVISOR = """
import os, subprocess, sys, time
os.environ["HIL_SUPERVISOR_PID"] = str(os.getpid())
subprocess.Popen(["sh", "-c", sys.argv[1] + "; true"])
time.sleep(60)
"""

CLIENT = """
import pathlib, signal, sys, time
sys.path.insert(0, "{root}")
from hil_client.run import die_with_supervisor
out = pathlib.Path("{out}")
signal.signal(signal.SIGTERM, lambda *_: (out.joinpath("terminated").touch(), sys.exit(0)))
die_with_supervisor()
out.joinpath("ready").touch()
time.sleep(30)
"""


def wait_for(path: pathlib.Path, seconds: float) -> bool:
    end = time.monotonic() + seconds
    while not path.exists() and time.monotonic() < end:
        time.sleep(0.02)
    return path.exists()


class Supervision(unittest.TestCase):
    def test_a_client_behind_a_shell_stays_while_its_supervisor_lives_and_ends_with_it(self):
        with tempfile.TemporaryDirectory() as out:
            out = pathlib.Path(out)
            root = str(pathlib.Path(__file__).resolve().parents[1])
            client = f"{sys.executable} -c '{CLIENT.format(root=root, out=str(out))}'"
            supervisor = subprocess.Popen([sys.executable, "-c", SUPERVISOR, client])
            try:
                self.assertTrue(wait_for(out / "ready", 20), "the client never got going")
                time.sleep(0.3)
                self.assertFalse((out / "terminated").exists(),
                                 "the client ended while its supervisor lived")
                supervisor.send_signal(signal.SIGKILL)
                supervisor.wait()
                self.assertTrue(wait_for(out / "terminated", 10),
                                "the client outlived its SIGKILLed supervisor")
            finally:
                supervisor.kill()
                supervisor.wait()


if __name__ == "__main__":
    unittest.main()
