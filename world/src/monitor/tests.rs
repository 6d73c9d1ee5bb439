//! The monitor's cases and its equivalence with the all-pairs definition.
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
    let finite =
        |l: &&Leg| l.from_m.iter().all(|x| x.is_finite()) && l.bend_m.iter().all(|x| x.is_finite());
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
