//! Obstacles as parry3d-f64 shapes, and the clearance queries the planner and the sim need.
//! Every public signature takes and returns nalgebra `Vector3<f64>`; parry's glam types stay
//! in `entry` (one obstacle's solid).
//!
//! Segment queries minimise the exact point distance along the segment instead of calling
//! parry's GJK: the distance from a moving point to a convex set is convex in the segment
//! parameter, so a golden-section search on parry's exact point projections converges to the
//! true minimum (≈1e-12 m), where GJK on a curved cylinder stops at a relative gap of ≈1e-8
//! and asserts on non-finite input. `segment_is_clear` and `segment_clearance` share that
//! code, so they agree at the boundary.
//!
//! The Python SDK repeats these queries float for float (python/silent_swarm/shapes.py and
//! field.py; tests/tests/python/field.rs compares them): a change here is a change there.
use nalgebra::Vector3;

use swarm_protocol::model::Obstacle;

mod boxes;
mod entry;
mod line;
use boxes::BoxesAlongX;
use entry::{entry, Entry};
pub use line::{closest_on_segment, first_inside, golden_minimum, segment_point_distance_m};

thread_local! {
    /// Each thread's scratch list of (lower bound, obstacle) of a clearance query: the
    /// world's contact check asks one per drone per tick.
    static BOUNDS: std::cell::RefCell<Vec<(f64, usize)>> = const { std::cell::RefCell::new(Vec::new()) };
}

/// The closest approach of a segment to the obstacles.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SegmentClearance {
    /// Index of the obstacle (into [`ObstacleField::obstacles`]).
    pub obstacle: usize,
    /// Distance from the segment to that obstacle's surface, metres (0 when they touch).
    pub distance_m: f64,
    /// The closest point on the segment; on contact, the first point (from `a`) inside.
    pub point_on_segment_m: Vector3<f64>,
    /// The closest point on the obstacle (equal to `point_on_segment_m` on contact).
    pub point_on_obstacle_m: Vector3<f64>,
}

/// The static obstacles of a scenario, ready for distance queries.
#[derive(Debug, Clone)]
pub struct ObstacleField {
    obstacles: Vec<Obstacle>,
    entries: Vec<Entry>,
    /// The entries' boxes along x, for [`ObstacleField::segment_lower_bound_m`].
    boxes: BoxesAlongX,
}

fn finite(v: &Vector3<f64>) -> bool {
    v.iter().all(|x| x.is_finite())
}

impl ObstacleField {
    /// Builds the field. Never panics: sizes that are negative or not finite (which scenario
    /// validation refuses) are treated as 0.
    pub fn new(obstacles: &[Obstacle]) -> Self {
        let entries: Vec<Entry> = obstacles.iter().map(entry).collect();
        ObstacleField {
            obstacles: obstacles.to_vec(),
            boxes: BoxesAlongX::new(entries.iter().map(|e| (e.aabb_min_m, e.aabb_max_m))),
            entries,
        }
    }

    /// Number of obstacles.
    pub fn len(&self) -> usize {
        self.obstacles.len()
    }

    /// True when there are no obstacles.
    pub fn is_empty(&self) -> bool {
        self.obstacles.is_empty()
    }

    /// The obstacles, in scenario order.
    pub fn obstacles(&self) -> &[Obstacle] {
        &self.obstacles
    }

    /// Axis-aligned bounding box (min, max) of obstacle `k`, metres. Panics-free: None if
    /// `k` is out of range.
    pub fn aabb_m(&self, k: usize) -> Option<(Vector3<f64>, Vector3<f64>)> {
        self.entries.get(k).map(|e| (e.aabb_min_m, e.aabb_max_m))
    }

    /// Distance from `p` to the surface of obstacle `k`, metres (0 inside; +inf if `k` is out
    /// of range; NaN if `p` is not finite).
    pub fn point_distance_m(&self, k: usize, p: &Vector3<f64>) -> f64 {
        match self.entries.get(k) {
            Some(e) if finite(p) => e.distance(p),
            Some(_) => f64::NAN,
            None => f64::INFINITY,
        }
    }

    /// Distance from segment a→b to the surface of obstacle `k`, metres (0 on contact; +inf
    /// if `k` is out of range; NaN for non-finite endpoints).
    pub fn segment_distance_m(&self, k: usize, a: &Vector3<f64>, b: &Vector3<f64>) -> f64 {
        self.per_obstacle(k, a, b, |e| e.segment_min(a, b, f64::NEG_INFINITY).1)
    }

    /// True when segment a→b comes closer than `reach_m` to obstacle `k`: the answer of
    /// `segment_distance_m(k, a, b) < reach_m`, decided at the first probe that is closer
    /// (the search takes the same steps until then).
    pub fn segment_within_m(
        &self,
        k: usize,
        a: &Vector3<f64>,
        b: &Vector3<f64>,
        reach_m: f64,
    ) -> bool {
        self.per_obstacle(k, a, b, |e| e.segment_min(a, b, reach_m).1) < reach_m
    }

    /// A lower bound of the segment a→b's distance to obstacle `k` (closed forms: bounding
    /// sphere, box gap, a cylinder's radial gap), never above `segment_distance_m`; +inf if
    /// `k` is out of range, NaN for non-finite endpoints.
    pub fn segment_lower_bound_to_m(&self, k: usize, a: &Vector3<f64>, b: &Vector3<f64>) -> f64 {
        self.per_obstacle(k, a, b, |e| e.segment_lower_bound(a, b))
    }

    /// `query` on obstacle `k` for the segment a→b: +inf if `k` is out of range, NaN for
    /// non-finite endpoints (so no comparison with it holds).
    fn per_obstacle(
        &self,
        k: usize,
        a: &Vector3<f64>,
        b: &Vector3<f64>,
        query: impl FnOnce(&Entry) -> f64,
    ) -> f64 {
        match self.entries.get(k) {
            Some(e) if finite(a) && finite(b) => query(e),
            Some(_) => f64::NAN,
            None => f64::INFINITY,
        }
    }

    /// A lower bound of the segment a→b's clearance (the gap between the segment's box and
    /// the nearest obstacle's), +inf without obstacles; NaN for a non-finite segment. Cheap:
    /// no projection and one square root.
    pub fn segment_lower_bound_m(&self, a: &Vector3<f64>, b: &Vector3<f64>) -> f64 {
        if !finite(a) || !finite(b) {
            return f64::NAN;
        }
        if self.entries.is_empty() {
            return f64::INFINITY;
        }
        let gap2 = self.boxes.nearest_gap2(&a.inf(b), &a.sup(b));
        (gap2.sqrt() - 1e-9).max(0.0)
    }

    /// Indices of the obstacles whose bounding box comes within `margin_m` of the box
    /// spanned by `a` and `b`, in index order (a superset of those within `margin_m`).
    pub fn candidates_near_segment(
        &self,
        a: &Vector3<f64>,
        b: &Vector3<f64>,
        margin_m: f64,
    ) -> impl Iterator<Item = usize> + '_ {
        let lo = a.inf(b).add_scalar(-margin_m);
        let hi = a.sup(b).add_scalar(margin_m);
        self.entries
            .iter()
            .enumerate()
            .filter(move |(_, e)| e.aabb_overlaps(&lo, &hi))
            .map(|(k, _)| k)
    }

    /// The nearest point on obstacle `k` to `p` (p itself inside), or None if out of range.
    pub fn closest_point_m(&self, k: usize, p: &Vector3<f64>) -> Option<Vector3<f64>> {
        self.entries.get(k).map(|e| e.project(p).1)
    }

    /// Index and distance (0 inside) of the obstacle nearest to `p`; ties go to the lower
    /// index. None without obstacles or for a non-finite `p`.
    pub fn nearest(&self, p: &Vector3<f64>) -> Option<(usize, f64)> {
        if !finite(p) {
            return None;
        }
        let mut best: Option<(usize, f64)> = None;
        for (k, e) in self.entries.iter().enumerate() {
            // The AABB distance is a lower bound: skip what cannot beat the best.
            if let Some((_, d)) = best {
                if aabb_distance(&e.aabb_min_m, &e.aabb_max_m, p) >= d {
                    continue;
                }
            }
            let d = e.distance(p);
            if best.is_none_or(|(_, bd)| d < bd) {
                best = Some((k, d));
            }
        }
        best
    }

    /// The closest approach of segment a→b to any obstacle (the minimum over obstacles, ties
    /// to the lower index). None without obstacles or for non-finite endpoints.
    pub fn segment_clearance(
        &self,
        a: &Vector3<f64>,
        b: &Vector3<f64>,
    ) -> Option<SegmentClearance> {
        self.clearance_within(a, b, None)
    }

    /// [`ObstacleField::segment_clearance`] when it is closer than `upper_m`, else None: the
    /// same result bit for bit, without looking at obstacles that cannot come that close (the
    /// world's swept contact check needs only the drones closer than the tick's smallest
    /// clearance so far or `r_min`).
    pub fn segment_clearance_below(
        &self,
        a: &Vector3<f64>,
        b: &Vector3<f64>,
        upper_m: f64,
    ) -> Option<SegmentClearance> {
        self.clearance_within(a, b, Some(upper_m))
            .filter(|c| c.distance_m < upper_m)
    }

    fn clearance_within(
        &self,
        a: &Vector3<f64>,
        b: &Vector3<f64>,
        upper_m: Option<f64>,
    ) -> Option<SegmentClearance> {
        if !finite(a) || !finite(b) || upper_m.is_some_and(f64::is_nan) {
            return None;
        }
        // Obstacles whose box is farther than `upper` from the segment's along an axis are
        // farther than `upper` from it: never the answer.
        let reach = upper_m.filter(|u| u.is_finite());
        let (lo, hi) = match reach {
            Some(u) => (a.inf(b).add_scalar(-u), a.sup(b).add_scalar(u)),
            None => (
                Vector3::repeat(f64::NEG_INFINITY),
                Vector3::repeat(f64::INFINITY),
            ),
        };
        BOUNDS.with_borrow_mut(|bounds| {
            bounds.clear();
            bounds.extend(
                self.entries
                    .iter()
                    .enumerate()
                    .filter(|(_, e)| e.aabb_overlaps(&lo, &hi))
                    .map(|(k, e)| (e.segment_lower_bound(a, b), k)),
            );
            self.nearest_of(a, b, reach, bounds)
        })
    }

    /// The (distance, index) minimum over the obstacles of `bounds` (each with its lower
    /// bound), None when none can come closer than `reach`.
    fn nearest_of(
        &self,
        a: &Vector3<f64>,
        b: &Vector3<f64>,
        reach: Option<f64>,
        bounds: &[(f64, usize)],
    ) -> Option<SegmentClearance> {
        // The obstacle of the nearest bound first: its exact distance is nearly always the
        // minimum and prunes the rest. The result is the (distance, index) minimum, as an
        // index-order scan gives it.
        let &(first_bound, first) = bounds
            .iter()
            .min_by(|x, y| x.0.total_cmp(&y.0).then(x.1.cmp(&y.1)))?;
        if reach.is_some_and(|u| first_bound >= u) {
            return None;
        }
        let (t, d) = self.entries[first].segment_min(a, b, f64::NEG_INFINITY);
        let mut best = (first, t, d);
        for &(bound, k) in bounds {
            if k == first || reach.is_some_and(|u| bound >= u) {
                continue;
            }
            let (bk, _, bd) = best;
            if bound > bd || (bound == bd && k > bk) {
                continue;
            }
            let (t, d) = self.entries[k].segment_min(a, b, f64::NEG_INFINITY);
            if d < bd || (d == bd && k < bk) {
                best = (k, t, d);
            }
        }
        let best = Some(best);
        let (k, mut t, d) = best?;
        let e = &self.entries[k];
        if d == 0.0 {
            // Contact: report the first point inside. The zero set of a convex function is an
            // interval and the distance is positive before it, so bisection on [0, t] finds it.
            let dir = b - a;
            t = first_inside(|x| e.distance(&(a + dir * x)) == 0.0, t);
            let p = a + dir * t;
            return Some(SegmentClearance {
                obstacle: k,
                distance_m: 0.0,
                point_on_segment_m: p,
                point_on_obstacle_m: p,
            });
        }
        let p = a + (b - a) * t;
        let (_, q) = e.project(&p);
        Some(SegmentClearance {
            obstacle: k,
            distance_m: d,
            point_on_segment_m: p,
            point_on_obstacle_m: q,
        })
    }

    /// The closest approach of segment a→b to obstacle `k` alone (the per-obstacle rows of
    /// the k-bend planner's refinement). None for an unknown `k` or non-finite endpoints.
    pub fn segment_clearance_to(
        &self,
        k: usize,
        a: &Vector3<f64>,
        b: &Vector3<f64>,
    ) -> Option<SegmentClearance> {
        let e = self.entries.get(k)?;
        if !finite(a) || !finite(b) {
            return None;
        }
        let (t, d) = e.segment_min(a, b, f64::NEG_INFINITY);
        let p = a + (b - a) * t;
        let q = if d == 0.0 { p } else { e.project(&p).1 };
        Some(SegmentClearance {
            obstacle: k,
            distance_m: d,
            point_on_segment_m: p,
            point_on_obstacle_m: q,
        })
    }

    /// True when segment a→b keeps at least `clearance_m` from every obstacle surface.
    /// Culls by AABB and bounding sphere, stops at the first violation. Non-finite endpoints
    /// are never clear.
    pub fn segment_is_clear(&self, a: &Vector3<f64>, b: &Vector3<f64>, clearance_m: f64) -> bool {
        if !finite(a) || !finite(b) || clearance_m.is_nan() {
            return false;
        }
        let lo = a.inf(b).add_scalar(-clearance_m);
        let hi = a.sup(b).add_scalar(clearance_m);
        self.entries.iter().all(|e| {
            !e.aabb_overlaps(&lo, &hi)
                || e.segment_lower_bound(a, b) >= clearance_m
                || e.segment_min(a, b, clearance_m).1 >= clearance_m
        })
    }

    /// True when point `p` keeps at least `clearance_m` from every obstacle surface.
    pub fn point_is_clear(&self, p: &Vector3<f64>, clearance_m: f64) -> bool {
        self.segment_is_clear(p, p, clearance_m)
    }
}

/// Distance from `p` to an axis-aligned box (0 inside).
fn aabb_distance(lo: &Vector3<f64>, hi: &Vector3<f64>, p: &Vector3<f64>) -> f64 {
    let mut s = 0.0;
    for i in 0..3 {
        let d = (lo[i] - p[i]).max(p[i] - hi[i]).max(0.0);
        s += d * d;
    }
    s.sqrt()
}
