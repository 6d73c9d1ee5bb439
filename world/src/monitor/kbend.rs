//! The tightened Section VI condition for k-bend paths (the paper's Section IX hint). Pure.
//!
//! Section VI (the parent module) asks, for two drones whose first legs meet, that `D_i`
//! sees `S_j` and `D_j` sees `S_i`: each can reach the point the other flies to. With k-bend
//! paths a drone turns its first bend and flies on to its second, so within the paper's
//! argument the neighbour also has to see *that* point: the tightened condition is that
//! `D_i` sees the next two bends `S1_j` and `S2_j` of `j` (only `S1_j` when `j` has one
//! bend left) and symmetrically. With one bend everywhere it is Section VI exactly
//! ([`check_next_two_bends`] agrees with [`super::check`], tested).
//!
//! "Meet" and "sees" are the parent module's (first legs within `r_min`; [`super::sees`]
//! with `r_min`). The pair loop is all pairs (no sweep): it is meant for the few drones of a
//! k-bend scenario and for offline checks of recordings, not for the per-tick hot path.
use nalgebra::Vector3;

use super::{sees, segment_segment_distance};
use crate::geometry::ObstacleField;

/// A flying drone's position and its next one or two bends.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BentLeg {
    /// Drone id.
    pub drone: u32,
    /// D: position at the start of the tick, metres.
    pub from_m: Vector3<f64>,
    /// S1 (the reported bend) and S2 (the bend after it; ignored when `bends == 1`).
    pub bends_m: [Vector3<f64>; 2],
    /// 1 or 2: how many of `bends_m` are meaningful.
    pub bends: u8,
}

impl BentLeg {
    fn next(&self) -> &[Vector3<f64>] {
        &self.bends_m[..usize::from(self.bends.clamp(1, 2))]
    }

    fn finite(&self) -> bool {
        self.from_m
            .iter()
            .chain(self.next().iter().flat_map(|b| b.iter()))
            .all(|x| x.is_finite())
    }
}

/// A close pair that violates the tightened condition.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct KBendViolation {
    /// Lower id.
    pub a: u32,
    /// Higher id.
    pub b: u32,
    /// `D_a` sees every one of `b`'s next bends.
    pub a_sees_b: bool,
    /// `D_b` sees every one of `a`'s next bends.
    pub b_sees_a: bool,
    /// Distance between the two first legs, metres (< `r_min`).
    pub legs_distance_m: f64,
}

/// Every close pair of `legs` that violates the tightened condition, ordered by (a, b).
/// Legs with non-finite points are skipped.
pub fn check_next_two_bends(
    field: &ObstacleField,
    r_min_m: f64,
    legs: &[BentLeg],
) -> Vec<KBendViolation> {
    let mut legs: Vec<BentLeg> = legs.iter().copied().filter(BentLeg::finite).collect();
    legs.sort_by_key(|l| l.drone);
    let sees_all = |from: &Vector3<f64>, other: &BentLeg| {
        other.next().iter().all(|s| sees(field, from, s, r_min_m))
    };
    let mut out = Vec::new();
    for (i, a) in legs.iter().enumerate() {
        for b in &legs[i + 1..] {
            let d = segment_segment_distance(&a.from_m, &a.bends_m[0], &b.from_m, &b.bends_m[0]);
            if d >= r_min_m {
                continue;
            }
            let (a_sees_b, b_sees_a) = (sees_all(&a.from_m, b), sees_all(&b.from_m, a));
            if !(a_sees_b && b_sees_a) {
                out.push(KBendViolation {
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::monitor::{check, Leg};
    use crate::scenario::Obstacle;

    fn v(x: f64, y: f64) -> Vector3<f64> {
        Vector3::new(x, y, 3.0)
    }

    /// The zigzag's two walls (through the whole height).
    fn zigzag() -> ObstacleField {
        let wall = |x: f64, y: f64| Obstacle::Box {
            centre_m: [x, y, 3.0],
            half_extents_m: [0.25, 7.0, 4.0],
        };
        ObstacleField::new(&[wall(14.0, 7.0), wall(26.0, 13.0)])
    }

    #[test]
    fn with_one_bend_each_it_is_section_vi() {
        let field = zigzag();
        // Pairs around wall A: some see each other's bend, some do not.
        let cases = [
            (v(10.0, 15.0), v(14.0, 16.0), v(12.0, 17.0), v(14.5, 15.5)),
            (v(10.0, 10.0), v(14.0, 15.5), v(18.0, 16.0), v(14.0, 15.2)),
            (v(20.0, 10.0), v(14.0, 16.0), v(12.0, 12.0), v(14.0, 16.2)),
            (v(13.0, 5.0), v(14.0, 15.0), v(15.0, 5.0), v(14.0, 15.2)),
        ];
        let mut violating = 0;
        for (k, (da, sa, db, sb)) in cases.into_iter().enumerate() {
            let one = |drone, d, s| BentLeg {
                drone,
                from_m: d,
                bends_m: [s, Vector3::zeros()],
                bends: 1,
            };
            let tight = check_next_two_bends(&field, 0.5, &[one(0, da, sa), one(1, db, sb)]);
            let vi = check(
                &field,
                0.5,
                &[
                    Leg {
                        drone: 0,
                        from_m: da,
                        bend_m: sa,
                    },
                    Leg {
                        drone: 1,
                        from_m: db,
                        bend_m: sb,
                    },
                ],
            );
            let vi: Vec<(u32, u32, bool, bool)> = vi
                .violations
                .iter()
                .map(|x| (x.a, x.b, x.a_sees_b, x.b_sees_a))
                .collect();
            let tight: Vec<(u32, u32, bool, bool)> = tight
                .iter()
                .map(|x| (x.a, x.b, x.a_sees_b, x.b_sees_a))
                .collect();
            assert_eq!(tight, vi, "case {k}");
            violating += vi.len();
        }
        assert!(violating > 0, "the cases include a Section VI violation");
    }

    #[test]
    fn a_second_bend_behind_the_wall_is_a_tightened_violation_only() {
        let field = zigzag();
        // Both drones fly toward the same point above wall A's end; drone 1 has its second
        // bend under wall B's end, which drone 0 (left of wall A) cannot see; drone 0 is on
        // a one-bend path to a point drone 1 sees.
        let s1 = v(14.2, 15.0);
        let a = BentLeg {
            drone: 0,
            from_m: v(11.0, 15.0),
            bends_m: [s1, Vector3::zeros()],
            bends: 1,
        };
        let b = BentLeg {
            drone: 1,
            from_m: v(12.0, 15.3),
            bends_m: [s1, v(25.8, 5.0)],
            bends: 2,
        };
        let vi = check(
            &field,
            0.5,
            &[
                Leg {
                    drone: 0,
                    from_m: a.from_m,
                    bend_m: s1,
                },
                Leg {
                    drone: 1,
                    from_m: b.from_m,
                    bend_m: s1,
                },
            ],
        );
        assert_eq!(vi.close_pairs, 1);
        assert!(vi.violations.is_empty(), "{vi:?}");
        let tight = check_next_two_bends(&field, 0.5, &[a, b]);
        assert_eq!(tight.len(), 1, "{tight:?}");
        assert_eq!((tight[0].a, tight[0].b), (0, 1));
        assert!(
            !tight[0].a_sees_b,
            "drone 0 cannot see S2 of drone 1 behind wall A"
        );
        assert!(tight[0].b_sees_a);
    }
}
