//! Obstacle geometry against closed forms (to 1e-9) and against dense sampling.
use nalgebra::Vector3;
use proptest::prelude::*;
use swarm_world::geometry::ObstacleField;
use swarm_world::scenario::{Arena, Obstacle};

const TOL: f64 = 1e-9;

fn v(x: f64, y: f64, z: f64) -> Vector3<f64> {
    Vector3::new(x, y, z)
}

fn sphere(c: [f64; 3], r: f64) -> Obstacle {
    Obstacle::Sphere {
        centre_m: c,
        radius_m: r,
    }
}

fn boxed(c: [f64; 3], h: [f64; 3]) -> Obstacle {
    Obstacle::Box {
        centre_m: c,
        half_extents_m: h,
    }
}

fn cylinder(base: [f64; 3], r: f64, h: f64) -> Obstacle {
    Obstacle::Cylinder {
        base_m: base,
        radius_m: r,
        height_m: h,
    }
}

/// Segment–sphere clearance, closed form (algorithms.md §3.4).
fn seg_sphere(a: Vector3<f64>, b: Vector3<f64>, c: Vector3<f64>, r: f64) -> f64 {
    let d = b - a;
    let t = ((c - a).dot(&d) / d.norm_squared()).clamp(0.0, 1.0);
    ((a + d * t - c).norm() - r).max(0.0)
}

#[test]
fn empty_field_answers_none() {
    let f = ObstacleField::new(&[]);
    assert!(f.is_empty());
    assert_eq!(f.len(), 0);
    assert!(f.nearest(&v(0.0, 0.0, 0.0)).is_none());
    assert!(f
        .segment_clearance(&v(0.0, 0.0, 0.0), &v(1.0, 0.0, 0.0))
        .is_none());
    assert!(f.segment_is_clear(&v(0.0, 0.0, 0.0), &v(1.0, 0.0, 0.0), 10.0));
}

#[test]
fn segment_sphere_closed_form() {
    let c = v(3.0, 1.0, 2.0);
    let f = ObstacleField::new(&[sphere([3.0, 1.0, 2.0], 0.75)]);
    let cases = [
        (v(0.0, 0.0, 0.0), v(6.0, 0.0, 0.0)),
        (v(0.0, 3.0, 2.0), v(6.0, 3.0, 2.0)),
        (v(-4.0, -4.0, -4.0), v(-1.0, -2.0, -3.0)),
        (v(3.0, 1.0, 5.0), v(3.0, 1.0, 9.0)),
        (v(0.0, 2.0, 2.0), v(6.0, 2.0, 2.5)),
    ];
    for (a, b) in cases {
        let got = f.segment_clearance(&a, &b).unwrap();
        let want = seg_sphere(a, b, c, 0.75);
        assert!(
            (got.distance_m - want).abs() < TOL,
            "{a:?}->{b:?}: {got:?} vs {want}"
        );
        assert!(((got.point_on_obstacle_m - c).norm() - 0.75).abs() < TOL);
        assert!(((got.point_on_segment_m - got.point_on_obstacle_m).norm() - want).abs() < TOL);
    }
}

#[test]
fn segment_through_sphere_reports_first_contact() {
    let f = ObstacleField::new(&[sphere([5.0, 0.0, 0.0], 1.0)]);
    let got = f
        .segment_clearance(&v(0.0, 0.0, 0.0), &v(10.0, 0.0, 0.0))
        .unwrap();
    assert_eq!(got.distance_m, 0.0);
    assert!((got.point_on_segment_m - v(4.0, 0.0, 0.0)).norm() < TOL);
    assert!(!f.segment_is_clear(&v(0.0, 0.0, 0.0), &v(10.0, 0.0, 0.0), 0.0 + 1e-12));
}

#[test]
fn point_box_closed_form() {
    let f = ObstacleField::new(&[boxed([1.0, 2.0, 3.0], [0.5, 1.0, 1.5])]);
    let cases = [
        (v(1.0, 2.0, 3.0), 0.0),                   // centre
        (v(1.4, 2.9, 4.4), 0.0),                   // inside
        (v(3.0, 2.0, 3.0), 1.5),                   // face
        (v(3.5, 5.0, 3.0), (4.0f64 + 4.0).sqrt()), // edge
        (v(-1.5, -1.0, -0.5), 12.0f64.sqrt()),     // corner
    ];
    for (p, want) in cases {
        let got = f.point_distance_m(0, &p);
        assert!((got - want).abs() < TOL, "{p:?}: {got} vs {want}");
    }
}

#[test]
fn cylinder_point_side_and_top() {
    // Base at z = 1, height 4: top at z = 5; radius 0.5.
    let f = ObstacleField::new(&[cylinder([10.0, -2.0, 1.0], 0.5, 4.0)]);
    let side = f.point_distance_m(0, &v(13.0, 2.0, 3.0));
    assert!((side - (5.0 - 0.5)).abs() < TOL, "{side}");
    let over = f.point_distance_m(0, &v(10.2, -2.1, 7.5));
    assert!((over - 2.5).abs() < TOL, "{over}");
    let rim = f.point_distance_m(0, &v(10.0 + 3.5, -2.0, 9.0));
    assert!((rim - (9.0f64 + 16.0).sqrt()).abs() < TOL, "{rim}");
    assert_eq!(f.point_distance_m(0, &v(10.1, -2.0, 4.9)), 0.0);
    // Below the base (under the ground, but the shape is a closed cylinder).
    let under = f.point_distance_m(0, &v(10.0, -2.0, 0.25));
    assert!((under - 0.75).abs() < TOL, "{under}");
    let (min, max) = f.aabb_m(0).unwrap();
    assert_eq!(min, v(9.5, -2.5, 1.0));
    assert_eq!(max, v(10.5, -1.5, 5.0));
}

#[test]
fn cylinder_segment_side_and_over_the_top() {
    let f = ObstacleField::new(&[cylinder([0.0, 0.0, 0.0], 1.0, 6.0)]);
    // Horizontal pass at mid height, 2.3 m off the axis: 1.3 m clearance.
    let s = f
        .segment_clearance(&v(-10.0, 2.3, 3.0), &v(10.0, 2.3, 3.0))
        .unwrap();
    assert!((s.distance_m - 1.3).abs() < TOL, "{s:?}");
    assert!((s.point_on_obstacle_m - v(0.0, 1.0, 3.0)).norm() < 1e-6);
    // A diagonal pass in the xy plane: distance of the line to the axis minus r.
    let (a, b) = (v(-5.0, -4.0, 2.0), v(5.0, -1.0, 2.0));
    let d = b - a;
    let line_axis = (a.x * d.y - a.y * d.x).abs() / (d.x * d.x + d.y * d.y).sqrt();
    let s = f.segment_clearance(&a, &b).unwrap();
    assert!((s.distance_m - (line_axis - 1.0)).abs() < TOL, "{s:?}");
    // Over the top: 0.8 m above the cap, crossing the axis.
    let s = f
        .segment_clearance(&v(-10.0, 0.3, 6.8), &v(10.0, 0.3, 6.8))
        .unwrap();
    assert!((s.distance_m - 0.8).abs() < TOL, "{s:?}");
    // Climbing over the top: nearest to the rim.
    let s = f
        .segment_clearance(&v(-3.0, 0.0, 9.0), &v(-3.0, 0.0, 12.0))
        .unwrap();
    assert!((s.distance_m - (4.0f64 + 9.0).sqrt()).abs() < TOL, "{s:?}");
    assert!(f.segment_is_clear(&v(-10.0, 0.3, 6.8), &v(10.0, 0.3, 6.8), 0.79));
    assert!(!f.segment_is_clear(&v(-10.0, 0.3, 6.8), &v(10.0, 0.3, 6.8), 0.81));
}

#[test]
fn segment_box_parallel_to_face() {
    let f = ObstacleField::new(&[boxed([0.0, 0.0, 2.0], [1.0, 2.0, 2.0])]);
    let s = f
        .segment_clearance(&v(-5.0, 2.7, 1.0), &v(5.0, 2.7, 3.0))
        .unwrap();
    assert!((s.distance_m - 0.7).abs() < TOL, "{s:?}");
}

#[test]
fn nearest_picks_closest_and_lower_index_on_ties() {
    let f = ObstacleField::new(&[
        sphere([5.0, 0.0, 0.0], 1.0),
        sphere([-5.0, 0.0, 0.0], 1.0),
        cylinder([0.0, 8.0, 0.0], 0.5, 2.0),
    ]);
    assert_eq!(f.nearest(&v(0.0, 0.0, 0.0)), Some((0, 4.0)));
    let (k, d) = f.nearest(&v(0.0, 6.0, 1.0)).unwrap();
    assert_eq!(k, 2);
    assert!((d - 1.5).abs() < TOL);
    assert_eq!(f.obstacles()[2].kind_name(), "cylinder");
}

#[test]
fn bad_input_never_panics() {
    let f = ObstacleField::new(&[
        cylinder([0.0, 0.0, 0.0], -1.0, f64::NAN),
        sphere([f64::NAN, 0.0, 0.0], 1.0),
        boxed([0.0; 3], [f64::INFINITY, -1.0, 0.0]),
    ]);
    let nan = v(f64::NAN, 0.0, 0.0);
    assert!(f.point_distance_m(0, &nan).is_nan());
    assert!(f.nearest(&nan).is_none());
    assert!(f.segment_clearance(&nan, &v(1.0, 1.0, 1.0)).is_none());
    assert!(!f.segment_is_clear(&nan, &v(1.0, 1.0, 1.0), 0.1));
    assert_eq!(f.point_distance_m(99, &v(0.0, 0.0, 0.0)), f64::INFINITY);
    let _ = f.segment_clearance(&v(1.0, 1.0, 1.0), &v(1.0, 1.0, 1.0));
}

#[test]
fn arena_margins() {
    let a = Arena {
        min_m: [0.0, 0.0, 0.0],
        max_m: [10.0, 20.0, 5.0],
    };
    assert!((a.clearance_m(&v(5.0, 5.0, 1.0)) - 1.0).abs() < TOL);
    assert!(a.contains_with_margin(&v(5.0, 5.0, 1.0), 0.5));
    assert!(!a.contains_with_margin(&v(5.0, 5.0, 4.8), 0.5)); // ceiling
    assert!(!a.contains_with_margin(&v(5.0, 5.0, 0.2), 0.5)); // ground
    assert!(a.clearance_m(&v(-1.0, 5.0, 1.0)) < 0.0);
    assert!(!a.contains_with_margin(&v(f64::NAN, 5.0, 1.0), 0.0));
    assert!(a.segment_inside_with_margin(&v(1.0, 1.0, 1.0), &v(9.0, 19.0, 4.0), 1.0));
}

fn obstacle_strategy() -> impl Strategy<Value = Obstacle> {
    let p = || -10.0..10.0f64;
    let s = || 0.1..3.0f64;
    prop_oneof![
        (p(), p(), p(), s()).prop_map(|(x, y, z, r)| sphere([x, y, z], r)),
        (p(), p(), p(), s(), s(), s()).prop_map(|(x, y, z, a, b, c)| boxed([x, y, z], [a, b, c])),
        (p(), p(), p(), s(), s()).prop_map(|(x, y, z, r, h)| cylinder([x, y, z], r, 2.0 * h)),
    ]
}

proptest! {
    /// The pruned search (nearest bound first) returns exactly the (distance, index) minimum
    /// of every obstacle's own segment clearance: the obstacle and the bits of the distance.
    #[test]
    fn segment_clearance_is_the_lexicographic_minimum_over_obstacles(
        obs in prop::collection::vec(obstacle_strategy(), 1..12),
        a in prop::array::uniform3(-12.0..12.0f64),
        step in prop::array::uniform3(-1.0..1.0f64),
    ) {
        let f = ObstacleField::new(&obs);
        let a = Vector3::from(a);
        let b = a + Vector3::from(step);
        let got = f.segment_clearance(&a, &b).unwrap();
        let (k, d) = (0..f.len())
            .map(|k| (k, f.segment_clearance_to(k, &a, &b).unwrap().distance_m))
            .min_by(|x, y| x.1.total_cmp(&y.1).then(x.0.cmp(&y.0)))
            .unwrap();
        prop_assert_eq!(got.obstacle, k);
        prop_assert_eq!(got.distance_m.to_bits(), d.to_bits());
    }

    /// The cheap bound the world orders its obstacle check by never exceeds the exact
    /// clearance (the check skips a drone on it).
    #[test]
    fn the_segment_lower_bound_is_below_the_clearance(
        obs in prop::collection::vec(obstacle_strategy(), 0..12),
        a in prop::array::uniform3(-12.0..12.0f64),
        step in prop::array::uniform3(-1.0..1.0f64),
    ) {
        let f = ObstacleField::new(&obs);
        let a = Vector3::from(a);
        let b = a + Vector3::from(step);
        let bound = f.segment_lower_bound_m(&a, &b);
        match f.segment_clearance(&a, &b) {
            Some(c) => prop_assert!(bound <= c.distance_m, "{} > {}", bound, c.distance_m),
            None => prop_assert_eq!(bound, f64::INFINITY),
        }
    }

    /// Each obstacle's bound is below its segment distance, and the early-stopping test of
    /// "closer than r" answers as the full distance does (the crash bisection relies on it).
    #[test]
    fn per_obstacle_bound_and_reach_test_agree_with_the_distance(
        obs in prop::collection::vec(obstacle_strategy(), 1..8),
        a in prop::array::uniform3(-12.0..12.0f64),
        step in prop::array::uniform3(-3.0..3.0f64),
        reach in 0.0..3.0f64,
    ) {
        let f = ObstacleField::new(&obs);
        let a = Vector3::from(a);
        let b = a + Vector3::from(step);
        for k in 0..f.len() {
            let d = f.segment_distance_m(k, &a, &b);
            prop_assert!(f.segment_lower_bound_to_m(k, &a, &b) <= d);
            prop_assert_eq!(f.segment_within_m(k, &a, &b, reach), d < reach);
            prop_assert_eq!(f.segment_within_m(k, &a, &b, d), false);
        }
        prop_assert!(!f.segment_within_m(f.len(), &a, &b, 1e9));
        prop_assert_eq!(f.segment_lower_bound_to_m(f.len(), &a, &b), f64::INFINITY);
    }

    /// Below a bound, the clearance is the unbounded one when that is closer, else None.
    #[test]
    fn segment_clearance_below_is_the_clearance_when_closer(
        obs in prop::collection::vec(obstacle_strategy(), 1..12),
        a in prop::array::uniform3(-12.0..12.0f64),
        step in prop::array::uniform3(-1.0..1.0f64),
        upper in 0.0..6.0f64,
    ) {
        let f = ObstacleField::new(&obs);
        let a = Vector3::from(a);
        let b = a + Vector3::from(step);
        let full = f.segment_clearance(&a, &b).unwrap();
        match f.segment_clearance_below(&a, &b, upper) {
            Some(c) => {
                prop_assert!(full.distance_m < upper);
                prop_assert_eq!(c.obstacle, full.obstacle);
                prop_assert_eq!(c.distance_m.to_bits(), full.distance_m.to_bits());
                prop_assert_eq!(c.point_on_segment_m, full.point_on_segment_m);
                prop_assert_eq!(c.point_on_obstacle_m, full.point_on_obstacle_m);
            }
            None => prop_assert!(full.distance_m >= upper, "{} < {upper}", full.distance_m),
        }
        prop_assert!(f.segment_clearance_below(&a, &b, f64::INFINITY).is_some());
    }

    /// The segment minimum is never above any sampled point's distance, matches the dense
    /// minimum closely, and agrees with `segment_is_clear`.
    #[test]
    fn segment_clearance_matches_dense_sampling(
        obs in prop::collection::vec(obstacle_strategy(), 1..5),
        a in prop::array::uniform3(-12.0..12.0f64),
        b in prop::array::uniform3(-12.0..12.0f64),
    ) {
        let f = ObstacleField::new(&obs);
        let (a, b) = (Vector3::from(a), Vector3::from(b));
        let got = f.segment_clearance(&a, &b).unwrap();
        let mut dense = f64::INFINITY;
        for i in 0..=2000 {
            let p = a + (b - a) * (i as f64 / 2000.0);
            for k in 0..f.len() {
                dense = dense.min(f.point_distance_m(k, &p));
            }
        }
        prop_assert!(got.distance_m <= dense + 1e-12);
        prop_assert!(got.distance_m >= dense - (b - a).norm() / 2000.0 - 1e-12);
        let d = got.distance_m;
        prop_assert!(f.segment_is_clear(&a, &b, d));
        prop_assert!(!f.segment_is_clear(&a, &b, d + 1e-6));
        let on_seg = f.point_distance_m(got.obstacle, &got.point_on_segment_m);
        prop_assert!((on_seg - d).abs() < 1e-9);
    }
}
