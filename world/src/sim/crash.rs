//! Solid bodies (`run.on_contact = "crash"`): each drone is a sphere of `body_radius_m`
//! about its centre. A drone whose body touches an obstacle (centre closer than the radius to
//! its surface) or another drone's body (centres closer than twice the radius) during a tick
//! crashes: it stops at the first point of its tick's segment where it touched.
//!
//! Within a tick every drone moves along its straight segment at constant speed (as the
//! separation checks assume). Contacts are taken in time order: an obstacle contact stops its
//! drone; a contact of two moving drones stops both at the moment they touch; a drone that
//! stopped (this tick or before, or an arrived drone hovering in the airspace) is a fixed
//! point from then on, and a moving drone that reaches it later in the tick stops there too.
//! So a contact that an earlier crash prevented (the other drone is no longer where it would
//! have been) is not counted, and one it caused is.
use nalgebra::Vector3;

use crate::geometry::ObstacleField;
use crate::protocol::{Collider, DRONE_FLYING, DRONE_LOST};

/// One drone's crash in a tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Crash {
    /// The drone.
    pub drone: usize,
    /// When it touched, as a fraction of the tick (0 = the start).
    pub t: f64,
    /// What it touched.
    pub hit: Collider,
}

/// A contact found on the segments, not yet taken.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Touch {
    /// Drone `0`'s body touches obstacle `1`.
    Obstacle(usize, usize),
    /// Two moving drones touch each other.
    Pair(usize, usize),
    /// Moving drone `0` reaches drone `1`, which stands still.
    Still(usize, usize),
}

impl Touch {
    /// Ties at the same instant are taken in this order (deterministic, id-ordered).
    fn key(&self) -> (u8, usize, usize) {
        match *self {
            Touch::Obstacle(d, k) => (0, d, k),
            Touch::Pair(a, b) => (1, a, b),
            Touch::Still(m, s) => (2, m, s),
        }
    }
}

/// The drones of one tick, as the step sees them.
pub(super) struct Bodies<'a> {
    /// Positions at the start of the tick.
    pub prev: &'a [Vector3<f64>],
    /// Positions at its end, as flown without contacts.
    pub next: &'a [Vector3<f64>],
    /// The drones in the airspace.
    pub airborne: &'a [usize],
    /// `DRONE_*` status codes at the start of the tick: a contact crashes a flying or lost
    /// drone; the other airborne drones (crashed before, arrived and hovering) stand still
    /// and are only hit.
    pub status: &'a [u8],
    /// Body radius, metres.
    pub radius_m: f64,
}

impl Bodies<'_> {
    /// Drone `i`'s position at fraction `t` of the tick.
    pub fn at(&self, i: usize, t: f64) -> Vector3<f64> {
        self.prev[i] + (self.next[i] - self.prev[i]) * t
    }
}

/// The crashes of one tick, in drone order. `pairs` are the drone pairs closer than
/// `r_min + hysteresis` during the tick and `contacts` the (drone, obstacle) pairs closer
/// than `r_min` (both from the separation checks, with their swept distances): bodies fit
/// inside `r_min` (`body_radius_m ≤ r_min_m / 2`), so every contact is among them. A tick
/// without a contact allocates nothing.
pub(super) fn find(
    bodies: &Bodies,
    field: &ObstacleField,
    pairs: &[(u32, u32, f64)],
    contacts: &[(u32, u32, f64)],
) -> Vec<Crash> {
    let r = bodies.radius_m;
    let touching_pairs = pairs.iter().filter(|p| p.2 < 2.0 * r);
    let touching_obstacles = contacts.iter().filter(|c| c.2 < r);
    if touching_pairs.clone().next().is_none() && touching_obstacles.clone().next().is_none() {
        return Vec::new();
    }
    let may_crash = |i: usize| matches!(bodies.status.get(i), Some(&DRONE_FLYING | &DRONE_LOST));
    let mut queue: Vec<(f64, Touch)> = Vec::new();
    for &(d, k, _) in touching_obstacles {
        let d = d as usize;
        if may_crash(d) {
            queue.push((
                first_obstacle_touch(bodies, field, d, k as usize),
                Touch::Obstacle(d, k as usize),
            ));
        }
    }
    for &(a, b, _) in touching_pairs {
        let (a, b) = (a as usize, b as usize);
        let touch = match (may_crash(a), may_crash(b)) {
            (true, true) => Touch::Pair(a, b),
            (true, false) => Touch::Still(a, b),
            (false, true) => Touch::Still(b, a),
            (false, false) => continue,
        };
        let rel0 = bodies.prev[a] - bodies.prev[b];
        let rel1 = bodies.next[a] - bodies.next[b];
        if let Some(t) = first_touch(&rel0, &rel1, 2.0 * r, 0.0) {
            queue.push((t, touch));
        }
    }
    let mut stopped: Vec<Option<f64>> = vec![None; bodies.prev.len()];
    let mut crashes = Vec::new();
    while let Some(at) = earliest(&queue) {
        let (t, touch) = queue.swap_remove(at);
        let mut newly = [None, None];
        match touch {
            Touch::Obstacle(d, k) if stopped[d].is_none() => {
                newly[0] = Some((d, Collider::Obstacle(k as u32)));
            }
            Touch::Pair(a, b) if stopped[a].is_none() && stopped[b].is_none() => {
                newly = [
                    Some((a, Collider::Drone(b as u32))),
                    Some((b, Collider::Drone(a as u32))),
                ];
            }
            Touch::Still(m, s) if stopped[m].is_none() => {
                newly[0] = Some((m, Collider::Drone(s as u32)));
            }
            // Its drone stopped earlier: this contact did not happen (a contact with a drone
            // that stopped earlier is found again from where that drone stopped).
            _ => continue,
        }
        for &(d, hit) in newly.iter().flatten() {
            stopped[d] = Some(t);
            crashes.push(Crash { drone: d, t, hit });
        }
        for &(d, _) in newly.iter().flatten() {
            let still = bodies.at(d, t);
            for &m in bodies.airborne {
                if m == d || !may_crash(m) || stopped[m].is_some() {
                    continue;
                }
                let rel0 = bodies.prev[m] - still;
                let rel1 = bodies.next[m] - still;
                if let Some(tm) = first_touch(&rel0, &rel1, 2.0 * r, t) {
                    queue.push((tm, Touch::Still(m, d)));
                }
            }
        }
    }
    crashes.sort_by_key(|c| c.drone);
    crashes
}

/// The index of the earliest contact of `queue` (ties by [`Touch::key`]).
fn earliest(queue: &[(f64, Touch)]) -> Option<usize> {
    (0..queue.len()).min_by(|&x, &y| {
        let (a, b) = (&queue[x], &queue[y]);
        a.0.total_cmp(&b.0).then(a.1.key().cmp(&b.1.key()))
    })
}

/// The first instant in `[from, 1]` at which a relative position moving linearly from
/// `rel0` (t = 0) to `rel1` (t = 1) is shorter than `reach_m` (`from` itself when it already
/// is); None if it never is.
fn first_touch(rel0: &Vector3<f64>, rel1: &Vector3<f64>, reach_m: f64, from: f64) -> Option<f64> {
    let dr = rel1 - rel0;
    if (rel0 + dr * from).norm() < reach_m {
        return Some(from);
    }
    // |rel0 + dr t|² = reach²: a t² + 2 b t + c = 0; outside at `from`, so the contact (if
    // any) begins at the smaller root.
    let a = dr.norm_squared();
    if a <= 0.0 {
        return None;
    }
    let b = rel0.dot(&dr);
    let c = rel0.norm_squared() - reach_m * reach_m;
    let disc = b * b - a * c;
    if disc >= 0.0 {
        let t = (-b - disc.sqrt()) / a;
        return (from..=1.0).contains(&t).then_some(t);
    }
    // A graze the rounding hid from the roots: the closest approach.
    let t = (-b / a).clamp(from, 1.0);
    ((rel0 + dr * t).norm() < reach_m).then_some(t)
}

/// The first instant of drone `d`'s segment at which its body touches obstacle `k`: the
/// clearance of the segment's part flown so far only shrinks, so bisection finds it.
fn first_obstacle_touch(bodies: &Bodies, field: &ObstacleField, d: usize, k: usize) -> f64 {
    let r = bodies.radius_m;
    let from = &bodies.prev[d];
    if field.point_distance_m(k, from) < r {
        return 0.0;
    }
    let (mut lo, mut hi) = (0.0f64, 1.0f64);
    for _ in 0..64 {
        let mid = 0.5 * (lo + hi);
        if mid <= lo || mid >= hi {
            break;
        }
        if field.segment_within_m(k, from, &bodies.at(d, mid), r) {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    hi
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::Obstacle;

    fn v(x: f64, y: f64, z: f64) -> Vector3<f64> {
        Vector3::new(x, y, z)
    }

    #[test]
    fn head_on_drones_stop_where_their_bodies_touch() {
        // Closing at 4 m/s from 0.3 m: they touch (0.1 m apart) a sixth into the tick.
        let prev = [v(0.0, 0.0, 1.0), v(0.3, 0.0, 1.0)];
        let next = [v(0.2, 0.0, 1.0), v(0.1, 0.0, 1.0)];
        let bodies = Bodies {
            prev: &prev,
            next: &next,
            airborne: &[0, 1],
            status: &[DRONE_FLYING, DRONE_FLYING],
            radius_m: 0.05,
        };
        let field = ObstacleField::new(&[]);
        let crashes = find(&bodies, &field, &[(0, 1, 0.0)], &[]);
        assert_eq!(crashes.len(), 2);
        assert_eq!(crashes[0].hit, Collider::Drone(1));
        assert_eq!(crashes[1].hit, Collider::Drone(0));
        assert!((crashes[0].t - 0.5).abs() < 1e-12, "{crashes:?}");
        let gap = (bodies.at(1, crashes[1].t) - bodies.at(0, crashes[0].t)).norm();
        assert!((gap - 0.1).abs() < 1e-12, "{gap}");
    }

    #[test]
    fn a_drone_stops_at_the_surface_of_the_obstacle_it_flies_into() {
        let field = ObstacleField::new(&[Obstacle::Sphere {
            centre_m: [1.0, 0.0, 1.0],
            radius_m: 0.5,
        }]);
        let prev = [v(0.0, 0.0, 1.0)];
        let next = [v(0.8, 0.0, 1.0)];
        let bodies = Bodies {
            prev: &prev,
            next: &next,
            airborne: &[0],
            status: &[DRONE_FLYING],
            radius_m: 0.05,
        };
        let crashes = find(&bodies, &field, &[], &[(0, 0, 0.0)]);
        assert_eq!(crashes.len(), 1);
        assert_eq!(crashes[0].hit, Collider::Obstacle(0));
        // The surface is at x = 0.5, the body touches it with its centre at x = 0.45.
        let x = bodies.at(0, crashes[0].t).x;
        assert!((x - 0.45).abs() < 1e-9, "{x}");
    }

    #[test]
    fn a_contact_an_earlier_crash_prevented_does_not_count_and_one_it_caused_does() {
        // Drone 0 hits the sphere early; drone 1 would have met drone 0 further along its
        // path (a pair contact on the segments as flown) but reaches instead the place where
        // drone 0 stopped, later in the tick.
        let field = ObstacleField::new(&[Obstacle::Sphere {
            centre_m: [0.3, 0.0, 1.0],
            radius_m: 0.2,
        }]);
        let prev = [v(0.0, 0.0, 1.0), v(0.05, 0.3, 1.0)];
        let next = [v(0.2, 0.0, 1.0), v(0.05, -0.1, 1.0)];
        let bodies = Bodies {
            prev: &prev,
            next: &next,
            airborne: &[0, 1],
            status: &[DRONE_FLYING, DRONE_FLYING],
            radius_m: 0.05,
        };
        let crashes = find(&bodies, &field, &[(0, 1, 0.01)], &[(0, 0, 0.0)]);
        assert_eq!(crashes.len(), 2, "{crashes:?}");
        assert_eq!(crashes[0].hit, Collider::Obstacle(0));
        // Drone 0 stopped at x = 0.05 (the sphere's surface at 0.1, minus the body).
        assert!((bodies.at(0, crashes[0].t).x - 0.05).abs() < 1e-9);
        assert_eq!(crashes[1].hit, Collider::Drone(0));
        let gap = (bodies.at(1, crashes[1].t) - bodies.at(0, crashes[0].t)).norm();
        assert!((gap - 0.1).abs() < 1e-9, "{gap}");
        assert!(crashes[1].t > crashes[0].t);
    }

    #[test]
    fn a_drone_standing_still_is_hit_but_does_not_crash() {
        let prev = [v(0.0, 0.0, 1.0), v(0.15, 0.0, 1.0)];
        let next = [v(0.2, 0.0, 1.0), v(0.15, 0.0, 1.0)];
        let bodies = Bodies {
            prev: &prev,
            next: &next,
            airborne: &[0, 1],
            status: &[DRONE_FLYING, crate::protocol::DRONE_CRASHED],
            radius_m: 0.05,
        };
        let field = ObstacleField::new(&[]);
        let crashes = find(&bodies, &field, &[(0, 1, 0.0)], &[]);
        assert_eq!(crashes.len(), 1);
        assert_eq!(crashes[0].drone, 0);
        assert!((bodies.at(0, crashes[0].t).x - 0.05).abs() < 1e-12);
    }

    #[test]
    fn near_misses_are_no_crash() {
        let prev = [v(0.0, 0.0, 1.0), v(0.0, 0.11, 1.0)];
        let next = [v(0.2, 0.0, 1.0), v(0.2, 0.11, 1.0)];
        let bodies = Bodies {
            prev: &prev,
            next: &next,
            airborne: &[0, 1],
            status: &[DRONE_FLYING, DRONE_FLYING],
            radius_m: 0.05,
        };
        let field = ObstacleField::new(&[]);
        assert!(find(&bodies, &field, &[(0, 1, 0.11)], &[]).is_empty());
    }
}
