"""The Python SDK's own per-tick work, without IPC: decode a frame into an Observation, check
a policy's answer and pack the command, on a frame in ordinary memory with 10 neighbours.

    .venv/bin/python python/benchmarks/tick_path.py            # µs per step (timeit)
    valgrind --tool=callgrind .venv/bin/python python/benchmarks/tick_path.py --count 3000 --step tick
        # instructions: subtract a `--count 0` run, divide by 3000 (repeatable on a busy machine)

The iceoryx2 calls (receive, loan, send, notify, wait) and the kernel's wake-up are not in
it: `swarm bench --agent-cmd` measures the whole path (docs/performance.md).
"""

import argparse
import ctypes
import timeit

from silent_swarm import Command, STATUS_STRAIGHT, wire
from silent_swarm.pure_loop import _header, _observation
from silent_swarm.policy import to_wire_fields

GOAL = (55.0, 15.0, 5.0)
TOKEN = (0x1234, 0x5678)
frame = wire.SenseFrame()
frame.tick, frame.neighbour_count = 5, 10
for j in range(10):
    frame.neighbours[j].id = j
    frame.neighbours[j].relative_position_m[:] = (1.0 + j, 2.0, 3.0)
ptr = ctypes.addressof(frame)
out = (ctypes.c_char * wire.COMMAND_PACK.size)()
answer = Command(velocity_mps=(1.0, 0.5, 0.0), bend_m=GOAL, status=STATUS_STRAIGHT, alpha_mps=1.1)


def decode():
    return _observation(ptr, _header(ptr), 3, None, None)


def check_and_pack():
    (vx, vy, vz), (bx, by, bz), status, alpha, slack = to_wire_fields(answer, 3, 5, GOAL)
    wire.COMMAND_PACK.pack_into(out, 0, 5, vx, vy, vz, bx, by, bz, 3, status, 0, 0, alpha, slack, *TOKEN, *wire.NO_LATER_BENDS)


def tick():
    decode()
    check_and_pack()


STEPS = {"decode": decode, "check_and_pack": check_and_pack, "tick": tick}

if __name__ == "__main__":
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--count", type=int, help="run STEP this many times, untimed (for callgrind)")
    p.add_argument("--step", choices=sorted(STEPS), default="tick")
    a = p.parse_args()
    if a.count is not None:
        f = STEPS[a.step]
        for _ in range(a.count):
            f()
    else:
        n = 20000
        for name, f in STEPS.items():
            best = min(timeit.repeat(f, number=n, repeat=5)) / n * 1e6
            print(f"{name:>15}: {best:6.2f} µs")
