"""The contract of the hil build this process talks to, and the check of the mirrors.

The contract comes from `hil contract --json` (docs/CONTRACT.md) of, in order: the file
`$HIL_CONTRACT`, the executable `$HIL_BIN` (the supervisor sets it), the repository's
`target/release/hil` or `target/debug/hil`, or `hil` on PATH. Enum values, flag bits,
service names and QoS are read from it, never written down here, so they cannot drift;
`hil_client.messages` builds its ctypes classes from it too.
"""

import ctypes
import json
import os
import pathlib
import shutil
import subprocess


class ContractError(Exception):
    """The contract cannot be read, or a mirror does not match it."""


_PRIMITIVES = {
    ctypes.c_uint32: "u32",
    ctypes.c_uint64: "u64",
    ctypes.c_double: "f64",
    ctypes.c_float: "f32",
    ctypes.c_int32: "i32",
    ctypes.c_int64: "i64",
    ctypes.c_uint8: "u8",
    ctypes.c_uint16: "u16",
}


def _hil_candidates():
    if os.environ.get("HIL_BIN"):
        yield pathlib.Path(os.environ["HIL_BIN"])
    repo = pathlib.Path(__file__).resolve().parents[2]
    yield repo / "target" / "release" / "hil"
    yield repo / "target" / "debug" / "hil"
    found = shutil.which("hil")
    if found:
        yield pathlib.Path(found)


def load() -> dict:
    """The contract as `hil contract --json` prints it."""
    path = os.environ.get("HIL_CONTRACT")
    if path:
        try:
            return json.loads(pathlib.Path(path).read_text())
        except (OSError, ValueError) as e:
            raise ContractError(f"cannot read the contract from HIL_CONTRACT={path}: {e}")
    for hil in _hil_candidates():
        if not hil.is_file():
            continue
        try:
            out = subprocess.run(
                [str(hil), "contract", "--json"], capture_output=True, check=True, timeout=30
            )
            return json.loads(out.stdout)
        except (OSError, subprocess.SubprocessError, ValueError) as e:
            raise ContractError(f"`{hil} contract --json` failed: {e}")
    raise ContractError(
        "cannot find the hil executable to read the contract from: build the repository "
        "(cargo build --release) or set HIL_BIN"
    )


def _describe(ctype):
    """(element type, count) of a ctypes field type, in the contract's words."""
    count = 1
    if isinstance(ctype, type) and issubclass(ctype, ctypes.Array):
        count, ctype = ctype._length_, ctype._type_
    if ctype in _PRIMITIVES:
        return _PRIMITIVES[ctype], count
    return ctype.__name__, count


def mismatches(cls, layout: dict) -> list:
    """What differs between ctypes struct `cls` and the contract's `layout` of it, one
    line per difference, each naming the type and field."""
    name = layout["name"]
    found = []
    if layout.get("type_name") and getattr(cls, "type_name", lambda: None)() != layout["type_name"]:
        found.append(
            f"{name}: iceoryx2 type name {getattr(cls, 'TYPE_NAME', None)!r} in the mirror, "
            f"{layout['type_name']!r} in the contract"
        )
    mirror = {f[0]: f[1] for f in cls._fields_}
    for field in layout["fields"]:
        fname = field["name"]
        if fname not in mirror:
            found.append(f"{name}.{fname}: missing from the mirror")
            continue
        descriptor = getattr(cls, fname)
        ty, count = _describe(mirror[fname])
        wanted = (field["type"], field["count"])
        if (ty, count) != wanted:
            found.append(
                f"{name}.{fname}: {ty}[{count}] in the mirror, "
                f"{wanted[0]}[{wanted[1]}] in the contract"
            )
        if descriptor.offset != field["offset"]:
            found.append(
                f"{name}.{fname}: offset {descriptor.offset} in the mirror, "
                f"{field['offset']} in the contract"
            )
        if descriptor.size != field["size"]:
            found.append(
                f"{name}.{fname}: {descriptor.size} bytes in the mirror, "
                f"{field['size']} in the contract"
            )
    known = {f["name"] for f in layout["fields"]}
    for fname in mirror:
        if fname not in known:
            found.append(f"{name}.{fname}: in the mirror, not in the contract")
    if ctypes.sizeof(cls) != layout["size"]:
        found.append(
            f"{name}: {ctypes.sizeof(cls)} bytes in the mirror, {layout['size']} in the contract"
        )
    if ctypes.alignment(cls) != layout["align"]:
        found.append(
            f"{name}: alignment {ctypes.alignment(cls)} in the mirror, "
            f"{layout['align']} in the contract"
        )
    return found


class Contract:
    """The loaded contract, with the lookups a client needs."""

    def __init__(self, raw: dict):
        self.raw = raw
        self.version = raw["contract_version"]
        self.max_dof = raw["max_dof"]
        self.types = {t["name"]: t for t in raw["types"]}
        self.enums = {e["name"]: {v["name"]: v["value"] for v in e["values"]} for e in raw["enums"]}
        self.flags = {f["name"]: {b["name"]: b["value"] for b in f["bits"]} for f in raw["flags"]}
        self.services = raw["services"]

    def value(self, enum: str, name: str) -> int:
        """The wire value of `enum` member `name` (e.g. `Process`, `controller`)."""
        try:
            return self.enums[enum][name]
        except KeyError:
            raise ContractError(f"the contract has no {enum} `{name}`") from None

    def bit(self, flags: str, name: str) -> int:
        try:
            return self.flags[flags][name]
        except KeyError:
            raise ContractError(f"the contract has no {flags} bit `{name}`") from None

    def check(self, cls, name: str = None) -> None:
        """Raises `ContractError` naming every field in which `cls` differs from the
        contract's type `name` (default: the class's name)."""
        name = name or cls.__name__
        if name not in self.types:
            raise ContractError(f"the contract has no type `{name}`")
        found = mismatches(cls, self.types[name])
        if found:
            raise ContractError(
                f"the ctypes mirror does not match contract version {self.version}: "
                + "; ".join(found)
            )

    def check_mirrors(self) -> None:
        """The version and every mirror of `messages`, and that every contract type has one."""
        from . import messages

        if self.version != messages.CONTRACT_VERSION:
            raise ContractError(
                f"hil_client mirrors contract version {messages.CONTRACT_VERSION}, the hil "
                f"build speaks {self.version}: update python/hil_client/messages.py"
            )
        if self.max_dof != messages.MAX_DOF:
            raise ContractError(
                f"MAX_DOF is {messages.MAX_DOF} in the mirrors, {self.max_dof} in the contract"
            )
        for name in self.types:
            if name not in messages.MIRRORS:
                raise ContractError(f"hil_client has no mirror of the contract's `{name}`")
            self.check(messages.MIRRORS[name], name)


def load_checked() -> Contract:
    """The contract the mirrors were built from, checked against them."""
    from . import messages

    contract = Contract(messages.RAW)
    contract.check_mirrors()
    return contract
