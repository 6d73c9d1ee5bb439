//! k-bend paths: the exact optimum of a two-wall zigzag (tangent lines computed here),
//! NoPath with one bend on the same map, and fewest bends first where one bend suffices.
use std::sync::Arc;

use nalgebra::{Vector2, Vector3};
use swarm_geometry::ObstacleField;
use swarm_world::scenario::{Arena, Dynamics, Obstacle};

use super::{PlanStatus, Planner, PlannerConfig};

const C_M: f64 = 0.7; // r_min 0.5 + tracking margin 0.2

fn config(max_bends: usize) -> PlannerConfig {
    PlannerConfig {
        r_min_m: 0.5,
        tracking_margin_m: 0.2,
        samples: 200,
        warm_samples: 4,
        max_sqp_iterations: 60,
        speed_mps: 2.0,
        dt_s: 0.1,
        dynamics: Dynamics::Ideal,
        seed: 3,
        drone: 0,
        arena: Arena {
            min_m: [0.0, 0.0, 0.0],
            max_m: [40.0, 20.0, 6.0],
        },
        max_bends,
    }
}

/// Two walls through the whole height: A at x = 14 (y 0…14, gap above), B at x = 26
/// (y 6…20, gap below), 0.5 m thick.
fn zigzag() -> Vec<Obstacle> {
    let wall = |x: f64, y: f64| Obstacle::Box {
        centre_m: [x, y, 3.0],
        half_extents_m: [0.25, 7.0, 4.0],
    };
    vec![wall(14.0, 7.0), wall(26.0, 13.0)]
}

/// The line through `p` tangent to the circle (`c`, `r`) that passes above (`above`) or
/// below the centre: (point, unit direction).
fn tangent(p: Vector2<f64>, c: Vector2<f64>, r: f64, above: bool) -> (Vector2<f64>, Vector2<f64>) {
    let d = c - p;
    let beta = (r / d.norm()).asin();
    let theta = d.y.atan2(d.x);
    [theta + beta, theta - beta]
        .into_iter()
        .map(|a| (p, Vector2::new(a.cos(), a.sin())))
        .find(|(q, u)| {
            let y_at_c = q.y + u.y / u.x * (c.x - q.x);
            (y_at_c > c.y) == above
        })
        .expect("one tangent passes above, one below")
}

fn intersect(a: (Vector2<f64>, Vector2<f64>), b: (Vector2<f64>, Vector2<f64>)) -> Vector2<f64> {
    // a.0 + s a.1 = b.0 + t b.1
    let m = nalgebra::Matrix2::from_columns(&[a.1, -b.1]);
    let st = m.try_inverse().expect("not parallel") * (b.0 - a.0);
    a.0 + a.1 * st.x
}

#[test]
fn zigzag_two_bend_optimum_is_exact() {
    let (d, g) = (Vector2::new(4.0, 10.0), Vector2::new(36.0, 10.0));
    // Binding corners of the walls' rounded (inflated by C_M) ends.
    let a_near = Vector2::new(13.75, 14.0);
    let a_far = Vector2::new(14.25, 14.0);
    let b_near = Vector2::new(25.75, 6.0);
    let b_far = Vector2::new(26.25, 6.0);
    let leg1 = tangent(d, a_near, C_M, true);
    // The inner common tangent of two equal circles passes through their midpoint.
    let leg2 = tangent((a_far + b_near) / 2.0, a_far, C_M, true);
    let leg3 = tangent(g, b_far, C_M, false);
    let s1 = intersect(leg1, leg2);
    let s2 = intersect(leg2, leg3);
    let l_exact = (s1 - d).norm() + (s2 - s1).norm() + (g - s2).norm();

    let field = Arc::new(ObstacleField::new(&zigzag()));
    let v3 = |p: Vector2<f64>| Vector3::new(p.x, p.y, 3.0);
    let mut planner = Planner::new(config(2), field);
    let plan = planner.plan(0, &v3(d), &Vector3::zeros(), &v3(g));
    assert_eq!(plan.status, PlanStatus::Bend);
    assert_eq!(plan.bend_count, 2, "{plan:?}");
    let rel = (plan.length_m - l_exact) / l_exact;
    assert!(
        rel.abs() <= 1e-7,
        "length {} vs exact {l_exact} ({rel:e})",
        plan.length_m
    );
    let bends = plan.bends();
    assert!(
        (bends[0] - v3(s1)).norm() <= 1e-4,
        "{:?} vs {s1:?}",
        bends[0]
    );
    assert!(
        (bends[1] - v3(s2)).norm() <= 1e-4,
        "{:?} vs {s2:?}",
        bends[1]
    );
    assert_eq!(plan.bend_m, bends[0]);
    assert!(plan.predicted_clearance_m >= C_M - 1e-9);
}

#[test]
fn zigzag_has_no_one_bend_path() {
    let field = Arc::new(ObstacleField::new(&zigzag()));
    let mut planner = Planner::new(config(1), field);
    let (d, g) = (Vector3::new(4.0, 10.0, 3.0), Vector3::new(36.0, 10.0, 3.0));
    let plan = planner.plan(0, &d, &Vector3::zeros(), &g);
    assert_eq!(plan.status, PlanStatus::NoPath);
    assert_eq!(plan.bend_count, 0);
}

#[test]
fn one_bend_first_when_one_bend_suffices() {
    // Wall A alone: a one-bend path exists; max_bends = 3 returns the same plan as 1.
    let field = Arc::new(ObstacleField::new(&zigzag()[..1]));
    let (d, g) = (Vector3::new(4.0, 10.0, 3.0), Vector3::new(36.0, 10.0, 3.0));
    let mut one = Planner::new(config(1), Arc::clone(&field));
    let mut three = Planner::new(config(3), field);
    for tick in 0..5 {
        let p = d + Vector3::new(0.3, 0.1, 0.0) * tick as f64;
        let a = one.plan(tick, &p, &Vector3::zeros(), &g);
        let b = three.plan(tick, &p, &Vector3::zeros(), &g);
        assert_eq!(a.status, PlanStatus::Bend);
        assert_eq!(a.bend_m, b.bend_m, "tick {tick}");
        assert_eq!(a.length_m, b.length_m);
        assert_eq!(b.bend_count, 1);
    }
}

#[test]
fn flying_the_zigzag_bend_by_bend_reaches_the_goal_clear() {
    // The planner in the loop: every tick the drone moves toward the first bend (ideal
    // dynamics); it turns each bend in order and ends at the goal, never closer than the
    // clearance to a wall.
    let field = Arc::new(ObstacleField::new(&zigzag()));
    let cfg = config(2);
    let mut planner = Planner::new(cfg.clone(), Arc::clone(&field));
    let g = Vector3::new(36.0, 10.0, 3.0);
    let mut p = Vector3::new(4.0, 10.0, 3.0);
    let mut v = Vector3::zeros();
    let mut statuses = Vec::new();
    let mut arrived = false;
    for tick in 0..400 {
        let plan = planner.plan(tick, &p, &v, &g);
        assert_ne!(plan.status, PlanStatus::NoPath, "tick {tick} at {p:?}");
        statuses.push(plan.bend_count);
        v = super::seek_velocity(&p, &plan.bend_m, cfg.speed_mps, cfg.dt_s);
        p += v * cfg.dt_s;
        let clear = field.nearest(&p).map_or(f64::INFINITY, |(_, d)| d);
        assert!(
            clear >= cfg.r_min_m,
            "tick {tick}: clearance {clear} at {p:?}"
        );
        if (g - p).norm() < 1e-6 {
            arrived = true;
            break;
        }
    }
    assert!(arrived, "not at the goal: {p:?}");
    assert_eq!(statuses[0], 2);
    assert!(
        statuses.contains(&1) && statuses.contains(&0),
        "{statuses:?}"
    );
}
