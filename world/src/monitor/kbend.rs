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
//! with `r_min`). [`check_next_two_bends`] loops over all pairs: the reference, for tests and
//! offline checks. The world runs [`tighten`] every tick instead: it takes the close pairs of
//! the Section VI check just made and only asks the visibility of second bends, so a tick
//! without second bends costs nothing more (tested to agree with the reference).
use nalgebra::Vector3;

use super::{sees, segment_segment_distance, MonitorScratch};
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

/// The buffers of [`tighten`], kept across ticks.
#[derive(Debug, Clone, Default)]
pub struct TightenScratch {
    /// (drone, S2) of the drones with a second bend, by drone.
    second: Vec<(u32, Vector3<f64>)>,
    out: Vec<KBendViolation>,
}

/// The tightened condition on the close pairs of the Section VI check whose buffers are
/// `vi` (the last [`super::check_with`] / [`super::check_seeing_at`] at `sees_m`):
/// `second_bends` gives (drone, S2) for the drones whose path has a second bend. Returns
/// every close pair violating the tightened condition, ordered by (a, b): the Section VI
/// violations (with the second bends' visibility folded in) and the pairs that hold
/// Section VI but fail to see a second bend. Non-finite second bends are ignored.
pub fn tighten<'s>(
    field: &ObstacleField,
    sees_m: f64,
    vi: &MonitorScratch,
    second_bends: impl IntoIterator<Item = (u32, Vector3<f64>)>,
    scratch: &'s mut TightenScratch,
) -> &'s [KBendViolation] {
    let TightenScratch { second, out } = scratch;
    second.clear();
    second.extend(
        second_bends
            .into_iter()
            .filter(|(_, s)| s.iter().all(|x| x.is_finite())),
    );
    second.sort_unstable_by_key(|(d, _)| *d);
    out.clear();
    let section_vi = &vi.result().violations;
    if second.is_empty() {
        // No second bends: the tightened condition is Section VI (the common, one-bend case
        // costs a copy of the few violations, not a pass over the close pairs).
        out.extend(section_vi.iter().map(|v| KBendViolation {
            a: v.a,
            b: v.b,
            a_sees_b: v.a_sees_b,
            b_sees_a: v.b_sees_a,
            legs_distance_m: v.legs_distance_m,
        }));
        return out;
    }
    let second_of = |drone: u32| {
        second
            .binary_search_by_key(&drone, |(d, _)| *d)
            .ok()
            .map(|k| second[k].1)
    };
    for (a, b) in vi.close_legs() {
        let held = section_vi
            .binary_search_by_key(&(a.drone, b.drone), |v| (v.a, v.b))
            .ok()
            .map(|k| &section_vi[k]);
        let (mut a_sees_b, mut b_sees_a) = held.map_or((true, true), |v| (v.a_sees_b, v.b_sees_a));
        // Only second bends can change the verdict; skip the queries whose answer is moot.
        if a_sees_b {
            if let Some(s2) = second_of(b.drone) {
                a_sees_b = sees(field, &a.from_m, &s2, sees_m);
            }
        }
        if b_sees_a {
            if let Some(s2) = second_of(a.drone) {
                b_sees_a = sees(field, &b.from_m, &s2, sees_m);
            }
        }
        if !(a_sees_b && b_sees_a) {
            out.push(KBendViolation {
                a: a.drone,
                b: b.drone,
                a_sees_b,
                b_sees_a,
                legs_distance_m: held.map_or_else(
                    || segment_segment_distance(&a.from_m, &a.bend_m, &b.from_m, &b.bend_m),
                    |v| v.legs_distance_m,
                ),
            });
        }
    }
    // Each pair once, so this is the (a, b) order whatever the sweep's.
    out.sort_unstable_by_key(|v| (v.a, v.b));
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
    #[test]
    fn the_live_tightening_agrees_with_the_all_pairs_reference() {
        let field = zigzag();
        // A fixed xorshift stream: drones crowded around the walls' ends, half of them with
        // a second bend, so that pairs meet, share bends and fail to see second bends.
        let mut state = 0x9e37_79b9_7f4a_7c15u64;
        let mut uniform = |lo: f64, hi: f64| {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            lo + (hi - lo) * ((state >> 11) as f64 / (1u64 << 53) as f64)
        };
        let mut extra = 0;
        let mut violating = 0;
        for round in 0..40 {
            let legs: Vec<BentLeg> = (0..12u32)
                .map(|drone| {
                    let from = v(uniform(8.0, 20.0), uniform(10.0, 18.0));
                    let s1 = if drone % 4 == 0 {
                        v(14.2, 15.0) // a shared bend
                    } else {
                        v(uniform(12.0, 18.0), uniform(12.0, 17.0))
                    };
                    let s2 = v(uniform(20.0, 30.0), uniform(3.0, 8.0));
                    BentLeg {
                        drone,
                        from_m: from,
                        bends_m: [s1, s2],
                        bends: if drone % 2 == 0 { 2 } else { 1 },
                    }
                })
                .collect();
            let reference = check_next_two_bends(&field, 0.8, &legs);
            let mut vi = MonitorScratch::default();
            let first = legs.iter().map(|l| Leg {
                drone: l.drone,
                from_m: l.from_m,
                bend_m: l.bends_m[0],
            });
            let section_vi = crate::monitor::check_with(&field, 0.8, first, &mut vi).clone();
            let mut scratch = TightenScratch::default();
            let second = legs
                .iter()
                .filter(|l| l.bends == 2)
                .map(|l| (l.drone, l.bends_m[1]));
            let live = tighten(&field, 0.8, &vi, second, &mut scratch);
            let key = |x: &KBendViolation| (x.a, x.b, x.a_sees_b, x.b_sees_a);
            assert_eq!(
                live.iter().map(key).collect::<Vec<_>>(),
                reference.iter().map(key).collect::<Vec<_>>(),
                "round {round}"
            );
            for (l, r) in live.iter().zip(&reference) {
                assert!((l.legs_distance_m - r.legs_distance_m).abs() < 1e-9);
            }
            violating += live.len();
            extra += live.len() - section_vi.violations.len();
            // Without second bends the live check is Section VI (its shortcut).
            let one: Vec<BentLeg> = legs.iter().map(|l| BentLeg { bends: 1, ..*l }).collect();
            let reference = check_next_two_bends(&field, 0.8, &one);
            let live = tighten(&field, 0.8, &vi, std::iter::empty(), &mut scratch);
            assert_eq!(
                live.iter().map(key).collect::<Vec<_>>(),
                reference.iter().map(key).collect::<Vec<_>>(),
                "round {round}, one bend each"
            );
        }
        // The stream exercises both kinds: Section VI violations and second-bend-only ones.
        assert!(violating > extra && extra > 0, "{violating} {extra}");
    }
}
