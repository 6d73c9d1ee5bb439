//! The paper's safety conditions (Section VI), checked by the world every tick from the bends
//! the agents report. Pure; nothing computed here ever reaches an agent.
//!
//! For two flying drones i and j with first legs `D_i S_i` and `D_j S_j` (D the position at
//! the start of the tick, S the bend in this tick's command), the paper's argument needs, when
//! the legs meet, that `D_i` sees `S_j` and `D_j` sees `S_i`. Here "the legs meet" is "the two
//! segments come within `r_min` of each other" and "sees" is "the segment keeps `r_min` from
//! every obstacle surface" ([`ObstacleField::segment_is_clear`]). A pair whose legs meet and
//! for which either visibility fails *violates the conditions* this tick.
//!
//! Cost: every leg gets an AABB inflated by `r_min / 2`; a sort-and-sweep on x finds the pairs
//! whose boxes overlap, the exact segment–segment distance keeps the ones within `r_min`, and
//! only those get the two visibility queries, memoised per (drone, bend) so a bend shared by
//! many drones (a wall gap, the goal) is tested once per drone.
use nalgebra::Vector3;

use crate::geometry::{segment_point_distance_m, ObstacleField};

mod episodes;
mod segments;
mod taxonomy;

use crate::scenario::Obstacle;
pub use episodes::{Episode, EpisodeTracker, LOSS_HYSTERESIS_M};
pub use segments::{
    segment_segment_closest, segment_segment_distance, segment_segment_distance_arrays,
    SegmentClosest,
};
pub use taxonomy::{classify_loss, classify_loss_arrays, LossClass, SAME_BEND_M};

pub mod kbend;

/// One pair that violates the conditions at a tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Violation {
    /// Lower id.
    pub a: u32,
    /// Higher id.
    pub b: u32,
    /// `D_a` sees `S_b` (the segment keeps `r_min` from every obstacle).
    pub a_sees_b: bool,
    /// `D_b` sees `S_a`.
    pub b_sees_a: bool,
    /// Distance between the two first legs, metres (< `r_min`).
    pub legs_distance_m: f64,
}

/// What the monitor found at one tick.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct MonitorTick {
    /// Pairs whose first legs come within `r_min` (conditions checked).
    pub close_pairs: u32,
    /// The close pairs that violate the conditions, ordered by (a, b).
    pub violations: Vec<Violation>,
}

/// The first leg of one flying drone: position D and reported bend S.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Leg {
    /// Drone id.
    pub drone: u32,
    /// D: position at the start of the tick, metres.
    pub from_m: Vector3<f64>,
    /// S: the bend the drone reported, metres.
    pub bend_m: Vector3<f64>,
}

/// True when segment a→b misses the box [lo − r, hi + r] (slab test): then it keeps more
/// than `r` from everything inside [lo, hi].
fn misses_box(
    a: &Vector3<f64>,
    b: &Vector3<f64>,
    lo: &Vector3<f64>,
    hi: &Vector3<f64>,
    r: f64,
) -> bool {
    let d = b - a;
    let (mut t0, mut t1) = (0.0f64, 1.0f64);
    for i in 0..3 {
        let (l, h) = (lo[i] - r, hi[i] + r);
        if d[i].abs() < 1e-15 {
            if a[i] < l || a[i] > h {
                return true;
            }
            continue;
        }
        let (mut ta, mut tb) = ((l - a[i]) / d[i], (h - a[i]) / d[i]);
        if ta > tb {
            std::mem::swap(&mut ta, &mut tb);
        }
        t0 = t0.max(ta);
        t1 = t1.min(tb);
        if t0 > t1 {
            return true;
        }
    }
    false
}

/// "D sees S": segment a→b keeps at least `r` from every obstacle surface. The same
/// criterion as [`ObstacleField::segment_is_clear`]; closed forms decide the clear-cut cases
/// (the segment misses the box grown by `r`; it passes through a box; a sphere; a cylinder's
/// axis far enough, or near enough at a height inside the cylinder) and only the rest go to
/// the exact segment distance.
pub fn sees(field: &ObstacleField, a: &Vector3<f64>, b: &Vector3<f64>, r: f64) -> bool {
    let obstacles = field.obstacles();
    (0..field.len()).all(|k| {
        let Some((lo, hi)) = field.aabb_m(k) else {
            return true;
        };
        if misses_box(a, b, &lo, &hi, r) {
            return true;
        }
        match obstacles.get(k) {
            Some(Obstacle::Box { .. }) if !misses_box(a, b, &lo, &hi, 0.0) => false,
            Some(Obstacle::Sphere { centre_m, radius_m }) if *radius_m >= 0.0 => {
                segment_point_distance_m(a, b, &Vector3::from(*centre_m)) - radius_m >= r
            }
            Some(Obstacle::Cylinder {
                base_m,
                radius_m,
                height_m,
            }) if *radius_m >= 0.0 && *height_m >= 0.0 => {
                let base = Vector3::from(*base_m);
                let top = base + Vector3::new(0.0, 0.0, *height_m);
                let d = segment_segment_distance(a, b, &base, &top) - radius_m;
                if d >= r {
                    true
                } else {
                    // Near the axis: blocked for sure when the segment comes that near at a
                    // height strictly inside the cylinder; else ask the exact distance.
                    let inside = |p: &Vector3<f64>| {
                        let q = Vector3::new(base.x, base.y, p.z);
                        p.z > base.z && p.z < top.z && (p - q).norm() - radius_m < r
                    };
                    if inside(a) || inside(b) {
                        false
                    } else {
                        field.segment_distance_m(k, a, b) >= r
                    }
                }
            }
            _ => field.segment_distance_m(k, a, b) >= r,
        }
    })
}

fn bits(v: &Vector3<f64>) -> [u64; 3] {
    [v.x.to_bits(), v.y.to_bits(), v.z.to_bits()]
}

/// Checks the conditions for every pair of `legs` (flying drones with a command). Legs with
/// non-finite points are skipped. Deterministic: the result depends only on the inputs.
pub fn check(field: &ObstacleField, r_min_m: f64, legs: &[Leg]) -> MonitorTick {
    let mut scratch = MonitorScratch::default();
    check_with(field, r_min_m, legs.iter().copied(), &mut scratch);
    scratch.out
}

/// The buffers of [`check_with`], kept by the caller across ticks so that a steady-state tick
/// allocates nothing once they have grown to the swarm's size.
#[derive(Debug, Clone, Default)]
pub struct MonitorScratch {
    legs: Vec<Leg>,
    boxes: Vec<(Vector3<f64>, Vector3<f64>, usize)>,
    sees_own: Vec<Option<bool>>,
    close: Vec<(usize, usize, f64)>,
    /// Every close pair (leg indices, lower drone first), in the sweep's order: the pairs
    /// the tightened k-bend check ([`kbend::tighten`]) looks at. Not sorted: in a swarm
    /// flying to one goal every pair shares the bend and is close, and sorting N²/2 pairs
    /// each tick was most of the world's time at N = 256 (the check sorts its few results).
    all_close: Vec<(usize, usize)>,
    /// Memo of the cross visibility queries, sorted by (leg, bend bits).
    cache: Vec<((usize, [u64; 3]), bool)>,
    out: MonitorTick,
}

impl MonitorScratch {
    /// Buffers sized for `legs` drones and a few close pairs per drone (they grow beyond that
    /// only on a tick with more close pairs than any before).
    pub fn with_capacity(legs: usize) -> MonitorScratch {
        MonitorScratch {
            legs: Vec::with_capacity(legs),
            boxes: Vec::with_capacity(legs),
            sees_own: Vec::with_capacity(legs),
            close: Vec::with_capacity(4 * legs),
            all_close: Vec::with_capacity(4 * legs),
            cache: Vec::with_capacity(8 * legs),
            out: MonitorTick::default(),
        }
    }

    /// The close pairs of the last check (first legs within `r_min`), lower drone first, in
    /// no particular order.
    pub fn close_legs(&self) -> impl Iterator<Item = (&Leg, &Leg)> + '_ {
        self.all_close
            .iter()
            .map(|&(i, j)| (&self.legs[i], &self.legs[j]))
    }

    /// The result of the last check.
    pub fn result(&self) -> &MonitorTick {
        &self.out
    }
}

/// [`check`] with reusable buffers; the result lives in `scratch` until the next call. Drone
/// ids must be unique among `legs` (they are within a tick).
pub fn check_with<'s>(
    field: &ObstacleField,
    r_min_m: f64,
    legs: impl IntoIterator<Item = Leg>,
    scratch: &'s mut MonitorScratch,
) -> &'s MonitorTick {
    check_seeing_at(field, r_min_m, r_min_m, legs, scratch)
}

/// [`check_with`] with "sees" judged at `sees_m` instead of `r_min` (legs still meet within
/// `r_min`): at `r_min + tracking_margin`, the clearance the planner keeps, a pair can
/// violate although it holds the conditions at `r_min`.
pub fn check_seeing_at<'s>(
    field: &ObstacleField,
    r_min_m: f64,
    sees_m: f64,
    legs: impl IntoIterator<Item = Leg>,
    scratch: &'s mut MonitorScratch,
) -> &'s MonitorTick {
    let MonitorScratch {
        legs: finite,
        boxes,
        sees_own,
        close,
        all_close,
        cache,
        out,
    } = scratch;
    finite.clear();
    finite.extend(legs.into_iter().filter(|l| {
        l.from_m.iter().all(|x| x.is_finite()) && l.bend_m.iter().all(|x| x.is_finite())
    }));
    let legs: &[Leg] = finite;
    let half = 0.5 * r_min_m;
    // AABBs inflated by r_min/2 each: two legs within r_min have overlapping boxes.
    boxes.clear();
    boxes.extend(legs.iter().enumerate().map(|(k, l)| {
        (
            l.from_m.inf(&l.bend_m).add_scalar(-half),
            l.from_m.sup(&l.bend_m).add_scalar(half),
            k,
        )
    }));
    // Unstable sorts never allocate; the keys are unique (leg index, drone ids), so the
    // order is the same as a stable sort's.
    boxes.sort_unstable_by(|x, y| x.0.x.total_cmp(&y.0.x).then(x.2.cmp(&y.2)));
    // "D_k sees S_k" per leg, computed on first use: legs sharing a bend (the goal, a gap)
    // need only that, so such pairs never reach the distance, the sort or the memo below.
    sees_own.clear();
    sees_own.resize(legs.len(), None);
    let mut sees_own_bend = |k: usize| -> bool {
        *sees_own[k].get_or_insert_with(|| sees(field, &legs[k].from_m, &legs[k].bend_m, sees_m))
    };
    let shared_bend_is_close = r_min_m > 1e-9;
    // In drone order, so the reported distance does not depend on the sweep's order.
    let leg_distance = |i: usize, j: usize| {
        let (a, b) = (&legs[i], &legs[j]);
        segment_segment_distance(&a.from_m, &a.bend_m, &b.from_m, &b.bend_m)
    };
    let mut close_pairs = 0u32;
    close.clear();
    all_close.clear();
    for (n, (lo, hi, k)) in boxes.iter().enumerate() {
        for (lo2, hi2, k2) in &boxes[n + 1..] {
            if lo2.x > hi.x {
                break;
            }
            if lo2.y > hi.y || hi2.y < lo.y || lo2.z > hi.z || hi2.z < lo.z {
                continue;
            }
            let (la, lb) = (&legs[*k], &legs[*k2]);
            let (i, j) = if la.drone < lb.drone {
                (*k, *k2)
            } else {
                (*k2, *k)
            };
            if shared_bend_is_close && bits(&la.bend_m) == bits(&lb.bend_m) {
                // The legs meet at the shared bend; each must see its own bend.
                close_pairs += 1;
                all_close.push((i, j));
                if !(sees_own_bend(i) && sees_own_bend(j)) {
                    close.push((i, j, leg_distance(i, j)));
                }
                continue;
            }
            let d = leg_distance(i, j);
            if d < r_min_m {
                close_pairs += 1;
                all_close.push((i, j));
                close.push((i, j, d));
            }
        }
    }
    close.sort_unstable_by_key(|&(i, j, _)| (legs[i].drone, legs[j].drone));
    cache.clear();
    let mut sees = |from: usize, to: &Vector3<f64>| -> bool {
        if bits(to) == bits(&legs[from].bend_m) {
            return sees_own_bend(from);
        }
        let key = (from, bits(to));
        match cache.binary_search_by(|(k, _)| k.cmp(&key)) {
            Ok(p) => cache[p].1,
            Err(p) => {
                let seen = sees(field, &legs[from].from_m, to, sees_m);
                cache.insert(p, (key, seen));
                seen
            }
        }
    };
    out.close_pairs = close_pairs;
    out.violations.clear();
    for &(i, j, d) in close.iter() {
        let a_sees_b = sees(i, &legs[j].bend_m);
        let b_sees_a = sees(j, &legs[i].bend_m);
        if !(a_sees_b && b_sees_a) {
            out.violations.push(Violation {
                a: legs[i].drone,
                b: legs[j].drone,
                a_sees_b,
                b_sees_a,
                legs_distance_m: d,
            });
        }
    }
    out
}

#[cfg(test)]
mod tests;
