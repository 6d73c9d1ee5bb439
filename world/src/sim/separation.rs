//! Separation checks over one tick, swept: each drone moves along the straight segment from
//! its old to its new position, so two drones that pass through each other inside a tick, or
//! a drone that clips an obstacle's corner, are caught. Results do not depend on the search
//! method: every pair closer than `r_min` is found and the minimum is exact.
use nalgebra::Vector3;

use crate::geometry::ObstacleField;

/// Smallest distance during the tick between drones `a` and `b` moving linearly. Always
/// computed with the lower id first, so the value is the same whichever way it is found.
fn swept(prev: &[Vector3<f64>], next: &[Vector3<f64>], a: usize, b: usize) -> f64 {
    let (i, j) = (a.min(b), a.max(b));
    let r0 = prev[i] - prev[j];
    let dr = (next[i] - next[j]) - r0;
    let len2 = dr.norm_squared();
    let t = if len2 > 0.0 {
        (-r0.dot(&dr) / len2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    (r0 + dr * t).norm()
}

/// The gap along axis `k` between the spans drones `a` and `b` sweep during the tick (0 when
/// they overlap): a lower bound of their swept distance.
fn span_gap(prev: &[Vector3<f64>], next: &[Vector3<f64>], a: usize, b: usize, k: usize) -> f64 {
    let (a0, a1) = (prev[a][k], next[a][k]);
    let (b0, b1) = (prev[b][k], next[b][k]);
    larger(
        smaller(b0, b1) - larger(a0, a1),
        smaller(a0, a1) - larger(b0, b1),
    )
}

/// `f64::min` and `max` as one compare and select each, without their NaN handling (a few
/// instructions more each, in the sweep's inner loop). The same results for any input: the
/// same gap for finite positions (up to a zero's sign), and a pair with a NaN position has a
/// NaN swept distance, which counts neither as the minimum nor as a loss, skipped or not.
#[inline(always)]
fn smaller(x: f64, y: f64) -> f64 {
    if x < y {
        x
    } else {
        y
    }
}

#[inline(always)]
fn larger(x: f64, y: f64) -> f64 {
    if x > y {
        x
    } else {
        y
    }
}

/// Pairs of `airborne` drones closer than `r_min_m` during the tick, as sorted
/// `(lower id, higher id, distance)`, and the smallest pair distance (+inf for < 2 drones).
///
/// Sort and sweep along the axis where the drones spread most, with a window of
/// max(best so far, r_min): a pair farther apart than that along the axis can be neither a
/// loss nor the minimum. The first best comes from neighbours in sweep order, so the window
/// is small from the start.
#[cfg(test)]
pub(crate) fn drone_pairs(
    prev: &[Vector3<f64>],
    next: &[Vector3<f64>],
    airborne: &[usize],
    r_min_m: f64,
) -> (Vec<(u32, u32, f64)>, f64) {
    drone_pairs_with(prev, next, airborne, r_min_m, &mut Vec::new())
}

/// [`drone_pairs`] with the sweep list kept by the caller (no allocation in steady state).
pub(crate) fn drone_pairs_with(
    prev: &[Vector3<f64>],
    next: &[Vector3<f64>],
    airborne: &[usize],
    r_min_m: f64,
    items: &mut Vec<(f64, f64, usize)>,
) -> (Vec<(u32, u32, f64)>, f64) {
    let mut best = f64::INFINITY;
    let mut hits = Vec::new();
    if airborne.len() < 2 {
        return (hits, best);
    }
    let spread = |k: usize| {
        let lo = airborne
            .iter()
            .map(|&i| next[i][k])
            .fold(f64::INFINITY, f64::min);
        let hi = airborne
            .iter()
            .map(|&i| next[i][k])
            .fold(f64::NEG_INFINITY, f64::max);
        hi - lo
    };
    let (x, y, z) = (spread(0), spread(1), spread(2));
    let axis = if x >= y && x >= z {
        0
    } else if y >= z {
        1
    } else {
        2
    };
    items.clear();
    items.extend(airborne.iter().map(|&i| {
        let (a, b) = (prev[i][axis], next[i][axis]);
        (a.min(b), a.max(b), i)
    }));
    // Unstable sorts never allocate; the keys are unique (drone ids), so the order is the same.
    items.sort_unstable_by(|x, y| x.0.total_cmp(&y.0).then(x.2.cmp(&y.2)));
    for w in items.windows(2) {
        best = best.min(swept(prev, next, w[0].2, w[1].2));
    }
    let (u, w) = ((axis + 1) % 3, (axis + 2) % 3);
    for (x, &(_, hi_a, a)) in items.iter().enumerate() {
        for &(lo_b, _, b) in &items[x + 1..] {
            let window = best.max(r_min_m);
            if lo_b - hi_a > window {
                break;
            }
            // Farther apart than the window on another axis for the whole tick: neither the
            // minimum nor a loss (the swept distance is at least that gap).
            // Less a nanometre: rounding in `swept` never makes a skipped pair the minimum.
            let gap = span_gap(prev, next, a, b, u).max(span_gap(prev, next, a, b, w));
            if gap - 1e-9 > window {
                continue;
            }
            let d = swept(prev, next, a, b);
            best = best.min(d);
            if d < r_min_m {
                hits.push((a.min(b) as u32, a.max(b) as u32, d));
            }
        }
    }
    hits.sort_unstable_by_key(|h| (h.0, h.1));
    (hits, best)
}

/// (drone, obstacle) contacts closer than `r_min_m` during the tick, sorted, and the smallest
/// drone–obstacle clearance (+inf without obstacles or drones).
pub(crate) fn obstacle_contacts(
    prev: &[Vector3<f64>],
    next: &[Vector3<f64>],
    airborne: &[usize],
    field: &ObstacleField,
    r_min_m: f64,
    order: &mut Vec<(f64, usize)>,
) -> (Vec<(u32, u32, f64)>, f64) {
    let mut best = f64::INFINITY;
    let mut hits = Vec::new();
    // Drones by a cheap lower bound of their clearance, nearest first: the first exact
    // clearance is nearly always the tick's smallest and the bound ends the loop at the
    // next drone. The smallest is the same in any order (a drone is skipped only when it
    // cannot beat it), and so are the contacts (each below r_min is always computed).
    order.clear();
    order.extend(airborne.iter().map(|&i| {
        let bound = field.segment_lower_bound_m(&prev[i], &next[i]);
        (if bound.is_nan() { f64::INFINITY } else { bound }, i)
    }));
    order.sort_unstable_by(|x, y| x.0.total_cmp(&y.0).then(x.1.cmp(&y.1)));
    for &(bound, i) in order.iter() {
        // Only a drone closer than the smallest clearance so far, or than r_min, changes
        // the result (the same bits as every drone's exact clearance).
        let upper = best.max(r_min_m);
        if bound >= upper {
            break;
        }
        let (a, b) = (&prev[i], &next[i]);
        let Some(c) = field.segment_clearance_below(a, b, upper) else {
            continue;
        };
        best = best.min(c.distance_m);
        if c.distance_m < r_min_m {
            for k in field.candidates_near_segment(a, b, r_min_m) {
                // The nearest is known; the others are computed unless their bound says
                // they are beyond r_min (the same contacts).
                let d = if k == c.obstacle {
                    c.distance_m
                } else if field.segment_lower_bound_to_m(k, a, b) >= r_min_m {
                    continue;
                } else {
                    field.segment_distance_m(k, a, b)
                };
                if d < r_min_m {
                    hits.push((i as u32, k as u32, d));
                }
            }
        }
    }
    hits.sort_unstable_by_key(|h| (h.0, h.1));
    (hits, best)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A seeded stream of uniforms in [0, 1) (an LCG: enough for test geometry).
    fn uniforms(seed: u64) -> impl FnMut() -> f64 {
        let mut s = seed;
        move || {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (s >> 11) as f64 / (1u64 << 53) as f64
        }
    }

    #[test]
    fn crossing_inside_a_tick_is_caught() {
        // Head-on at 4 m/s relative: they pass through each other between the two samples.
        let prev = vec![Vector3::new(0.0, 0.0, 0.0), Vector3::new(0.3, 0.0, 0.0)];
        let next = vec![Vector3::new(0.3, 0.0, 0.0), Vector3::new(0.0, 0.0, 0.0)];
        let (hits, best) = drone_pairs(&prev, &next, &[0, 1], 0.5);
        assert_eq!(hits.len(), 1);
        assert_eq!(best, 0.0);
    }

    /// The ordered, pruned obstacle check gives what every drone's exact clearance gives:
    /// the contacts below r_min and the smallest clearance, bit for bit.
    #[test]
    fn obstacle_check_matches_every_drones_clearance() {
        use crate::scenario::Obstacle;
        let mut rnd = uniforms(777);
        let mut order = Vec::new();
        let mut with_contacts = 0;
        for round in 0..40 {
            let obstacles: Vec<Obstacle> = (0..1 + round % 9)
                .map(|k| {
                    let c = [rnd() * 20.0, rnd() * 20.0, rnd() * 6.0];
                    match k % 3 {
                        0 => Obstacle::Sphere {
                            centre_m: c,
                            radius_m: 0.2 + rnd() * 2.0,
                        },
                        1 => Obstacle::Box {
                            centre_m: c,
                            half_extents_m: [0.2 + rnd(), 0.2 + rnd(), 0.2 + rnd()],
                        },
                        _ => Obstacle::Cylinder {
                            base_m: [c[0], c[1], 0.0],
                            radius_m: 0.2 + rnd(),
                            height_m: 1.0 + rnd() * 8.0,
                        },
                    }
                })
                .collect();
            let field = ObstacleField::new(&obstacles);
            let n = 10 + round;
            let prev: Vec<_> = (0..n)
                .map(|_| Vector3::new(rnd() * 20.0, rnd() * 20.0, rnd() * 6.0))
                .collect();
            let next: Vec<_> = prev
                .iter()
                .map(|p| p + Vector3::new(rnd() - 0.5, rnd() - 0.5, rnd() - 0.5) * 0.4)
                .collect();
            let ids: Vec<usize> = (0..n).filter(|i| i % 5 != 2).collect();
            let r_min = 0.5 + rnd();
            let (hits, best) = obstacle_contacts(&prev, &next, &ids, &field, r_min, &mut order);
            let mut want = Vec::new();
            let mut want_best = f64::INFINITY;
            for &i in &ids {
                let c = field.segment_clearance(&prev[i], &next[i]).expect("finite");
                want_best = want_best.min(c.distance_m);
                for k in 0..field.len() {
                    let d = field.segment_distance_m(k, &prev[i], &next[i]);
                    if d < r_min {
                        want.push((i as u32, k as u32, d));
                    }
                }
            }
            assert_eq!(hits, want, "round {round}");
            assert_eq!(best.to_bits(), want_best.to_bits(), "round {round}");
            with_contacts += usize::from(!hits.is_empty());
        }
        assert!(with_contacts > 5, "rounds with contacts: {with_contacts}");
    }

    #[test]
    fn sweep_matches_brute_force() {
        let mut rnd = uniforms(12345);
        for round in 0..20 {
            let n = 50 + round * 10;
            let prev: Vec<_> = (0..n)
                .map(|_| Vector3::new(rnd() * 20.0, rnd() * 20.0, rnd() * (1.0 + round as f64)))
                .collect();
            let next: Vec<_> = prev
                .iter()
                .map(|p| p + Vector3::new(rnd() - 0.5, rnd() - 0.5, rnd() - 0.5) * 0.4)
                .collect();
            let ids: Vec<usize> = (0..n).filter(|i| i % 7 != 3).collect();
            let (hits, best) = drone_pairs(&prev, &next, &ids, 0.8);
            let mut want = Vec::new();
            let mut want_best = f64::INFINITY;
            for (x, &a) in ids.iter().enumerate() {
                for &b in &ids[x + 1..] {
                    let d = swept(&prev, &next, a, b);
                    want_best = want_best.min(d);
                    if d < 0.8 {
                        want.push((a as u32, b as u32, d));
                    }
                }
            }
            want.sort_by_key(|h| (h.0, h.1));
            assert_eq!(hits, want);
            assert_eq!(best, want_best);
        }
    }
}
