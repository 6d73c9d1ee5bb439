"""The agent loop's fast paths decode and check exactly what the plain ctypes paths do."""

import ctypes
import struct
import math

import numpy as np
import pytest

from silent_swarm import Command, ObstacleField, PolicyFailed, wire
from silent_swarm.pure_loop import _header, _observation
from silent_swarm.wire import COMMAND_PACK, FRAME_HEADER as _HEADER
from silent_swarm.policy import to_wire_fields

HEADER_FIELDS = [
    "tick",
    "sim_time_s",
    "world_send_ns",
    "own_position_m",
    "drone",
    "neighbour_count",
    "neighbours_dropped",
    "flags",
]


def test_the_header_struct_is_the_ctypes_header():
    # Same offsets and sizes field by field, and it ends where the neighbour array starts.
    assert _HEADER.size == wire.NEIGHBOURS_OFFSET
    offset = 0
    codes = ["Q", "d", "Q", "3d", "I", "I", "I", "I"]
    for name, code in zip(HEADER_FIELDS, codes):
        field = getattr(wire.SenseFrame, name)
        assert field.offset == offset, name
        size = struct.calcsize("<" + code)
        assert field.size == size, name
        offset += size


def frame_with(k: int, rng: np.random.Generator) -> wire.SenseFrame:
    f = wire.SenseFrame()
    f.tick, f.sim_time_s, f.world_send_ns = 123456789012, 12.3, 42
    f.own_position_m[:] = rng.normal(size=3).tolist()
    f.drone, f.neighbour_count, f.neighbours_dropped, f.flags = 7, k, 3, wire.FRAME_ARRIVED
    for j in range(k):
        f.neighbours[j].id = int(rng.integers(0, 4096))
        f.neighbours[j].relative_position_m[:] = rng.normal(size=3).tolist()
    return f


@pytest.mark.parametrize("k", [0, 1, 5, wire.MAX_NEIGHBOURS])
def test_the_observation_equals_a_field_by_field_ctypes_decode(k):
    f = frame_with(k, np.random.default_rng(k))
    ptr = ctypes.addressof(f)
    field = ObstacleField([])
    obs = _observation(ptr, _header(ptr), 7, None, field)
    assert obs.field is field  # built once per agent, not per tick
    assert (obs.tick, obs.sim_time_s, obs.neighbours_dropped, obs.arrived) == (f.tick, f.sim_time_s, 3, True)
    assert obs.own_position_m.tolist() == list(f.own_position_m)
    assert obs.neighbour_ids.tolist() == [f.neighbours[j].id for j in range(k)]
    assert obs.neighbour_relative_m.shape == (k, 3)
    assert obs.neighbour_relative_m.tolist() == [list(f.neighbours[j].relative_position_m) for j in range(k)]
    # The policy owns its arrays: writing to them changes nothing in the frame.
    obs.neighbour_relative_m[...] = 0.0
    obs.own_position_m[...] = 0.0
    if k:
        assert list(f.neighbours[0].relative_position_m) != [0.0, 0.0, 0.0]


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_the_float_fast_path_refuses_what_isfinite_refuses(bad):
    goal = (1.0, 2.0, 3.0)
    for answer in (
        Command(velocity_mps=(bad, 0.0, 0.0)),
        Command(velocity_mps=[0.0, 0.0, bad]),
        Command(velocity_mps=(0.0, 0.0, 0.0), bend_m=(0.0, bad, 0.0)),
        Command(velocity_mps=(0.0, 0.0, 0.0), alpha_mps=bad),
        Command(velocity_mps=(0.0, 0.0, 0.0), slack=bad),
    ):
        with pytest.raises(PolicyFailed, match="must be finite"):
            to_wire_fields(answer, 3, 7, goal)


def test_the_float_fast_path_passes_values_unchanged():
    v = (0.1 + 0.2, -1e-300, 5e300)
    assert to_wire_fields(Command(velocity_mps=v, alpha_mps=0.5), 3, 7, v) == (v, v, 0, 0.5, 0.0)


def test_the_command_pack_is_the_ctypes_command():
    fields = [
        ("tick", "Q"),
        ("velocity_mps", "3d"),
        ("bend_m", "3d"),
        ("drone", "I"),
        ("status", "I"),
        ("agent_receive_ns", "Q"),
        ("agent_done_ns", "Q"),
        ("alpha_mps", "d"),
        ("slack", "d"),
        ("token", "2Q"),
        ("later_bends_m", "9d"),
        ("bend_count", "I"),
        ("_reserved", "I"),
    ]
    offset = 0
    for name, code in fields:
        field = getattr(wire.Command, name)
        assert (field.offset, field.size) == (offset, struct.calcsize("<" + code)), name
        offset += field.size
    assert COMMAND_PACK.size == offset == ctypes.sizeof(wire.Command)
    later = tuple(float(20 + k) for k in range(9))
    packed = COMMAND_PACK.pack(9, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7, 2, 11, 12, 1.5, 0.25, 0xAB, 0xCD, *later, 3, 0)
    c = wire.Command.from_buffer_copy(packed)
    assert (c.tick, list(c.velocity_mps), list(c.bend_m), c.drone, c.status) == (9, [1.0, 2.0, 3.0], [4.0, 5.0, 6.0], 7, 2)
    assert (c.agent_receive_ns, c.agent_done_ns, c.alpha_mps, c.slack, list(c.token)) == (11, 12, 1.5, 0.25, [0xAB, 0xCD])
    assert [list(b) for b in c.later_bends_m] == [list(later[0:3]), list(later[3:6]), list(later[6:9])]
    assert (c.bend_count, c._reserved) == (3, 0)
    # What the agent appends: no later bends, bend count 0, padding 0.
    tail = COMMAND_PACK.pack(0, *(0.0,) * 6, 0, 0, 0, 0, 0.0, 0.0, 0, 0, *wire.NO_LATER_BENDS)
    assert wire.Command.from_buffer_copy(tail).bend_count == 0


def test_the_tick_path_benchmark_runs():
    import pathlib
    import subprocess
    import sys

    script = pathlib.Path(__file__).parent.parent / "benchmarks" / "tick_path.py"
    done = subprocess.run([sys.executable, str(script), "--count", "3"], capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr
