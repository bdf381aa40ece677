"""ctypes classes of the contract's payloads, built at import from the contract of the hil
build this process talks to (`hil contract --json`, docs/CONTRACT.md; see
`hil_client.contract` for where it is read from).

Nothing here restates a field: each class is made from the contract's field list, in
order, and its offsets, sizes and alignment are checked against the contract's before
any port is opened, so a field the C packing would place elsewhere is an error naming
it. `type_name()` is the name iceoryx2 matches ports by.
"""

import ctypes

from . import contract as _contract

#: The contract version this client's code is written for: the layouts follow the hil
#: build, but what the fields mean is this package's code.
CONTRACT_VERSION = 5

#: The contract the classes below are built from, as `hil contract --json` prints it.
RAW = _contract.load()
#: Joint lanes of every joint vector (unused lanes are zero).
MAX_DOF = RAW["max_dof"]
#: Cycles a lockstep batch of truths or telemetry holds at most.
BATCH = RAW["batch"]

u32 = ctypes.c_uint32
u64 = ctypes.c_uint64
f64 = ctypes.c_double
Joints = ctypes.c_double * MAX_DOF

_PRIMITIVES = {
    "u8": ctypes.c_uint8,
    "u16": ctypes.c_uint16,
    "u32": ctypes.c_uint32,
    "u64": ctypes.c_uint64,
    "i32": ctypes.c_int32,
    "i64": ctypes.c_int64,
    "f32": ctypes.c_float,
    "f64": ctypes.c_double,
}


class _Payload(ctypes.Structure):
    """A payload type: its iceoryx2 type name is `TYPE_NAME`."""

    TYPE_NAME = ""

    @classmethod
    def type_name(cls) -> str:
        return cls.TYPE_NAME


def build(types: list) -> dict:
    """ctypes classes of the contract's `types` (nested first), by name; raises
    `ContractError` naming every field whose offset or size the class does not match."""
    classes = {}
    for layout in types:
        name = layout["name"]
        fields = []
        for field in layout["fields"]:
            element = _PRIMITIVES.get(field["type"]) or classes.get(field["type"])
            if element is None:
                raise _contract.ContractError(
                    f"{name}.{field['name']}: type `{field['type']}` is neither a number nor "
                    "a struct listed before it"
                )
            fields.append((field["name"], element * field["count"] if field["count"] != 1
                           else element))
        namespace = {"_fields_": fields, "__doc__": f"The contract's `{name}`."}
        if layout.get("type_name"):
            namespace["TYPE_NAME"] = layout["type_name"]
            cls = type(name, (_Payload,), namespace)
        else:
            cls = type(name, (ctypes.Structure,), namespace)
        found = _contract.mismatches(cls, layout)
        if found:
            raise _contract.ContractError(
                f"the contract's layout of `{name}` is not what C packing gives its fields "
                "(is the hil build for another platform?): " + "; ".join(found)
            )
        classes[name] = cls
    return classes


#: Every payload class, by its contract name.
MIRRORS = build(RAW["types"])
# `State`, `Torque`, `Telemetry`, ... as module attributes.
globals().update(MIRRORS)
