"""ObstacleField (silent_swarm/field.py) on cases worked out by hand; the float-for-float
match with Rust's `context.field` is tests/tests/python/field.rs."""

import json
import math
import sys
from pathlib import Path

import numpy as np
import pytest

from silent_swarm import Box, Cylinder, ObstacleField, SegmentClearance, Sphere, decode_map

sys.path.insert(0, str(Path(__file__).parent))
from test_map import MAP  # noqa: E402

SPHERE = Sphere((0.0, 0.0, 0.0), 1.0)
BOX = Box((5.0, 0.0, 0.0), (1.0, 2.0, 3.0))
CYLINDER = Cylinder((0.0, 5.0, 0.0), 1.0, 4.0)  # vertical, z from 0 to 4


@pytest.fixture
def field():
    return ObstacleField([SPHERE, BOX, CYLINDER])


def close(a, b, tol=1e-12):
    return all(abs(x - y) <= tol for x, y in zip(a, b)) and len(a) == len(b)


def test_distances_are_to_the_surface_and_zero_inside(field):
    assert field.point_distance_m(0, (3.0, 4.0, 0.0)) == 4.0
    assert field.point_distance_m(0, (0.2, 0.3, 0.1)) == 0.0
    assert field.point_distance_m(1, (7.0, 0.0, 0.0)) == 1.0  # a face
    assert math.isclose(field.point_distance_m(1, (7.0, 3.0, 0.0)), math.sqrt(2.0), abs_tol=1e-15)  # an edge
    assert math.isclose(field.point_distance_m(1, (7.0, 3.0, 4.0)), math.sqrt(3.0), abs_tol=1e-15)  # a corner
    assert field.point_distance_m(1, (5.5, -1.0, 2.9)) == 0.0


def test_the_cylinder_stands_on_its_base_and_is_closed_at_both_ends(field):
    assert math.isclose(field.point_distance_m(2, (0.0, 5.0, 4.5)), 0.5, abs_tol=1e-12)  # above the top
    assert math.isclose(field.point_distance_m(2, (0.3, 5.0, -0.5)), 0.5, abs_tol=1e-12)  # below the base
    assert math.isclose(field.point_distance_m(2, (3.0, 5.0, 2.0)), 2.0, abs_tol=1e-12)  # beside
    assert math.isclose(field.point_distance_m(2, (0.0, 8.0, 7.0)), math.sqrt(13.0), abs_tol=1e-12)  # past the rim
    assert field.point_distance_m(2, (0.0, 5.0, 3.9)) == 0.0  # on the axis, inside
    assert close(field.closest_point_m(2, (3.0, 5.0, 2.0)), (1.0, 5.0, 2.0))
    assert close(field.closest_point_m(2, (0.0, 8.0, 7.0)), (0.0, 6.0, 4.0))


def test_closest_points_project_outside_points_and_keep_inside_ones(field):
    assert close(field.closest_point_m(0, (0.0, 3.0, 4.0)), (0.0, 0.6, 0.8))
    assert close(field.closest_point_m(1, (9.0, 5.0, -1.0)), (6.0, 2.0, -1.0))
    assert field.closest_point_m(1, (5.5, 0.0, 0.0)) == (5.5, 0.0, 0.0)


def test_nearest_is_over_all_obstacles_with_ties_to_the_lower_index(field):
    assert field.nearest((3.0, 0.0, 0.0)) == (1, 1.0)
    assert field.distance_m((0.0, 5.0, 6.0)) == 2.0
    assert close(field.nearest_point_m((0.0, 5.0, 6.0)), (0.0, 5.0, 4.0))
    twins = ObstacleField([Sphere((0.0, 0.0, 0.0), 1.0), Sphere((4.0, 0.0, 0.0), 1.0)])
    assert twins.nearest((2.0, 0.0, 0.0)) == (0, 1.0)


def test_a_segment_through_an_obstacle_touches_it_at_its_first_point_inside(field):
    sc = field.segment_clearance((-3.0, 0.5, 0.0), (3.0, 0.5, 0.0))
    assert (sc.obstacle, sc.distance_m) == (0, 0.0)
    assert close(sc.point_on_segment_m, (-math.sqrt(0.75), 0.5, 0.0))
    assert sc.point_on_obstacle_m == sc.point_on_segment_m
    assert not field.segment_is_clear((-3.0, 0.5, 0.0), (3.0, 0.5, 0.0), 0.0 + 1e-9)


def test_a_segment_that_misses_reports_both_closest_points(field):
    a, b = (2.0, -4.0, 0.0), (2.0, 4.0, 0.0)
    sc = field.segment_clearance(a, b)
    assert sc.obstacle == 0 and math.isclose(sc.distance_m, 1.0, abs_tol=1e-12)
    assert close(sc.point_on_segment_m, (2.0, 0.0, 0.0), 1e-6)
    assert close(sc.point_on_obstacle_m, (1.0, 0.0, 0.0), 1e-6)
    assert field.segment_distance_m(1, a, b) == 2.0
    assert field.segment_is_clear(a, b, 0.99) and not field.segment_is_clear(a, b, 1.01)
    assert field.point_is_clear((2.0, 0.0, 0.0), 1.0) and not field.point_is_clear((2.0, 0.0, 0.0), 1.0 + 1e-12)
    # By bounding boxes: the sphere's and the cylinder's are 1 m from the segment's, the box's 2 m.
    assert [field.candidates_near_segment(a, b, m) for m in (0.5, 1.0, 2.0)] == [[], [0, 2], [0, 1, 2]]


def test_a_degenerate_segment_is_its_point(field):
    p = (0.0, 5.0, 6.0)
    assert field.segment_distance_m(2, p, p) == field.point_distance_m(2, p) == 2.0
    sc = field.segment_clearance_to(2, p, p)
    assert sc == SegmentClearance(2, 2.0, p, field.closest_point_m(2, p))


def test_numpy_points_in_float_tuples_out(field):
    q = field.closest_point_m(0, np.array([0.0, 3.0, 4.0]))
    assert type(q) is tuple and all(type(x) is float for x in q)
    assert field.nearest(np.array([3, 0, 0])) == (1, 1.0)


def test_empty_non_finite_and_unknown_index_answer_like_rust(field):
    empty = ObstacleField([])
    assert len(empty) == 0 and empty.nearest((0.0, 0.0, 0.0)) is None
    assert empty.distance_m((0.0, 0.0, 0.0)) == math.inf
    assert empty.segment_clearance((0.0, 0.0, 0.0), (1.0, 0.0, 0.0)) is None
    assert empty.segment_is_clear((0.0, 0.0, 0.0), (1.0, 0.0, 0.0), 100.0)
    nan = (math.nan, 0.0, 0.0)
    assert field.nearest(nan) is None and math.isnan(field.point_distance_m(0, nan))
    assert field.segment_clearance(nan, (0.0, 0.0, 0.0)) is None
    assert not field.segment_is_clear((0.0, 9.0, 9.0), (math.inf, 9.0, 9.0), 0.0)
    assert not field.point_is_clear((0.0, 9.0, 9.0), math.nan)
    assert field.point_distance_m(3, (0.0, 0.0, 0.0)) == math.inf
    assert field.segment_distance_m(-1, (0.0, 0.0, 0.0), (1.0, 0.0, 0.0)) == math.inf
    assert field.closest_point_m(3, (0.0, 0.0, 0.0)) is None and field.aabb_m(3) is None


def test_the_field_of_a_map_holds_its_obstacles_in_order():
    m = decode_map(json.dumps(MAP))
    field = ObstacleField.from_map(m)
    assert field.obstacles == m.obstacles and len(field) == 3
    assert field.aabb_m(2) == ((8.7, 8.7, 0.0), (9.3, 9.3, 12.0))
    k, d = field.nearest((9.0, 9.0, 13.0))
    assert k == 2 and math.isclose(d, 1.0, abs_tol=1e-12)
