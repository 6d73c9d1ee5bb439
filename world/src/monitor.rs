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
//! only those get the two visibility queries, cached per (drone, bend) so a bend shared by
//! many drones (a wall gap, the goal) is tested once per drone.
use std::collections::BTreeMap;

use nalgebra::Vector3;

use crate::geometry::ObstacleField;
use crate::scenario::Obstacle;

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

/// Closest distance between segments p1→q1 and p2→q2 (Ericson, Real-Time Collision
/// Detection §5.1.9), robust to degenerate (point) segments.
pub fn segment_segment_distance(
    p1: &Vector3<f64>,
    q1: &Vector3<f64>,
    p2: &Vector3<f64>,
    q2: &Vector3<f64>,
) -> f64 {
    const EPS: f64 = 1e-18;
    let d1 = q1 - p1;
    let d2 = q2 - p2;
    let r = p1 - p2;
    let a = d1.norm_squared();
    let e = d2.norm_squared();
    let f = d2.dot(&r);
    let (s, t);
    if a <= EPS && e <= EPS {
        return r.norm();
    }
    if a <= EPS {
        s = 0.0;
        t = (f / e).clamp(0.0, 1.0);
    } else {
        let c = d1.dot(&r);
        if e <= EPS {
            t = 0.0;
            s = (-c / a).clamp(0.0, 1.0);
        } else {
            let b = d1.dot(&d2);
            let denom = a * e - b * b;
            let mut s0 = if denom > EPS * a * e {
                ((b * f - c * e) / denom).clamp(0.0, 1.0)
            } else {
                0.0
            };
            let mut t0 = (b * s0 + f) / e;
            if t0 < 0.0 {
                t0 = 0.0;
                s0 = (-c / a).clamp(0.0, 1.0);
            } else if t0 > 1.0 {
                t0 = 1.0;
                s0 = ((b - c) / a).clamp(0.0, 1.0);
            }
            s = s0;
            t = t0;
        }
    }
    let c1 = p1 + d1 * s;
    let c2 = p2 + d2 * t;
    let d = (c1 - c2).norm();
    if d.is_finite() {
        d
    } else {
        f64::INFINITY
    }
}

/// [`segment_segment_distance`] on plain arrays (for crates without nalgebra).
pub fn segment_segment_distance_arrays(
    p1: [f64; 3],
    q1: [f64; 3],
    p2: [f64; 3],
    q2: [f64; 3],
) -> f64 {
    segment_segment_distance(&p1.into(), &q1.into(), &p2.into(), &q2.into())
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

/// Distance from `p` to segment a→b.
fn point_segment(p: &Vector3<f64>, a: &Vector3<f64>, b: &Vector3<f64>) -> f64 {
    segment_segment_distance(p, p, a, b)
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
                point_segment(&Vector3::from(*centre_m), a, b) - radius_m >= r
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
    let legs: Vec<&Leg> = legs
        .iter()
        .filter(|l| {
            l.from_m.iter().all(|x| x.is_finite()) && l.bend_m.iter().all(|x| x.is_finite())
        })
        .collect();
    let half = 0.5 * r_min_m;
    // AABBs inflated by r_min/2 each: two legs within r_min have overlapping boxes.
    let mut boxes: Vec<(Vector3<f64>, Vector3<f64>, usize)> = legs
        .iter()
        .enumerate()
        .map(|(k, l)| {
            (
                l.from_m.inf(&l.bend_m).add_scalar(-half),
                l.from_m.sup(&l.bend_m).add_scalar(half),
                k,
            )
        })
        .collect();
    boxes.sort_by(|x, y| x.0.x.total_cmp(&y.0.x).then(x.2.cmp(&y.2)));
    // "D_k sees S_k" per leg, computed on first use: legs sharing a bend (the goal, a gap)
    // need only that, so such pairs never reach the distance, the sort or the map below.
    let mut sees_own: Vec<Option<bool>> = vec![None; legs.len()];
    let mut sees_own_bend = |k: usize| -> bool {
        *sees_own[k].get_or_insert_with(|| sees(field, &legs[k].from_m, &legs[k].bend_m, r_min_m))
    };
    let shared_bend_is_close = r_min_m > 1e-9;
    // In drone order, so the reported distance does not depend on the sweep's order.
    let leg_distance = |i: usize, j: usize| {
        let (a, b) = (legs[i], legs[j]);
        segment_segment_distance(&a.from_m, &a.bend_m, &b.from_m, &b.bend_m)
    };
    let mut close_pairs = 0u32;
    let mut close: Vec<(usize, usize, f64)> = Vec::new();
    for (n, (lo, hi, k)) in boxes.iter().enumerate() {
        for (lo2, hi2, k2) in &boxes[n + 1..] {
            if lo2.x > hi.x {
                break;
            }
            if lo2.y > hi.y || hi2.y < lo.y || lo2.z > hi.z || hi2.z < lo.z {
                continue;
            }
            let (la, lb) = (legs[*k], legs[*k2]);
            let (i, j) = if la.drone < lb.drone {
                (*k, *k2)
            } else {
                (*k2, *k)
            };
            if shared_bend_is_close && bits(&la.bend_m) == bits(&lb.bend_m) {
                // The legs meet at the shared bend; each must see its own bend.
                close_pairs += 1;
                if !(sees_own_bend(i) && sees_own_bend(j)) {
                    close.push((i, j, leg_distance(i, j)));
                }
                continue;
            }
            let d = leg_distance(i, j);
            if d < r_min_m {
                close_pairs += 1;
                close.push((i, j, d));
            }
        }
    }
    close.sort_by_key(|&(i, j, _)| (legs[i].drone, legs[j].drone));
    let mut cache: BTreeMap<(usize, [u64; 3]), bool> = BTreeMap::new();
    let mut sees = |from: usize, to: &Vector3<f64>| -> bool {
        if bits(to) == bits(&legs[from].bend_m) {
            return sees_own_bend(from);
        }
        *cache
            .entry((from, bits(to)))
            .or_insert_with(|| sees(field, &legs[from].from_m, to, r_min_m))
    };
    let mut out = MonitorTick {
        close_pairs,
        violations: Vec::new(),
    };
    for (i, j, d) in close {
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
mod tests {
    use super::*;

    fn v(x: f64, y: f64, z: f64) -> Vector3<f64> {
        Vector3::new(x, y, z)
    }

    fn leg(drone: u32, from: Vector3<f64>, bend: Vector3<f64>) -> Leg {
        Leg {
            drone,
            from_m: from,
            bend_m: bend,
        }
    }

    #[test]
    fn segment_distance_cases() {
        // Crossing in the plane.
        let d = segment_segment_distance(
            &v(0.0, 0.0, 0.0),
            &v(2.0, 2.0, 0.0),
            &v(0.0, 2.0, 0.0),
            &v(2.0, 0.0, 0.0),
        );
        assert!(d < 1e-12);
        // Skew lines one metre apart in z.
        let d = segment_segment_distance(
            &v(0.0, 0.0, 0.0),
            &v(2.0, 2.0, 0.0),
            &v(0.0, 2.0, 1.0),
            &v(2.0, 0.0, 1.0),
        );
        assert!((d - 1.0).abs() < 1e-12);
        // Parallel, offset.
        let d = segment_segment_distance(
            &v(0.0, 0.0, 0.0),
            &v(1.0, 0.0, 0.0),
            &v(0.5, 0.3, 0.0),
            &v(3.0, 0.3, 0.0),
        );
        assert!((d - 0.3).abs() < 1e-12);
        // Point to segment and point to point.
        let d = segment_segment_distance(
            &v(0.5, 2.0, 0.0),
            &v(0.5, 2.0, 0.0),
            &v(0.0, 0.0, 0.0),
            &v(1.0, 0.0, 0.0),
        );
        assert!((d - 2.0).abs() < 1e-12);
        let d = segment_segment_distance(
            &v(0.0, 0.0, 0.0),
            &v(0.0, 0.0, 0.0),
            &v(3.0, 4.0, 0.0),
            &v(3.0, 4.0, 0.0),
        );
        assert!((d - 5.0).abs() < 1e-12);
        // Beyond the ends.
        let d = segment_segment_distance(
            &v(0.0, 0.0, 0.0),
            &v(1.0, 0.0, 0.0),
            &v(2.0, 1.0, 0.0),
            &v(3.0, 5.0, 0.0),
        );
        assert!((d - 2f64.sqrt()).abs() < 1e-12);
    }

    #[test]
    fn sees_agrees_with_segment_is_clear() {
        use rand::{Rng, SeedableRng};
        let obstacles = vec![
            Obstacle::Cylinder {
                base_m: [5.0, 5.0, 0.0],
                radius_m: 1.0,
                height_m: 6.0,
            },
            Obstacle::Box {
                centre_m: [10.0, 3.0, 2.0],
                half_extents_m: [0.5, 2.0, 2.0],
            },
            Obstacle::Sphere {
                centre_m: [3.0, 9.0, 3.0],
                radius_m: 1.5,
            },
        ];
        let field = ObstacleField::new(&obstacles);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let mut p = || {
            v(
                rng.random_range(0.0..14.0),
                rng.random_range(0.0..12.0),
                rng.random_range(0.0..6.0),
            )
        };
        let (mut clear, mut blocked) = (0, 0);
        for _ in 0..3000 {
            let (a, b) = (p(), p());
            let want = field.segment_is_clear(&a, &b, 0.5);
            assert_eq!(sees(&field, &a, &b, 0.5), want, "{a:?} {b:?}");
            if want {
                clear += 1;
            } else {
                blocked += 1;
            }
        }
        assert!(clear > 100 && blocked > 100, "{clear} {blocked}");
    }

    #[test]
    fn crossing_legs_in_free_space_hold_the_conditions() {
        let field = ObstacleField::new(&[]);
        let legs = [
            leg(0, v(0.0, 0.0, 2.0), v(10.0, 5.0, 2.0)),
            leg(1, v(0.0, 5.0, 2.0), v(10.0, 0.0, 2.0)),
        ];
        let t = check(&field, 0.5, &legs);
        assert_eq!(t.close_pairs, 1);
        assert!(t.violations.is_empty());
    }

    #[test]
    fn far_apart_legs_are_not_checked() {
        let field = ObstacleField::new(&[]);
        let legs = [
            leg(0, v(0.0, 0.0, 2.0), v(10.0, 0.0, 2.0)),
            leg(1, v(0.0, 5.0, 2.0), v(10.0, 5.0, 2.0)),
        ];
        let t = check(&field, 0.5, &legs);
        assert_eq!(t, MonitorTick::default());
    }

    #[test]
    fn posts_blocking_the_other_bend_violate_the_conditions() {
        // The counterexample construction: posts at (7, 0) and (7, 5) block D0 → S1 and
        // D1 → S0, the legs cross at (5, 2.5).
        let post = |y: f64| Obstacle::Cylinder {
            base_m: [7.0, y, 0.0],
            radius_m: 0.5,
            height_m: 10.0,
        };
        let field = ObstacleField::new(&[post(0.0), post(5.0)]);
        let legs = [
            leg(1, v(0.0, 5.0, 2.0), v(10.25, 0.5, 2.0)),
            leg(0, v(0.0, 0.0, 2.0), v(10.25, 4.5, 2.0)),
        ];
        let t = check(&field, 0.5, &legs);
        assert_eq!(t.close_pairs, 1);
        assert_eq!(t.violations.len(), 1);
        let w = t.violations[0];
        assert_eq!((w.a, w.b), (0, 1));
        assert!(!w.a_sees_b && !w.b_sees_a);
        assert!(w.legs_distance_m < 1e-9);
        // One post only: one side sees, the other does not; still a violation.
        let field = ObstacleField::new(&[post(0.0)]);
        let t = check(&field, 0.5, &legs);
        assert_eq!(t.violations.len(), 1);
        assert!(!t.violations[0].a_sees_b);
        assert!(t.violations[0].b_sees_a);
    }

    #[test]
    fn shared_bend_is_seen_by_all_and_cached() {
        // A wall with a gap: everyone's bend is the gap; legs meet at the gap; all see it.
        let wall = |y0: f64, y1: f64| Obstacle::Box {
            centre_m: [20.0, 0.5 * (y0 + y1), 5.0],
            half_extents_m: [0.25, 0.5 * (y1 - y0), 5.0],
        };
        let field = ObstacleField::new(&[wall(0.0, 8.5), wall(11.5, 20.0)]);
        let gap = v(20.0, 10.0, 5.0);
        let legs: Vec<Leg> = (0..6)
            .map(|i| leg(i, v(3.0, 4.0 + 2.0 * i as f64, 5.0), gap))
            .collect();
        let t = check(&field, 0.5, &legs);
        assert_eq!(t.close_pairs, 15);
        assert!(t.violations.is_empty());
    }

    #[test]
    fn non_finite_legs_are_skipped_and_many_drones_are_fast_enough() {
        let field = ObstacleField::new(&[]);
        let mut legs = vec![leg(0, v(f64::NAN, 0.0, 0.0), v(1.0, 0.0, 0.0))];
        // 256 drones on a grid flying +x in parallel lanes 1 m apart: no pair is close.
        for i in 0..256u32 {
            let (y, z) = ((i % 16) as f64, (i / 16) as f64);
            legs.push(leg(i + 1, v(0.0, y, z), v(30.0, y, z)));
        }
        let t = check(&field, 0.5, &legs);
        assert_eq!(t.close_pairs, 0);
    }

    /// The all-pairs definition, without the sweep, the shared-bend shortcut or the caches.
    fn check_brute_force(field: &ObstacleField, r_min_m: f64, legs: &[Leg]) -> MonitorTick {
        let finite = |l: &&Leg| {
            l.from_m.iter().all(|x| x.is_finite()) && l.bend_m.iter().all(|x| x.is_finite())
        };
        let mut legs: Vec<&Leg> = legs.iter().filter(finite).collect();
        legs.sort_by_key(|l| l.drone);
        let mut out = MonitorTick::default();
        for (n, a) in legs.iter().enumerate() {
            for b in &legs[n + 1..] {
                let d = segment_segment_distance(&a.from_m, &a.bend_m, &b.from_m, &b.bend_m);
                if d >= r_min_m {
                    continue;
                }
                out.close_pairs += 1;
                let a_sees_b = sees(field, &a.from_m, &b.bend_m, r_min_m);
                let b_sees_a = sees(field, &b.from_m, &a.bend_m, r_min_m);
                if !(a_sees_b && b_sees_a) {
                    out.violations.push(Violation {
                        a: a.drone,
                        b: b.drone,
                        a_sees_b,
                        b_sees_a,
                        legs_distance_m: d,
                    });
                }
            }
        }
        out
    }

    #[test]
    fn sweep_and_shared_bend_shortcut_agree_with_all_pairs() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let posts: Vec<Obstacle> = (0..6)
            .map(|k| Obstacle::Cylinder {
                base_m: [3.0 + 3.0 * k as f64, 5.0 + (k % 3) as f64 * 3.0, 0.0],
                radius_m: 0.6,
                height_m: 8.0,
            })
            .collect();
        for (case, field) in [ObstacleField::new(&[]), ObstacleField::new(&posts)]
            .iter()
            .enumerate()
        {
            for trial in 0..40 {
                // A few shared bends (gaps, the goal) and some private ones.
                let shared: Vec<Vector3<f64>> = (0..3)
                    .map(|_| {
                        v(
                            rng.random_range(0.0..20.0),
                            rng.random_range(0.0..15.0),
                            4.0,
                        )
                    })
                    .collect();
                let legs: Vec<Leg> = (0..40u32)
                    .map(|i| {
                        let from = v(
                            rng.random_range(0.0..20.0),
                            rng.random_range(0.0..15.0),
                            rng.random_range(2.0..6.0),
                        );
                        let bend = if rng.random_bool(0.6) {
                            shared[rng.random_range(0..shared.len())]
                        } else {
                            from + v(
                                rng.random_range(-4.0..4.0),
                                rng.random_range(-4.0..4.0),
                                0.0,
                            )
                        };
                        // Ids out of order, so the (a, b) ordering is exercised.
                        leg((i * 17 + trial) % 41, from, bend)
                    })
                    .collect();
                let fast = check(field, 0.5, &legs);
                let slow = check_brute_force(field, 0.5, &legs);
                assert_eq!(fast, slow, "field case {case}, trial {trial}");
                if case == 1 && trial == 0 {
                    assert!(!slow.violations.is_empty(), "the posts block some pairs");
                }
            }
        }
    }
}
