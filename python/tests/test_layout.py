"""The ctypes mirrors against the Rust layout, as `swarm protocol --layout` prints it (taken
from the Rust compiler: offset_of!, size_of, #[type_name]). Any difference fails."""

import ctypes
import json
import os
import subprocess
from pathlib import Path

import pytest

from silent_swarm import agent, wire

REPO = Path(__file__).resolve().parents[2]


def swarm_exe() -> Path:
    exe = os.environ.get("SWARM_EXE")
    if exe:
        assert Path(exe).is_file(), f"SWARM_EXE={exe} does not exist: build it (cargo build -p swarm-cli)"
        return Path(exe)
    exe = REPO / "target" / "debug" / "swarm"
    if not exe.is_file():
        pytest.skip(f"no {exe}: run `cargo build -p swarm-cli` or set SWARM_EXE")
    return exe


@pytest.fixture(scope="module")
def layout():
    out = subprocess.run(
        [str(swarm_exe()), "protocol", "--layout"], check=True, capture_output=True, text=True, timeout=60
    )
    return json.loads(out.stdout)


def ctype_name(t) -> str:
    if issubclass(t, ctypes.Array):
        return f"[{ctype_name(t._type_)}; {t._length_}]"
    names = {
        ctypes.c_uint32: "u32",
        ctypes.c_uint64: "u64",
        ctypes.c_double: "f64",
    }
    if t in names:
        return names[t]
    return t.__name__


@pytest.mark.parametrize("name", sorted(wire.WIRE_TYPES))
def test_mirror_matches_rust(layout, name):
    rust = {t["name"]: t for t in layout["types"]}[name]
    py = wire.WIRE_TYPES[name]
    assert py.type_name() == rust["type_name"], "the iceoryx2 type name differs"
    assert ctypes.sizeof(py) == rust["size"], "size differs"
    assert ctypes.alignment(py) == rust["alignment"], "alignment differs"
    py_fields = [(f[0], f[1]) for f in py._fields_]
    assert [f[0] for f in py_fields] == [f["name"] for f in rust["fields"]], "field names or order differ"
    for (fname, ftype), rf in zip(py_fields, rust["fields"]):
        desc = getattr(py, fname)
        assert (desc.offset, desc.size) == (rf["offset"], rf["size"]), f"{name}.{fname}: offset/size differ"
        assert ctype_name(ftype) == rf["type"], f"{name}.{fname}: type differs"


def test_numpy_neighbour_dtype_matches_rust(layout):
    rust = {t["name"]: t for t in layout["types"]}
    n = rust["Neighbour"]
    assert wire.NEIGHBOUR_DTYPE.itemsize == n["size"]
    for f in n["fields"]:
        assert wire.NEIGHBOUR_DTYPE.fields[f["name"]][1] == f["offset"]
    frame = {f["name"]: f for f in rust["SenseFrame"]["fields"]}
    assert wire.NEIGHBOURS_OFFSET == frame["neighbours"]["offset"]


def test_constants_match_rust(layout):
    assert layout["protocol_version"] == wire.PROTOCOL_VERSION
    for k, v in wire.CONSTANTS.items():
        assert layout["constants"][k] == v, k


def test_service_names_match_rust(layout):
    services = layout["services"]
    assert services["sense(0)"] == agent.sense_service(0)
    assert services["cmd(0)"] == agent.cmd_service(0)
    assert services["wake(0)"] == agent.wake_service(0)
    assert services["tick(0)"] == agent.tick_service(0)
    if "map(0)" in services:
        assert services["map(0)"] == agent.map_service(0)
