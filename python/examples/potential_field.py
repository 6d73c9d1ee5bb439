"""A potential-field avoidance policy in numpy, for the Python SDK.

Attraction: toward the goal at the preferred speed (slowing before it, as `straight`).
Repulsion: from every sensed neighbour closer than `NEIGHBOUR_RANGE_M` and from every
obstacle surface closer than `OBSTACLE_RANGE_M` (the map's spheres, boxes and vertical
cylinders), growing as 1/d - 1/range; around an obstacle a tangential push (to the side of
the goal) keeps the drone from stalling in front of it. The sum is clamped to just under
v_max. Positions only: no velocities are sensed, none are used.

    swarm run --agent-cmd "python3 python/examples/potential_field.py --run {run} --id {id}"

Not guaranteed: potential fields have local minima; this one is tuned to fly the default
scenario (tests/tests/python.rs), not to be collision-free in every scenario.
"""

import numpy as np

import silent_swarm
from silent_swarm import STATUS_STRAIGHT, Box, Cylinder, Sphere

NEIGHBOUR_RANGE_M = 2.5
NEIGHBOUR_GAIN = 1.5
OBSTACLE_RANGE_M = 2.0
OBSTACLE_GAIN = 1.2
SWIRL = 1.0


class PotentialField:
    def __init__(self) -> None:
        self.map = None

    def _setup(self, m: silent_swarm.DroneMap) -> None:
        self.map = m
        self.goal = np.array(m.goal.centre_m)
        self.r_min = m.r_min_m
        self.v_max = m.v_max_mps * 0.999  # stay under the world's clamp
        cyl = [o for o in m.obstacles if isinstance(o, Cylinder)]
        self.cyl_xy = np.array([o.base_m[:2] for o in cyl]).reshape(-1, 2)
        self.cyl_r = np.array([o.radius_m for o in cyl])
        self.cyl_z = np.array([(o.base_m[2], o.base_m[2] + o.height_m) for o in cyl]).reshape(-1, 2)
        sph = [o for o in m.obstacles if isinstance(o, Sphere)]
        self.sph_c = np.array([o.centre_m for o in sph]).reshape(-1, 3)
        self.sph_r = np.array([o.radius_m for o in sph])
        box = [o for o in m.obstacles if isinstance(o, Box)]
        self.box_c = np.array([o.centre_m for o in box]).reshape(-1, 3)
        self.box_h = np.array([o.half_extents_m for o in box]).reshape(-1, 3)

    def _surface(self, p: np.ndarray):
        """(distance to the surface, unit outward normal) of every obstacle at p."""
        dists, normals = [], []
        if len(self.cyl_r):
            d_xy = p[:2] - self.cyl_xy
            axis = np.linalg.norm(d_xy, axis=1)
            n = np.zeros((len(axis), 3))
            n[:, :2] = d_xy / np.maximum(axis, 1e-9)[:, None]
            # Beside the trunk (between base and top) the distance is horizontal.
            inside_z = (p[2] >= self.cyl_z[:, 0]) & (p[2] <= self.cyl_z[:, 1])
            dist = np.where(inside_z, axis - self.cyl_r, np.inf)
            dists.append(dist)
            normals.append(n)
        if len(self.sph_r):
            d = p - self.sph_c
            c = np.linalg.norm(d, axis=1)
            dists.append(c - self.sph_r)
            normals.append(d / np.maximum(c, 1e-9)[:, None])
        if len(self.box_h):
            d = p - self.box_c
            q = np.abs(d) - self.box_h
            outside = np.maximum(q, 0.0)
            dist = np.linalg.norm(outside, axis=1) + np.minimum(q.max(axis=1), 0.0)
            n = np.sign(d) * outside
            n /= np.maximum(np.linalg.norm(n, axis=1), 1e-9)[:, None]
            dists.append(dist)
            normals.append(n)
        if not dists:
            return np.zeros(0), np.zeros((0, 3))
        return np.concatenate(dists), np.concatenate(normals)

    def __call__(self, obs: silent_swarm.Observation) -> silent_swarm.Command:
        if self.map is None:
            self._setup(obs.map)
        m = self.map
        p = obs.own_position_m
        to_goal = self.goal - p
        distance = float(np.linalg.norm(to_goal))
        v = np.zeros(3)
        if distance > 1e-12:
            v = to_goal * (min(m.preferred_speed_mps, distance / m.dt_s) / distance)
        goal_dir = to_goal / max(distance, 1e-9)

        rel = obs.neighbour_relative_m
        if len(rel):
            d = np.linalg.norm(rel, axis=1)
            near = d < NEIGHBOUR_RANGE_M
            if near.any():
                dn = np.maximum(d[near] - self.r_min, 0.05)
                push = NEIGHBOUR_GAIN * (1.0 / dn - 1.0 / (NEIGHBOUR_RANGE_M - self.r_min))
                v -= (rel[near] / np.maximum(d[near], 1e-9)[:, None] * push[:, None]).sum(axis=0)

        dist, normal = self._surface(p)
        near = dist < OBSTACLE_RANGE_M + self.r_min
        if near.any():
            dn = np.maximum(dist[near] - self.r_min, 0.05)
            push = OBSTACLE_GAIN * (1.0 / dn - 1.0 / OBSTACLE_RANGE_M)
            n = normal[near]
            v += (n * push[:, None]).sum(axis=0)
            # Swirl: go round the obstacle on the side the goal lies (horizontal tangent).
            tangent = np.stack([-n[:, 1], n[:, 0], np.zeros(len(n))], axis=1)
            side = np.sign(tangent @ goal_dir)
            side[side == 0] = 1.0
            v += SWIRL * (tangent * (side * push)[:, None]).sum(axis=0)

        speed = float(np.linalg.norm(v))
        if speed > self.v_max:
            v *= self.v_max / speed
        return silent_swarm.Command(
            velocity_mps=v,
            bend_m=self.goal,
            status=STATUS_STRAIGHT,
            alpha_mps=float(np.linalg.norm(v)),
        )


if __name__ == "__main__":
    silent_swarm.run(PotentialField())
