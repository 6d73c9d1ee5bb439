"""`straight` in Python: a bit-identical port of agent/src/policy/straight.rs.

Fly toward the goal centre at the preferred speed, slowing so as not to overshoot it within
one step, ignoring everyone. Every operation is the Rust one, in the same order and in f64
(nalgebra's norm of a 3-vector is sqrt((x*x + y*y) + z*z)), so

    swarm run --policy straight --agent-cmd "python3 python/examples/straight.py --run {run} --id {id}"

gives the same digest as the built-in `straight` (tests/tests/python.rs checks it).
"""

import math

import silent_swarm
from silent_swarm import STATUS_STRAIGHT


def norm(x: float, y: float, z: float) -> float:
    return math.sqrt(x * x + y * y + z * z)


def straight(obs: silent_swarm.Observation) -> silent_swarm.Command:
    m = obs.map
    gx, gy, gz = m.goal.centre_m
    px, py, pz = (float(c) for c in obs.own_position_m)
    tx, ty, tz = gx - px, gy - py, gz - pz
    distance_m = norm(tx, ty, tz)
    if distance_m > 1e-12:
        # f64::min: the smaller of the two (neither is NaN here).
        k = min(m.preferred_speed_mps, distance_m / m.dt_s) / distance_m
        vx, vy, vz = tx * k, ty * k, tz * k
    else:
        vx, vy, vz = 0.0, 0.0, 0.0
    return silent_swarm.Command(
        velocity_mps=(vx, vy, vz),
        bend_m=(gx, gy, gz),
        status=STATUS_STRAIGHT,
        alpha_mps=norm(vx, vy, vz),
        slack=0.0,
    )


if __name__ == "__main__":
    silent_swarm.run(straight)
