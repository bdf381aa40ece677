"""ctypes mirrors of the contract's payloads (docs/CONTRACT.md, `hil contract --json`).

Written by hand, as any binding's would be, and checked against the contract of the
hil build at import (`hil_client.contract`): a field out of place is an error naming
it, before any port is opened. `type_name()` is the name iceoryx2 matches ports by.
"""

import ctypes

#: The contract version these mirrors were written for.
CONTRACT_VERSION = 5
#: Joint lanes of every joint vector (unused lanes are zero).
MAX_DOF = 7
#: Cycles a lockstep batch of truths or telemetry holds at most.
BATCH = 32

u32 = ctypes.c_uint32
u64 = ctypes.c_uint64
f64 = ctypes.c_double
Joints = ctypes.c_double * MAX_DOF


class _Payload(ctypes.Structure):
    """A payload type: its iceoryx2 type name is `TYPE_NAME`."""

    TYPE_NAME = ""

    @classmethod
    def type_name(cls) -> str:
        return cls.TYPE_NAME


class CycleStamps(ctypes.Structure):
    _fields_ = [
        ("tick_ns", u64),
        ("state_sent_ns", u64),
        ("state_received_ns", u64),
        ("torque_sent_ns", u64),
        ("torque_seen_ns", u64),
        ("deadline_ns", u64),
    ]


class State(_Payload):
    TYPE_NAME = "hil::State"
    _fields_ = [
        ("seq", u64),
        ("stamp_ns", u64),
        ("t", f64),
        ("dof", u32),
        ("flags", u32),
        ("q", Joints),
        ("dq", Joints),
    ]


class Torque(_Payload):
    TYPE_NAME = "hil::Torque"
    _fields_ = [
        ("answers", u64),
        ("stamp_ns", u64),
        ("received_ns", u64),
        ("controller_id", u64),
        ("dof", u32),
        ("flags", u32),
        ("u", Joints),
    ]


class Truth(_Payload):
    TYPE_NAME = "hil::Truth"
    _fields_ = [
        ("seq", u64),
        ("stamp_ns", u64),
        ("t", f64),
        ("dof", u32),
        ("flags", u32),
        ("latency_ns", u64),
        ("stamps", CycleStamps),
        ("qdd", Joints),
        ("disturbance", Joints),
        ("applied_u", Joints),
        ("state", State),
    ]


class Telemetry(_Payload):
    TYPE_NAME = "hil::Telemetry"
    _fields_ = [
        ("seq", u64),
        ("stamp_ns", u64),
        ("t", f64),
        ("count", u64),
        ("controller_id", u64),
        ("dof", u32),
        ("_reserved", u32),
        ("qd", Joints),
        ("e1", Joints),
        ("dhat", Joints),
        ("xhat", Joints),
        ("nominal_acc", Joints),
        ("u", Joints),
    ]


class TruthBatch(_Payload):
    """Up to BATCH truths, `items[:len]` (plant -> monitor, lockstep)."""

    TYPE_NAME = "hil::TruthBatch"
    _fields_ = [("len", u32), ("_reserved", u32), ("items", Truth * BATCH)]


class TelemetryBatch(_Payload):
    """Up to BATCH telemetry samples, `items[:len]`. A controller may send these in
    lockstep on `telemetry.batch` instead of one by one on `telemetry`; this client
    sends one by one."""

    TYPE_NAME = "hil::TelemetryBatch"
    _fields_ = [("len", u32), ("_reserved", u32), ("items", Telemetry * BATCH)]


class Event(_Payload):
    TYPE_NAME = "hil::Event"
    _fields_ = [
        ("seq", u64),
        ("stamp_ns", u64),
        ("t", f64),
        ("kind", u32),
        ("source", u32),
        ("value", u64),
    ]


class Announce(_Payload):
    TYPE_NAME = "hil::Announce"
    _fields_ = [
        ("process", u32),
        ("kind", u32),
        ("pid", u32),
        ("contract", u32),
        ("instance_id", u64),
        ("stamp_ns", u64),
        ("cycles", u64),
    ]


#: Every mirror, by its contract name.
MIRRORS = {
    cls.__name__: cls
    for cls in (
        CycleStamps,
        State,
        Torque,
        Truth,
        Telemetry,
        TruthBatch,
        TelemetryBatch,
        Event,
        Announce,
    )
}
