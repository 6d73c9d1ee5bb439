"""One obstacle as parry3d-f64 sees it, in plain Python floats: the projections of
`Ball`, `Cuboid` and `Cylinder` and the searches along a segment of world/geometry/src/lib.rs,
operation by operation (the Rust `Entry`). `field.py` builds the public queries on them.

Why operation by operation: the segment searches stop where float comparisons stop telling
values apart, so only the same operations in the same order find the same closest points
(tests/tests/python/field.rs). numpy would cost more than it saves on 3-vectors.
"""

import math
from typing import Any, Optional, Tuple

from .map import Box, Cylinder, Obstacle, Sphere

Vec3 = Tuple[float, float, float]

#: Golden-section iterations: 0.618^70 ≈ 2e-15 of the segment length (as in Rust).
GOLDEN_ITERS = 70
#: Bisection iterations for the first contact along a segment (as in Rust).
BISECT_ITERS = 60
_INV_PHI = (math.sqrt(5.0) - 1.0) / 2.0
_EPSILON = 2.220446049250313e-16  # f64::EPSILON, parry's DEFAULT_EPSILON


def vec3(v: Any) -> Vec3:
    x, y, z = v  # a tuple, a list, a numpy (3,) array
    return (float(x), float(y), float(z))


def finite(v: Vec3) -> bool:
    return v[0] - v[0] == 0.0 and v[1] - v[1] == 0.0 and v[2] - v[2] == 0.0


def max0(x: float) -> float:
    # Rust's `x.max(0.0)`: NaN gives 0.
    return x if x > 0.0 else 0.0


def _size(x: float) -> float:
    # Rust's `size`: what parry accepts, finite and >= 0 (validation refused the rest).
    return x if x - x == 0.0 and x > 0.0 else 0.0


def _norm(x: float, y: float, z: float) -> float:
    # nalgebra's norm: ((x² + y²) + z²), then sqrt; not math.hypot, which rounds otherwise.
    return math.sqrt(x * x + y * y + z * z)


def _rotate(q: Tuple[float, float, float, float], v: Vec3) -> Vec3:
    """glam's `DQuat * DVec3`, term by term."""
    bx, by, bz, w = q
    vx, vy, vz = v
    k = w * w - (bx * bx + by * by + bz * bz)
    m = (vx * bx + vy * by + vz * bz) * 2.0
    w2 = w * 2.0
    return (
        vx * k + bx * m + (by * vz - vy * bz) * w2,
        vy * k + by * m + (bz * vx - vz * bx) * w2,
        vz * k + bz * m + (bx * vy - vx * by) * w2,
    )


def _quarter_turn_about_x() -> Tuple[float, float, float, float]:
    # glam's DQuat::from_scaled_axis((π/2, 0, 0)), the pose of every Rust cylinder.
    h = math.pi / 2.0
    length = math.sqrt(h * h + 0.0 * 0.0 + 0.0 * 0.0)
    angle = length * 0.5
    s, c = math.sin(angle), math.cos(angle)
    return (h / length * s, 0.0 / length * s, 0.0 / length * s, c)


_TURN = _quarter_turn_about_x()
_UNTURN = (-_TURN[0], -_TURN[1], -_TURN[2], _TURN[3])


def closest_on_segment(a: Vec3, b: Vec3, p: Vec3) -> Tuple[float, Vec3]:
    """The point of a→b nearest to p, as (parameter in [0, 1], point)."""
    dx, dy, dz = b[0] - a[0], b[1] - a[1], b[2] - a[2]
    len2 = dx * dx + dy * dy + dz * dz
    t = 0.0
    if len2 > 0.0:
        t = ((p[0] - a[0]) * dx + (p[1] - a[1]) * dy + (p[2] - a[2]) * dz) / len2
        t = 0.0 if t < 0.0 else (1.0 if t > 1.0 else t)
        if t != t:
            t = 0.0
    return t, (a[0] + dx * t, a[1] + dy * t, a[2] + dz * t)


class Entry:
    """One obstacle as Rust's `Entry`: its shape, pose, box and bounding sphere."""

    __slots__ = ("kind", "centre", "half", "radius", "aabb_min", "aabb_max", "bound_radius")

    def __init__(self, o: Obstacle):
        if isinstance(o, Sphere):
            r = _size(o.radius_m)
            self.kind, self.centre, self.radius, half = "ball", vec3(o.centre_m), r, (r, r, r)
            self.bound_radius = r
        elif isinstance(o, Box):
            half = tuple(_size(float(h)) for h in o.half_extents_m)
            self.kind, self.centre, self.radius = "cuboid", vec3(o.centre_m), 0.0
            self.bound_radius = _norm(*half)
        elif isinstance(o, Cylinder):
            r, hh = _size(o.radius_m), _size(o.height_m) / 2.0
            base = vec3(o.base_m)
            self.kind, self.centre, self.radius, half = "cylinder", (base[0], base[1], base[2] + hh), r, (r, r, hh)
            self.bound_radius = _norm(*half)
        else:
            raise TypeError(f"not an obstacle: {o!r} (Sphere, Box, Cylinder)")
        self.half = half
        c = self.centre
        self.aabb_min = (c[0] - half[0], c[1] - half[1], c[2] - half[2])
        self.aabb_max = (c[0] + half[0], c[1] + half[1], c[2] + half[2])

    def project(self, p: Vec3) -> Tuple[float, Vec3]:
        """(distance, closest point); (0, p) inside. parry's `project_point(.., solid)`."""
        c = self.centre
        l = (p[0] - c[0], p[1] - c[1], p[2] - c[2])
        if self.kind == "ball":
            d2 = l[0] * l[0] + l[1] * l[1] + l[2] * l[2]
            if d2 <= self.radius * self.radius:
                return 0.0, p
            k = self.radius / math.sqrt(d2)
            q = (l[0] * k, l[1] * k, l[2] * k)
        elif self.kind == "cuboid":
            # parry's Aabb projection: the shift back into [-h, h], none inside.
            hx, hy, hz = self.half
            sx = max0(-hx - l[0]) - max0(l[0] - hx)
            sy = max0(-hy - l[1]) - max0(l[1] - hy)
            sz = max0(-hz - l[2]) - max0(l[2] - hz)
            if sx == 0.0 and sy == 0.0 and sz == 0.0:
                return 0.0, p
            q = (l[0] + sx, l[1] + sy, l[2] + sz)
        else:
            q = self._cylinder_local(_rotate(_UNTURN, l))
            if q is None:
                return 0.0, p
            q = _rotate(_TURN, q)
        q = (q[0] + c[0], q[1] + c[1], q[2] + c[2])
        return _norm(p[0] - q[0], p[1] - q[1], p[2] - q[2]), q

    def _cylinder_local(self, l: Vec3) -> Optional[Vec3]:
        """parry's cylinder projection in its own frame (axis Y); None inside."""
        x, y, z = l
        r, hh = self.radius, self.half[2]
        planar = math.sqrt(x * x + z * z)
        rcp = 1.0 / planar if planar != 0.0 else math.inf
        if rcp - rcp == 0.0 and rcp > 0.0:
            ux, uz = x * rcp, z * rcp
        else:
            ux, uz, planar = 1.0, 0.0, 0.0
        if planar <= _EPSILON:
            ux, uz = 1.0, 0.0
        px, pz = ux * r, uz * r
        if -hh <= y <= hh and planar <= r:
            return None
        if y > hh:
            return (x, hh, z) if planar <= r else (px, hh, pz)
        if y < -hh:
            return (x, -hh, z) if planar <= r else (px, -hh, pz)
        return (px, y, pz)

    def distance(self, p: Vec3) -> float:
        return self.project(p)[0]

    def segment_lower_bound(self, a: Vec3, b: Vec3) -> float:
        c = self.centre
        _, q = closest_on_segment(a, b, c)
        return max0(_norm(q[0] - c[0], q[1] - c[1], q[2] - c[2]) - self.bound_radius)

    def aabb_overlaps(self, lo: Vec3, hi: Vec3) -> bool:
        mn, mx = self.aabb_min, self.aabb_max
        return all(lo[i] <= mx[i] and hi[i] >= mn[i] for i in range(3))

    def segment_min(self, a: Vec3, b: Vec3, stop_below: float) -> Tuple[float, float]:
        """(t, distance) minimising the distance along a→b; with `stop_below`, returns as
        soon as a probe is closer (the distance is then only an upper bound)."""
        dx, dy, dz = b[0] - a[0], b[1] - a[1], b[2] - a[2]

        def f(t: float) -> float:
            return self.project((a[0] + dx * t, a[1] + dy * t, a[2] + dz * t))[0]

        if dx * dx + dy * dy + dz * dz == 0.0:
            return 0.0, f(0.0)
        if self.kind == "ball":
            c = self.centre
            t, q = closest_on_segment(a, b, c)
            return t, max0(_norm(q[0] - c[0], q[1] - c[1], q[2] - c[2]) - self.radius)
        lo, hi = 0.0, 1.0
        c = hi - _INV_PHI * (hi - lo)
        e = lo + _INV_PHI * (hi - lo)
        fc, fe = f(c), f(e)
        best_t, best = 0.0, f(0.0)
        for t, v in ((1.0, f(1.0)), (c, fc), (e, fe)):
            if v < best:
                best_t, best = t, v
        for _ in range(GOLDEN_ITERS):
            if best < stop_below or best == 0.0:
                break
            if fc <= fe:
                hi, e, fe = e, c, fc
                c = hi - _INV_PHI * (hi - lo)
                fc = f(c)
                if fc < best:
                    best_t, best = c, fc
            else:
                lo, c, fc = c, e, fe
                e = lo + _INV_PHI * (hi - lo)
                fe = f(e)
                if fe < best:
                    best_t, best = e, fe
        return best_t, best

    def first_contact(self, a: Vec3, b: Vec3, t: float) -> float:
        """The first parameter in [0, t] inside, given that `t` is: the zero set of a convex
        function is an interval and the distance is positive before it, so bisect."""
        d = (b[0] - a[0], b[1] - a[1], b[2] - a[2])

        def at(s: float) -> Vec3:
            return (a[0] + d[0] * s, a[1] + d[1] * s, a[2] + d[2] * s)

        if self.distance(at(0.0)) == 0.0:
            return 0.0
        lo, hi = 0.0, t
        for _ in range(BISECT_ITERS):
            mid = 0.5 * (lo + hi)
            if self.distance(at(mid)) == 0.0:
                hi = mid
            else:
                lo = mid
        return hi
