"""The map's obstacles as queryable shapes: the Python twin of Rust's `context.field`
(`ObstacleField` of world/geometry/src/lib.rs), with its names and its answers, float for
float (the shapes and searches are in `shapes.py`; tests/tests/python/field.rs compares the
two on random queries).

Distances are to the surface and 0 inside (never negative). A cylinder is vertical: it
stands on `base_m` (its bottom centre) and is closed at both ends.
"""

import math
from dataclasses import dataclass
from typing import Any, List, Optional, Sequence, Tuple

from .map import DroneMap, Obstacle
from .shapes import Entry, finite, max0, vec3

Vec3 = Tuple[float, float, float]


@dataclass(frozen=True)
class SegmentClearance:
    """The closest approach of a segment to the obstacles."""

    #: Index of the obstacle (into `ObstacleField.obstacles`).
    obstacle: int
    #: Distance from the segment to that obstacle's surface, metres (0 when they touch).
    distance_m: float
    #: The closest point on the segment; on contact, the first point (from `a`) inside.
    point_on_segment_m: Vec3
    #: The closest point on the obstacle (equal to `point_on_segment_m` on contact).
    point_on_obstacle_m: Vec3


class ObstacleField:
    """The static obstacles of a map, ready for distance queries (Rust's `ObstacleField`).

    Per obstacle `k` (its index in `obstacles`): `point_distance_m`, `closest_point_m`,
    `segment_distance_m`, `segment_clearance_to`, `aabb_m`. Over all of them: `nearest`,
    `segment_clearance`, `segment_is_clear`, `point_is_clear`, `candidates_near_segment`,
    and `distance_m` / `nearest_point_m`. Points are 3 numbers (tuple, list, numpy array);
    points returned are tuples of floats. An out-of-range `k` gives inf or None, like Rust.
    """

    def __init__(self, obstacles: Sequence[Obstacle]):
        self.obstacles: List[Obstacle] = list(obstacles)
        self._entries = [Entry(o) for o in self.obstacles]

    @classmethod
    def from_map(cls, drone_map: DroneMap) -> "ObstacleField":
        """The field of a map's obstacles (what `Observation.field` holds)."""
        return cls(drone_map.obstacles)

    def __len__(self) -> int:
        return len(self._entries)

    def _entry(self, k: int) -> Optional[Entry]:
        return self._entries[k] if 0 <= k < len(self._entries) else None

    def aabb_m(self, k: int) -> Optional[Tuple[Vec3, Vec3]]:
        """Axis-aligned bounding box (min, max) of obstacle `k`, metres."""
        e = self._entry(k)
        return None if e is None else (e.aabb_min, e.aabb_max)

    def point_distance_m(self, k: int, p: Any) -> float:
        """Distance from `p` to the surface of obstacle `k`, metres (0 inside; inf for an
        unknown `k`; NaN for a non-finite `p`)."""
        e, p = self._entry(k), vec3(p)
        if e is None:
            return math.inf
        return e.distance(p) if finite(p) else math.nan

    def closest_point_m(self, k: int, p: Any) -> Optional[Vec3]:
        """The nearest point of obstacle `k` to `p` (`p` itself inside)."""
        e = self._entry(k)
        return None if e is None else e.project(vec3(p))[1]

    def nearest(self, p: Any) -> Optional[Tuple[int, float]]:
        """(index, distance) of the obstacle nearest to `p` (0 inside); ties go to the lower
        index. None without obstacles or for a non-finite `p`."""
        p = vec3(p)
        if not finite(p):
            return None
        best: Optional[Tuple[int, float]] = None
        for k, e in enumerate(self._entries):
            # The box distance is a lower bound: skip what cannot beat the best.
            if best is not None and _aabb_distance(e.aabb_min, e.aabb_max, p) >= best[1]:
                continue
            d = e.distance(p)
            if best is None or d < best[1]:
                best = (k, d)
        return best

    def distance_m(self, p: Any) -> float:
        """Distance from `p` to the nearest obstacle's surface, metres: `nearest(p)[1]`
        (inf without obstacles, NaN for a non-finite `p`)."""
        p = vec3(p)
        n = self.nearest(p)
        if n is None:
            return math.inf if finite(p) else math.nan
        return n[1]

    def nearest_point_m(self, p: Any) -> Optional[Vec3]:
        """The closest point of the nearest obstacle to `p`: `closest_point_m(nearest(p)[0], p)`
        (`p` itself inside; None when `nearest` is None)."""
        p = vec3(p)
        n = self.nearest(p)
        return None if n is None else self._entries[n[0]].project(p)[1]

    def segment_distance_m(self, k: int, a: Any, b: Any) -> float:
        """Distance from segment a→b to the surface of obstacle `k`, metres (0 on contact;
        inf for an unknown `k`; NaN for non-finite endpoints)."""
        e, a, b = self._entry(k), vec3(a), vec3(b)
        if e is None:
            return math.inf
        if not (finite(a) and finite(b)):
            return math.nan
        return e.segment_min(a, b, -math.inf)[1]

    def segment_clearance(self, a: Any, b: Any) -> Optional[SegmentClearance]:
        """The closest approach of segment a→b to any obstacle (the minimum over obstacles,
        ties to the lower index). None without obstacles or for non-finite endpoints."""
        a, b = vec3(a), vec3(b)
        if not (finite(a) and finite(b)):
            return None
        best: Optional[Tuple[int, float, float]] = None
        for k, e in enumerate(self._entries):
            if best is not None and e.segment_lower_bound(a, b) >= best[2]:
                continue
            t, d = e.segment_min(a, b, -math.inf)
            if best is None or d < best[2]:
                best = (k, t, d)
        if best is None:
            return None
        k, t, d = best
        e = self._entries[k]
        if d == 0.0:
            t = e.first_contact(a, b, t)
        p = _at(a, b, t)
        q = p if d == 0.0 else e.project(p)[1]
        return SegmentClearance(k, d, p, q)

    def segment_clearance_to(self, k: int, a: Any, b: Any) -> Optional[SegmentClearance]:
        """The closest approach of segment a→b to obstacle `k` alone (on contact, the
        point found, not the first one inside). None for an unknown `k` or non-finite
        endpoints."""
        e, a, b = self._entry(k), vec3(a), vec3(b)
        if e is None or not (finite(a) and finite(b)):
            return None
        t, d = e.segment_min(a, b, -math.inf)
        p = _at(a, b, t)
        return SegmentClearance(k, d, p, p if d == 0.0 else e.project(p)[1])

    def candidates_near_segment(self, a: Any, b: Any, margin_m: float) -> List[int]:
        """Indices of the obstacles whose bounding box comes within `margin_m` of the box
        spanned by `a` and `b`, in index order (a superset of those within `margin_m`)."""
        lo, hi = _span(vec3(a), vec3(b), float(margin_m))
        return [k for k, e in enumerate(self._entries) if e.aabb_overlaps(lo, hi)]

    def segment_is_clear(self, a: Any, b: Any, clearance_m: float) -> bool:
        """True when segment a→b keeps at least `clearance_m` from every obstacle surface.
        Non-finite endpoints (or a NaN clearance) are never clear."""
        a, b, c = vec3(a), vec3(b), float(clearance_m)
        if not (finite(a) and finite(b)) or c != c:
            return False
        lo, hi = _span(a, b, c)
        return all(
            not e.aabb_overlaps(lo, hi) or e.segment_lower_bound(a, b) >= c or e.segment_min(a, b, c)[1] >= c
            for e in self._entries
        )

    def point_is_clear(self, p: Any, clearance_m: float) -> bool:
        """True when `p` keeps at least `clearance_m` from every obstacle surface."""
        return self.segment_is_clear(p, p, clearance_m)


def _at(a: Vec3, b: Vec3, t: float) -> Vec3:
    return (a[0] + (b[0] - a[0]) * t, a[1] + (b[1] - a[1]) * t, a[2] + (b[2] - a[2]) * t)


def _span(a: Vec3, b: Vec3, margin: float) -> Tuple[Vec3, Vec3]:
    """The box spanned by a and b, grown by `margin` (nalgebra's inf/sup + add_scalar)."""
    lo = tuple(min(a[i], b[i]) + -margin for i in range(3))
    hi = tuple(max(a[i], b[i]) + margin for i in range(3))
    return lo, hi


def _aabb_distance(lo: Vec3, hi: Vec3, p: Vec3) -> float:
    """Distance from `p` to an axis-aligned box (0 inside)."""
    s = 0.0
    for i in range(3):
        d = max0(max(lo[i] - p[i], p[i] - hi[i]))
        s += d * d
    return math.sqrt(s)
