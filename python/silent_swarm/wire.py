"""ctypes mirrors of Silent Swarm's fixed-size wire types (world/protocol/src/wire.rs).

The layouts (sizes, alignments, field offsets) and the iceoryx2 type names must equal the
Rust ones exactly, or iceoryx2 refuses to open the services. `tests/test_layout.py` compares
them with `swarm protocol --layout`, which takes them from the Rust compiler.
"""

import ctypes
import struct

import numpy as np

PROTOCOL_VERSION = 4
MAX_NEIGHBOURS = 255
#: Capacity of `Command.later_bends_m` (the bends after the first of a k-bend path).
MAX_LATER_BENDS = 3

#: `Command.tick` of a HELLO (the agent announces itself and its token).
HELLO_TICK = 0xFFFF_FFFF_FFFF_FFFF

#: Frame flag: the run is over; the agent exits.
FRAME_STOP = 1 << 0
#: Frame flag: this drone has arrived.
FRAME_ARRIVED = 1 << 1

#: Command status bits (`STATUS_*` of the Rust protocol).
STATUS_STRAIGHT = 1 << 0
STATUS_BEND = 1 << 1
STATUS_NO_PATH = 1 << 2
STATUS_INFEASIBLE = 1 << 3
STATUS_SLACK = 1 << 4
STATUS_SOLVER_FAILED = 1 << 5


class Neighbour(ctypes.Structure):
    """One sensed neighbour: its id and its position relative to the sensing drone."""

    _fields_ = [
        ("id", ctypes.c_uint32),
        ("_reserved", ctypes.c_uint32),
        ("relative_position_m", ctypes.c_double * 3),
    ]

    @staticmethod
    def type_name() -> str:
        return "swarm.Neighbour.v1"


class SenseFrame(ctypes.Structure):
    """What one drone senses at one tick (world -> agent; no velocity field)."""

    _fields_ = [
        ("tick", ctypes.c_uint64),
        ("sim_time_s", ctypes.c_double),
        ("world_send_ns", ctypes.c_uint64),
        ("own_position_m", ctypes.c_double * 3),
        ("drone", ctypes.c_uint32),
        ("neighbour_count", ctypes.c_uint32),
        ("neighbours_dropped", ctypes.c_uint32),
        ("flags", ctypes.c_uint32),
        ("neighbours", Neighbour * MAX_NEIGHBOURS),
    ]

    @staticmethod
    def type_name() -> str:
        return "swarm.SenseFrame.v1"


class Command(ctypes.Structure):
    """One drone's velocity command for one tick (agent -> world)."""

    _fields_ = [
        ("tick", ctypes.c_uint64),
        ("velocity_mps", ctypes.c_double * 3),
        ("bend_m", ctypes.c_double * 3),
        ("drone", ctypes.c_uint32),
        ("status", ctypes.c_uint32),
        ("agent_receive_ns", ctypes.c_uint64),
        ("agent_done_ns", ctypes.c_uint64),
        ("alpha_mps", ctypes.c_double),
        ("slack", ctypes.c_double),
        ("token", ctypes.c_uint64 * 2),
        ("later_bends_m", (ctypes.c_double * 3) * MAX_LATER_BENDS),
        ("bend_count", ctypes.c_uint32),
        ("_reserved", ctypes.c_uint32),
    ]

    @staticmethod
    def type_name() -> str:
        return "swarm.Command.v3"


#: The same Neighbour layout as a numpy dtype: the neighbour array of a frame is read with
#: one vectorised copy instead of 255 ctypes attribute reads.
NEIGHBOUR_DTYPE = np.dtype(
    {
        "names": ["id", "_reserved", "relative_position_m"],
        "formats": ["<u4", "<u4", ("<f8", (3,))],
        "offsets": [
            Neighbour.id.offset,
            Neighbour._reserved.offset,
            Neighbour.relative_position_m.offset,
        ],
        "itemsize": ctypes.sizeof(Neighbour),
    }
)

#: Byte offset of `SenseFrame.neighbours`.
NEIGHBOURS_OFFSET = SenseFrame.neighbours.offset

#: The frame header (everything before the neighbour array) as one `struct` unpack: tick,
#: sim_time_s, world_send_ns, own_position_m (3), drone, neighbour_count, neighbours_dropped,
#: flags. One C call instead of a ctypes read per field (the agent loop's per-tick cost).
FRAME_HEADER = struct.Struct("<QdQ3dIIII")

#: `Command` as one `struct` pack: tick, velocity_mps (3), bend_m (3), drone, status,
#: agent_receive_ns, agent_done_ns, alpha_mps, slack, token (2), later_bends_m (3 × 3),
#: bend_count, _reserved.
COMMAND_PACK = struct.Struct("<Q3d3dIIQQdd2Q9dII")

#: The tail of a Python agent's command: no later bends, bend count 0 (not reported; a
#: Python policy reports one bend, `bend_m`), padding 0.
NO_LATER_BENDS = (0.0,) * (3 * MAX_LATER_BENDS) + (0, 0)

#: The mirrors checked against the Rust layout, by Rust name.
WIRE_TYPES = {"Neighbour": Neighbour, "SenseFrame": SenseFrame, "Command": Command}

#: The constants checked against the Rust ones, by Rust name.
CONSTANTS = {
    "MAX_NEIGHBOURS": MAX_NEIGHBOURS,
    "MAX_LATER_BENDS": MAX_LATER_BENDS,
    "HELLO_TICK": HELLO_TICK,
    "FRAME_STOP": FRAME_STOP,
    "FRAME_ARRIVED": FRAME_ARRIVED,
    "STATUS_STRAIGHT": STATUS_STRAIGHT,
    "STATUS_BEND": STATUS_BEND,
    "STATUS_NO_PATH": STATUS_NO_PATH,
    "STATUS_INFEASIBLE": STATUS_INFEASIBLE,
    "STATUS_SLACK": STATUS_SLACK,
    "STATUS_SOLVER_FAILED": STATUS_SOLVER_FAILED,
}


def parse_token(line: str):
    """The session token of a stdin line: 32 lowercase hex digits, not all zero, as the
    two u64 words of `Command.token`; None when the line is anything else."""
    s = line[:-1] if line.endswith("\n") else line
    if len(s) != 32 or any(c not in "0123456789abcdef" for c in s):
        return None
    hi, lo = int(s[:16], 16), int(s[16:], 16)
    if hi == 0 and lo == 0:
        return None
    return (hi, lo)


def hello(drone: int, token) -> Command:
    """The HELLO drone `drone`'s agent sends with its session token."""
    c = Command()
    c.tick = HELLO_TICK
    c.drone = drone
    c.token[0], c.token[1] = token
    return c
