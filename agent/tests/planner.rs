//! The one-bend planner: exact optima (sphere, vertical cylinder), closed-loop safety of every
//! returned plan (property test), a no-path case, determinism and the warm path.
use crate::common;

use std::sync::Arc;

use nalgebra::{Vector2, Vector3};
use proptest::prelude::*;
use swarm_agent::planner::{PlanStatus, Planner, PlannerConfig};
use swarm_world::geometry::ObstacleField;
use swarm_world::scenario::{Arena, Dynamics, Obstacle};

use common::planner_maps::{big_arena, mixed_forest as forest};

fn config(arena: Arena, dynamics: Dynamics, margin: f64) -> PlannerConfig {
    PlannerConfig {
        r_min_m: 0.5,
        tracking_margin_m: margin,
        samples: 64,
        warm_samples: 4,
        max_sqp_iterations: 60,
        speed_mps: 2.0,
        dt_s: 0.1,
        dynamics,
        seed: 42,
        drone: 3,
        arena,
        max_bends: 1,
    }
}

/// Shortest one-bend path around a disc (centre c, radius rho) in 2-D: the intersection of
/// same-side tangent lines from d and g (algorithms.md §3.2).
fn tangent_bend(
    d: Vector2<f64>,
    g: Vector2<f64>,
    c: Vector2<f64>,
    rho: f64,
) -> (Vector2<f64>, f64) {
    let rot = |v: Vector2<f64>, a: f64| {
        Vector2::new(v.x * a.cos() - v.y * a.sin(), v.x * a.sin() + v.y * a.cos())
    };
    let tangents = |p: Vector2<f64>| {
        let to = c - p;
        let a = (rho / to.norm()).asin();
        [rot(to.normalize(), a), rot(to.normalize(), -a)]
    };
    let seg_dist = |a: Vector2<f64>, b: Vector2<f64>| {
        let ab = b - a;
        let t = ((c - a).dot(&ab) / ab.norm_squared()).clamp(0.0, 1.0);
        (a + ab * t - c).norm()
    };
    let mut best = (Vector2::zeros(), f64::INFINITY);
    for u in tangents(d) {
        for w in tangents(g) {
            // d + s u = g + t w
            let m = nalgebra::Matrix2::new(u.x, -w.x, u.y, -w.y);
            let Some(inv) = m.try_inverse() else { continue };
            let st = inv * (g - d);
            if st.x <= 0.0 || st.y <= 0.0 {
                continue;
            }
            let s = d + u * st.x;
            if seg_dist(d, s) < rho - 1e-9 || seg_dist(s, g) < rho - 1e-9 {
                continue;
            }
            let l = (s - d).norm() + (g - s).norm();
            if l < best.1 {
                best = (s, l);
            }
        }
    }
    best
}

#[test]
fn single_sphere_optimum_is_exact() {
    let mut worst = 0.0f64;
    for (k, (cy, cz, r)) in [
        (0.5, 10.0, 3.0),
        (-1.2, 12.0, 2.0),
        (0.1, 9.0, 4.0),
        (2.0, 10.5, 2.5),
    ]
    .into_iter()
    .enumerate()
    {
        let d = Vector3::new(-10.0, 0.0, 10.0);
        let g = Vector3::new(12.0, 0.3, 10.0 + 0.2 * k as f64);
        let c = Vector3::new(1.0, cy, cz);
        let field = Arc::new(ObstacleField::new(&[Obstacle::Sphere {
            centre_m: c.into(),
            radius_m: r,
        }]));
        let cfg = config(big_arena(), Dynamics::Ideal, 0.25);
        let rho = r + 0.75;
        // Work in the plane (D, G, C): basis e1 = unit(G − D), e2 ⟂ in-plane.
        let e1 = (g - d).normalize();
        let e2 = ((c - d) - e1 * (c - d).dot(&e1)).normalize();
        let to2 = |p: Vector3<f64>| Vector2::new((p - d).dot(&e1), (p - d).dot(&e2));
        let (s2, l_exact) = tangent_bend(to2(d), to2(g), to2(c), rho);
        let mut planner = Planner::new(cfg, field);
        let plan = planner.plan(0, &d, &Vector3::zeros(), &g);
        assert_eq!(plan.status, PlanStatus::Bend, "case {k}");
        let rel = (plan.length_m - l_exact) / l_exact;
        worst = worst.max(rel.abs());
        assert!(
            rel >= -1e-9,
            "case {k}: shorter than the exact optimum ({rel:e}): infeasible?"
        );
        assert!(
            rel <= 1e-6,
            "case {k}: relative excess {rel:e} (L {} vs {l_exact})",
            plan.length_m
        );
        let s_exact = d + e1 * s2.x + e2 * s2.y;
        assert!(
            (plan.bend_m - s_exact).norm() <= 1e-3 * l_exact,
            "case {k}: bend {:?} vs {s_exact:?}",
            plan.bend_m
        );
    }
    eprintln!("single sphere: worst relative excess {worst:e}");
}

#[test]
fn vertical_cylinder_optimum_is_exact() {
    let mut worst = 0.0f64;
    for (k, (cx, cy, r)) in [(0.0, 0.4, 2.0), (3.0, -0.7, 3.0), (-2.0, 1.5, 1.5)]
        .into_iter()
        .enumerate()
    {
        let d = Vector3::new(-15.0, 0.0, 5.0);
        let g = Vector3::new(15.0, 0.0, 5.0);
        let field = Arc::new(ObstacleField::new(&[Obstacle::Cylinder {
            base_m: [cx, cy, 0.0],
            radius_m: r,
            height_m: 30.0,
        }]));
        let cfg = config(big_arena(), Dynamics::Ideal, 0.0);
        let rho = r + 0.5;
        let (s2, l_exact) = tangent_bend(
            Vector2::new(d.x, d.y),
            Vector2::new(g.x, g.y),
            Vector2::new(cx, cy),
            rho,
        );
        let mut planner = Planner::new(cfg, field);
        let plan = planner.plan(7, &d, &Vector3::zeros(), &g);
        assert_eq!(plan.status, PlanStatus::Bend);
        let rel = (plan.length_m - l_exact) / l_exact;
        worst = worst.max(rel.abs());
        assert!(
            (-1e-9..=1e-6).contains(&rel),
            "case {k}: relative excess {rel:e}"
        );
        assert!(
            (plan.bend_m.xy() - s2).norm() <= 1e-3 * l_exact
                && (plan.bend_m.z - 5.0).abs() <= 1e-3 * l_exact
        );
    }
    eprintln!("vertical cylinder: worst relative excess {worst:e}");
}

#[test]
fn wall_without_gap_is_no_path() {
    let arena = Arena {
        min_m: [0.0, -10.0, 0.0],
        max_m: [40.0, 10.0, 10.0],
    };
    let field = Arc::new(ObstacleField::new(&[Obstacle::Box {
        centre_m: [20.0, 0.0, 5.0],
        half_extents_m: [0.5, 10.0, 5.0],
    }]));
    let mut planner = Planner::new(config(arena, Dynamics::Ideal, 0.0), field);
    let d = Vector3::new(5.0, 0.0, 5.0);
    let plan = planner.plan(0, &d, &Vector3::zeros(), &Vector3::new(35.0, 0.0, 5.0));
    assert_eq!(plan.status, PlanStatus::NoPath);
    assert_eq!(plan.bend_m, d, "no path: hover at the start");
    assert!(plan.work.samples > 0);
}

#[test]
fn goal_in_sight_is_straight() {
    let field = Arc::new(ObstacleField::new(&[Obstacle::Sphere {
        centre_m: [0.0, 10.0, 10.0],
        radius_m: 2.0,
    }]));
    let mut planner = Planner::new(config(big_arena(), Dynamics::Ideal, 0.0), field);
    let g = Vector3::new(10.0, 0.0, 10.0);
    let plan = planner.plan(0, &Vector3::new(-10.0, 0.0, 10.0), &Vector3::zeros(), &g);
    assert_eq!(plan.status, PlanStatus::Straight);
    assert_eq!(plan.bend_m, g);
    assert!((plan.length_m - 20.0).abs() < 1e-12);
}

#[test]
fn same_seed_same_plan_and_warm_is_stable() {
    let field = Arc::new(ObstacleField::new(&forest(5, 40)));
    let d = Vector3::new(-40.0, -35.0, 8.0);
    let g = Vector3::new(40.0, 35.0, 8.0);
    let cfg = config(big_arena(), Dynamics::Ideal, 0.25);
    let mut a = Planner::new(cfg.clone(), Arc::clone(&field));
    let mut b = Planner::new(cfg.clone(), Arc::clone(&field));
    let pa = a.plan(11, &d, &Vector3::zeros(), &g);
    let pb = b.plan(11, &d, &Vector3::zeros(), &g);
    assert_eq!(pa, pb, "same inputs, same plan");
    assert_ne!(pa.status, PlanStatus::NoPath);
    // A different seed samples differently (work differs) but finds the same optimum here.
    let mut c = Planner::new(PlannerConfig { seed: 43, ..cfg }, Arc::clone(&field));
    let pc = c.plan(11, &d, &Vector3::zeros(), &g);
    assert_ne!(pc.status, PlanStatus::NoPath);
    // Warm: one step along the first leg keeps the bend and skips the cold search.
    if pa.status == PlanStatus::Bend {
        let step = d + (pa.bend_m - d).normalize() * 0.2;
        let warm = a.plan(12, &step, &Vector3::zeros(), &g);
        assert!(
            !warm.work.cold,
            "warm call ran a cold search: {:?}",
            warm.work
        );
        assert!(warm.length_m <= pa.length_m + 1e-9);
        assert!(
            warm.work.clearance_queries < pa.work.clearance_queries / 4,
            "{:?} vs {:?}",
            warm.work,
            pa.work
        );
    }
}

/// A planned flight: from `start` at `v0` over `bend` to `goal`.
struct Flight {
    start: Vector3<f64>,
    v0: Vector3<f64>,
    bend: Vector3<f64>,
    goal: Vector3<f64>,
}

/// Exact check of a predicted trajectory: every step segment against every obstacle, every
/// point against the arena.
fn check_closed_loop(
    planner: &Planner,
    field: &ObstacleField,
    arena: &Arena,
    flight: &Flight,
    need: f64,
) -> Result<(), String> {
    let pred = planner.predict(&flight.start, &flight.v0, &flight.bend, &flight.goal);
    for w in pred.points.windows(2) {
        if let Some(sc) = field.segment_clearance(&w[0], &w[1]) {
            if sc.distance_m < need - 1e-7 {
                return Err(format!(
                    "step {:?}→{:?} clearance {} < {need}",
                    w[0], w[1], sc.distance_m
                ));
            }
        }
        if arena.clearance_m(&w[1]) < 0.5 - 1e-7 {
            return Err(format!("outside the arena at {:?}", w[1]));
        }
    }
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 24, ..ProptestConfig::default() })]

    /// Every returned plan clears every obstacle by r_min + margin on its predicted closed
    /// loop (checked step by step with exact segment queries), for ideal and lagged drones.
    #[test]
    fn every_plan_clears_every_obstacle_in_closed_loop(
        seed in 0u64..1000, n in 5usize..40, lag in any::<bool>(),
        dx in -40.0f64..-20.0, dy in -40.0f64..40.0, gx in 20.0f64..40.0, gy in -40.0f64..40.0,
        vx in -2.0f64..2.0, vy in -2.0f64..2.0,
    ) {
        let obstacles = forest(seed, n);
        let field = Arc::new(ObstacleField::new(&obstacles));
        let d = Vector3::new(dx, dy, 6.0);
        let g = Vector3::new(gx, gy, 6.0);
        let clear = |p: &Vector3<f64>| field.nearest(p).map_or(f64::INFINITY, |x| x.1);
        prop_assume!(clear(&d) > 1.0 && clear(&g) > 1.0);
        let dynamics = if lag {
            Dynamics::FirstOrderLag { time_constant_s: 0.5, accel_limit_mps2: Some(4.0) }
        } else {
            Dynamics::Ideal
        };
        let v0 = if lag { Vector3::new(vx, vy, 0.0) } else { Vector3::zeros() };
        let arena = big_arena();
        let mut planner = Planner::new(config(arena.clone(), dynamics, 0.2), Arc::clone(&field));
        let plan = planner.plan(seed, &d, &v0, &g);
        if plan.status != PlanStatus::NoPath {
            prop_assert!(plan.predicted_clearance_m >= 0.7 - 1e-9);
            let flight = Flight { start: d, v0, bend: plan.bend_m, goal: g };
            let r = check_closed_loop(&planner, &field, &arena, &flight, 0.7);
            prop_assert!(r.is_ok(), "{:?} plan {:?}", r, plan);
        } else {
            prop_assert_eq!(plan.bend_m, d);
        }
    }
}

#[test]
fn lagged_drones_get_verified_bends_not_just_no_path() {
    // Guards the property test against vacuity: most forests do yield bends.
    let mut bends = 0;
    for seed in 0..20u64 {
        let field = Arc::new(ObstacleField::new(&forest(seed, 30)));
        let d = Vector3::new(-40.0, -20.0 + seed as f64, 6.0);
        let g = Vector3::new(40.0, 20.0 - seed as f64, 6.0);
        let clear = |p: &Vector3<f64>| field.nearest(p).map_or(f64::INFINITY, |x| x.1);
        if clear(&d) < 1.0 || clear(&g) < 1.0 {
            continue;
        }
        let lag = Dynamics::FirstOrderLag {
            time_constant_s: 0.5,
            accel_limit_mps2: Some(4.0),
        };
        let arena = big_arena();
        let mut planner = Planner::new(config(arena.clone(), lag, 0.2), Arc::clone(&field));
        let v0 = Vector3::new(0.0, 2.0, 0.0);
        let plan = planner.plan(seed, &d, &v0, &g);
        if plan.status == PlanStatus::Bend {
            bends += 1;
            let flight = Flight {
                start: d,
                v0,
                bend: plan.bend_m,
                goal: g,
            };
            check_closed_loop(&planner, &field, &arena, &flight, 0.7).unwrap();
        }
    }
    assert!(bends >= 8, "only {bends} bends");
}

/// Every bend coordinate, length and clearance of a plan is finite (NoPath: the start).
fn assert_finite(plan: &swarm_agent::planner::Plan) {
    assert!(plan.bend_m.iter().all(|x| x.is_finite()), "{plan:?}");
    assert!(plan.length_m.is_finite(), "{plan:?}");
    assert!(!plan.predicted_clearance_m.is_nan(), "{plan:?}");
    for b in plan.bends() {
        assert!(b.iter().all(|x| x.is_finite()), "{plan:?}");
    }
}

/// Smallest clearance of the plan's legs from the obstacles.
fn legs_clearance(
    field: &ObstacleField,
    d: &Vector3<f64>,
    plan: &swarm_agent::planner::Plan,
    g: &Vector3<f64>,
) -> f64 {
    let mut pts = vec![*d];
    pts.extend_from_slice(plan.bends());
    pts.push(*g);
    pts.windows(2)
        .filter_map(|w| field.segment_clearance(&w[0], &w[1]))
        .map(|sc| sc.distance_m)
        .fold(f64::INFINITY, f64::min)
}

#[test]
fn start_inside_the_inflated_obstacle_still_gets_a_path_out() {
    // The start is 0.2 m from a tree (the clearance asked is 0.5 + 0.2): the planner asks
    // only what the start has, and the path keeps it.
    let field = Arc::new(ObstacleField::new(&[Obstacle::Cylinder {
        base_m: [0.0, 0.0, 0.0],
        radius_m: 1.0,
        height_m: 40.0,
    }]));
    let d = Vector3::new(-1.2, 0.0, 5.0);
    let g = Vector3::new(20.0, 0.5, 5.0);
    let mut planner = Planner::new(
        config(big_arena(), Dynamics::Ideal, 0.2),
        Arc::clone(&field),
    );
    let plan = planner.plan(0, &d, &Vector3::zeros(), &g);
    assert_finite(&plan);
    assert_eq!(plan.status, PlanStatus::Bend, "{plan:?}");
    let start_clear = field.nearest(&d).unwrap().1;
    assert!(legs_clearance(&field, &d, &plan, &g) >= start_clear * (1.0 - 1e-6));
    // Inside the obstacle itself nothing is asked: a finite plan, never NaN.
    let inside = Vector3::new(0.3, 0.0, 5.0);
    let plan = planner.plan(1, &inside, &Vector3::zeros(), &g);
    assert_finite(&plan);
}

#[test]
fn an_enclosed_goal_is_no_path_for_one_and_for_k_bends() {
    // A closed box room around the goal (walls 0.5 m thick, floor to ceiling).
    let arena = Arena {
        min_m: [0.0, 0.0, 0.0],
        max_m: [40.0, 40.0, 10.0],
    };
    let wall = |c: [f64; 3], h: [f64; 3]| Obstacle::Box {
        centre_m: c,
        half_extents_m: h,
    };
    let room = vec![
        wall([30.0, 25.0, 5.0], [5.25, 0.25, 5.0]),
        wall([30.0, 15.0, 5.0], [5.25, 0.25, 5.0]),
        wall([25.0, 20.0, 5.0], [0.25, 5.25, 5.0]),
        wall([35.0, 20.0, 5.0], [0.25, 5.25, 5.0]),
    ];
    let field = Arc::new(ObstacleField::new(&room));
    let d = Vector3::new(5.0, 20.0, 5.0);
    let g = Vector3::new(30.0, 20.0, 5.0);
    for max_bends in [1, 3] {
        let cfg = PlannerConfig {
            max_bends,
            ..config(arena.clone(), Dynamics::Ideal, 0.1)
        };
        let mut planner = Planner::new(cfg, Arc::clone(&field));
        for tick in 0..3 {
            let plan = planner.plan(tick, &d, &Vector3::zeros(), &g);
            assert_finite(&plan);
            assert_eq!(
                plan.status,
                PlanStatus::NoPath,
                "max_bends {max_bends}: {plan:?}"
            );
            assert_eq!(plan.bend_m, d);
            assert_eq!(plan.bend_count, 0);
        }
    }
}

#[test]
fn coincident_start_and_goal_and_non_finite_input() {
    let field = Arc::new(ObstacleField::new(&forest(3, 30)));
    let mut planner = Planner::new(config(big_arena(), Dynamics::Ideal, 0.1), field);
    let p = Vector3::new(-45.0, -45.0, 30.0);
    let plan = planner.plan(0, &p, &Vector3::zeros(), &p);
    assert_eq!(plan.status, PlanStatus::Straight);
    assert_eq!(plan.length_m, 0.0);
    assert_eq!(plan.bend_m, p);
    for bad in [
        Vector3::new(f64::NAN, 0.0, 5.0),
        Vector3::new(f64::INFINITY, 0.0, 5.0),
    ] {
        let plan = planner.plan(1, &bad, &Vector3::zeros(), &p);
        assert_eq!(plan.status, PlanStatus::NoPath);
        let plan = planner.plan(2, &p, &Vector3::zeros(), &bad);
        assert_eq!(plan.status, PlanStatus::NoPath);
        assert_finite(&plan);
        // A non-finite velocity is read as rest.
        let plan = planner.plan(3, &p, &bad, &Vector3::new(40.0, 40.0, 30.0));
        assert_finite(&plan);
    }
}

#[test]
fn touching_obstacles_are_gone_around_not_between() {
    // Two trees touching each other across the straight line, and a box touching one: no
    // gap between them, so the bend goes around the pair.
    let field = Arc::new(ObstacleField::new(&[
        Obstacle::Cylinder {
            base_m: [0.0, -1.0, 0.0],
            radius_m: 1.0,
            height_m: 40.0,
        },
        Obstacle::Cylinder {
            base_m: [0.0, 1.0, 0.0],
            radius_m: 1.0,
            height_m: 40.0,
        },
        Obstacle::Box {
            centre_m: [0.0, 3.0, 20.0],
            half_extents_m: [1.0, 1.0, 20.0],
        },
    ]));
    let d = Vector3::new(-15.0, 0.2, 8.0);
    let g = Vector3::new(15.0, -0.1, 9.0);
    let mut planner = Planner::new(
        config(big_arena(), Dynamics::Ideal, 0.1),
        Arc::clone(&field),
    );
    let plan = planner.plan(0, &d, &Vector3::zeros(), &g);
    assert_finite(&plan);
    assert_eq!(plan.status, PlanStatus::Bend);
    assert!(plan.bend_m.y < -2.0, "around the lower tree: {plan:?}");
    assert!(legs_clearance(&field, &d, &plan, &g) >= 0.6 - 1e-9);
    // The exact optimum: the tangents below the lower tree's inflated disc (radius 1.6 about
    // (0, −1)) in the plane, the heights interpolated.
    let (s2, l2) = lower_tangent_bend(
        Vector2::new(d.x, d.y),
        Vector2::new(g.x, g.y),
        Vector2::new(0.0, -1.0),
        1.6,
    );
    let l3 = (l2 * l2 + 1.0f64).sqrt();
    assert!(
        (plan.length_m - l3).abs() <= 1e-9 * l3,
        "{} vs {l3}",
        plan.length_m
    );
    assert!((plan.bend_m.xy() - s2).norm() <= 1e-6);
}

#[test]
fn a_sphere_on_the_straight_line_has_a_deterministic_bend() {
    // D, G and the centre collinear: a circle of optima; the same one every time.
    let field = Arc::new(ObstacleField::new(&[Obstacle::Sphere {
        centre_m: [0.0, 0.0, 10.0],
        radius_m: 2.0,
    }]));
    let d = Vector3::new(-10.0, 0.0, 10.0);
    let g = Vector3::new(10.0, 0.0, 10.0);
    let cfg = config(big_arena(), Dynamics::Ideal, 0.0);
    let a = Planner::new(cfg.clone(), Arc::clone(&field)).plan(0, &d, &Vector3::zeros(), &g);
    let b = Planner::new(cfg, Arc::clone(&field)).plan(0, &d, &Vector3::zeros(), &g);
    assert_eq!(a, b);
    assert_eq!(a.status, PlanStatus::Bend);
    let rho = 2.5f64;
    // Tangent from (−10, 0) to the circle of radius ρ about the origin, bend at x = 0.
    let exact = 2.0 * 10.0 / (1.0 - (rho / 10.0).powi(2)).sqrt();
    assert!(
        (a.length_m - exact).abs() <= 1e-9 * exact,
        "{} vs {exact}",
        a.length_m
    );
}

/// The bend below a disc: the intersection of the lower tangents from `d` (left of the
/// disc) and `g` (right of it).
fn lower_tangent_bend(
    d: Vector2<f64>,
    g: Vector2<f64>,
    c: Vector2<f64>,
    rho: f64,
) -> (Vector2<f64>, f64) {
    let rot = |v: Vector2<f64>, a: f64| {
        Vector2::new(v.x * a.cos() - v.y * a.sin(), v.x * a.sin() + v.y * a.cos())
    };
    // From d the lower tangent turns clockwise from the centre; from g counter-clockwise.
    let u = rot((c - d).normalize(), -(rho / (c - d).norm()).asin());
    let w = rot((c - g).normalize(), (rho / (c - g).norm()).asin());
    let m = nalgebra::Matrix2::new(u.x, -w.x, u.y, -w.y);
    let st = m.try_inverse().expect("tangents meet") * (g - d);
    let s = d + u * st.x;
    (s, (s - d).norm() + (g - s).norm())
}
