//! The closed-form tail of the prediction against the full simulation, and plans with it
//! against plans with the full simulation.
use std::sync::Arc;

use nalgebra::Vector3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use swarm_geometry::{segment_point_distance_m, ObstacleField};
use swarm_world::scenario::{Arena, Dynamics, Obstacle};

use super::closed_loop::{tail_deviation_m, TAIL_ROUNDING};
use super::{seek_velocity, step_dynamics, PlanStatus, Planner, PlannerConfig};

fn lag(time_constant_s: f64, accel_limit_mps2: Option<f64>) -> Dynamics {
    Dynamics::FirstOrderLag {
        time_constant_s,
        accel_limit_mps2,
    }
}

fn dynamics_configs() -> Vec<Dynamics> {
    vec![
        Dynamics::Ideal,
        lag(0.3, None),
        lag(0.5, Some(4.0)),
        lag(1.0, Some(2.0)),
        lag(2.0, None),
        lag(0.0, Some(4.0)),
        lag(0.05, Some(1.0)),
    ]
}

fn config(arena: Arena, dynamics: Dynamics) -> PlannerConfig {
    PlannerConfig {
        r_min_m: 0.5,
        tracking_margin_m: 0.2,
        samples: 64,
        warm_samples: 4,
        max_sqp_iterations: 60,
        speed_mps: 2.0,
        dt_s: 0.1,
        dynamics,
        seed: 9,
        drone: 1,
        arena,
        max_bends: 1,
    }
}

fn big_arena() -> Arena {
    Arena {
        min_m: [-50.0, -50.0, 0.0],
        max_m: [50.0, 50.0, 40.0],
    }
}

/// (arena, start, bend, goal): straight and bent paths, long and short, sharp and shallow
/// bends, the scale benchmark's open-space flight, a path along an arena face.
type Geometry = (Arena, Vector3<f64>, Vector3<f64>, Vector3<f64>);

fn geometries() -> Vec<Geometry> {
    let v = Vector3::new;
    let bench = Arena {
        min_m: [0.0, 0.0, 0.0],
        max_m: [400.0, 25.0, 10.0],
    };
    vec![
        (
            bench.clone(),
            v(5.0, 5.0, 5.0),
            v(300.0, 12.5, 5.0),
            v(300.0, 12.5, 5.0),
        ),
        (
            bench,
            v(11.0, 17.0, 5.0),
            v(150.0, 12.0, 6.0),
            v(300.0, 12.5, 5.0),
        ),
        (
            big_arena(),
            v(-40.0, -35.0, 8.0),
            v(40.0, 35.0, 8.0),
            v(40.0, 35.0, 8.0),
        ),
        (
            big_arena(),
            v(-30.0, 0.0, 5.0),
            v(0.0, 10.0, 5.0),
            v(30.0, 0.0, 5.0),
        ),
        (
            big_arena(),
            v(-30.0, 0.0, 5.0),
            v(0.0, 30.0, 20.0),
            v(-20.0, 0.0, 10.0),
        ),
        (
            big_arena(),
            v(0.0, 0.0, 5.0),
            v(1.5, 1.0, 5.0),
            v(3.0, 0.0, 5.5),
        ),
        (
            big_arena(),
            v(-45.0, -49.0, 1.0),
            v(0.0, -49.0, 1.0),
            v(45.0, -49.2, 0.8),
        ),
    ]
}

fn velocities() -> [Vector3<f64>; 4] {
    [
        Vector3::zeros(),
        Vector3::new(2.0, 0.0, 0.0),
        Vector3::new(0.0, -2.0, 1.0),
        Vector3::new(-1.5, 1.0, -0.5),
    ]
}

#[test]
fn prediction_bound_covers_the_full_simulation() {
    let (mut cases, mut shortened, mut straight, mut straight_short) = (0, 0, 0, 0);
    for dynamics in dynamics_configs() {
        for (arena, start, bend, goal) in geometries() {
            let planner = Planner::new(config(arena, dynamics), Arc::new(ObstacleField::new(&[])));
            for v0 in velocities() {
                let full = planner.predict(&start, &v0, &bend, &goal);
                let n = full.points.len() as u32;
                // Strict rule: the closed form is only taken when it equals the simulation.
                let strict = planner.predict_bound(&start, &v0, &bend, &goal, 0.0, f64::INFINITY);
                let case = format!("{dynamics:?} {start:?}→{bend:?}→{goal:?} v0 {v0:?}");
                assert_eq!(strict.tube_m, full.tube_m, "strict tube: {case}");
                assert_eq!(strict.arena_clearance_m, full.arena_clearance_m, "{case}");
                assert!(strict.steps <= n, "{case}");
                // The planner's rule: bounds, possibly looser than the simulation.
                let loose = planner.predict_bound(&start, &v0, &bend, &goal, 1e-9, 0.5);
                assert!(
                    loose.tube_m >= full.tube_m,
                    "tube {case}: {loose:?} vs {}",
                    full.tube_m
                );
                assert!(
                    loose.arena_clearance_m <= full.arena_clearance_m,
                    "arena {case}: {loose:?} vs {}",
                    full.arena_clearance_m
                );
                assert!(
                    loose.tube_m <= full.tube_m.max(1e-9),
                    "{case}: needlessly loose"
                );
                assert!(
                    loose.steps <= strict.steps.max(1) && loose.steps <= n,
                    "{case}"
                );
                cases += 1;
                // Bent paths simulate their first leg (the corner needs it): compare the
                // straight ones to a quarter, all to three quarters of the full simulation.
                if bend == goal {
                    straight += 1;
                    straight_short += usize::from(4 * loose.steps < n);
                }
                shortened += usize::from(4 * loose.steps < 3 * n);
            }
        }
    }
    // The point of the bound: most predictions end long before the goal.
    assert!(
        4 * shortened >= 3 * cases,
        "{shortened} of {cases} shortened"
    );
    assert!(
        4 * straight_short >= 3 * straight,
        "{straight_short} of {straight} straight ones shortened"
    );
}

#[test]
fn tail_deviation_bounds_lagged_pursuit() {
    // Lagged pursuit of a far goal from velocity errors of every size and direction: the
    // largest distance of the simulated rest from [p, goal] is within the bound.
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let (dt, speed) = (0.1, 2.0);
    let mut certified = 0;
    for dynamics in dynamics_configs() {
        for _ in 0..40 {
            let goal = Vector3::new(rng.random_range(-5.0..5.0), 0.0, 3.0);
            let l0: f64 = [0.3, 1.0, 4.0, 30.0, 300.0][rng.random_range(0..5)];
            let dir = Vector3::new(
                rng.random_range(-1.0..1.0),
                rng.random_range(-1.0..1.0),
                rng.random_range(-1.0..1.0),
            )
            .normalize();
            let p0 = goal - dir * l0;
            let err = Vector3::new(
                rng.random_range(-1.0..1.0),
                rng.random_range(-1.0..1.0),
                rng.random_range(-1.0..1.0),
            ) * 10f64.powf(rng.random_range(-6.0..0.3));
            let cmd0 = seek_velocity(&p0, &goal, speed, dt);
            let Some(dev) = tail_deviation_m(&dynamics, dt, speed, l0, err.norm()) else {
                continue;
            };
            certified += 1;
            let (mut p, mut v, mut worst) = (p0, cmd0 + err, 0.0f64);
            for _ in 0..100_000 {
                if (goal - p).norm() <= speed * dt {
                    break;
                }
                let cmd = seek_velocity(&p, &goal, speed, dt);
                v = step_dynamics(&dynamics, &v, &cmd, dt);
                p += v * dt;
                worst = worst.max(segment_point_distance_m(&p0, &goal, &p));
            }
            // The rounding allowance the planner adds to the bound.
            let allow = TAIL_ROUNDING * (1.0 + 2.0 * p0.amax().max(goal.amax()));
            assert!(
                worst <= dev + allow,
                "{dynamics:?} l0 {l0} err {:e}: strayed {worst:e} > bound {dev:e}",
                err.norm()
            );
        }
    }
    assert!(certified >= 100, "only {certified} certified");
}

fn forest(seed: u64, n: usize) -> Vec<Obstacle> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    (0..n)
        .map(|i| {
            let (x, y) = (rng.random_range(-30.0..30.0), rng.random_range(-30.0..30.0));
            if i % 2 == 0 {
                Obstacle::Cylinder {
                    base_m: [x, y, 0.0],
                    radius_m: rng.random_range(0.5..2.0),
                    height_m: rng.random_range(5.0..35.0),
                }
            } else {
                Obstacle::Sphere {
                    centre_m: [x, y, rng.random_range(3.0..20.0)],
                    radius_m: rng.random_range(1.0..4.0),
                }
            }
        })
        .collect()
}

#[test]
fn plans_equal_plans_with_the_full_prediction() {
    // A drone flying its plans through forests, ideal and lagged: every plan (bend, length,
    // status, certified clearance, work apart from the prediction steps) is the same with
    // the closed-form tail as with the full simulation.
    let mut bends = 0;
    for seed in 0..6u64 {
        for dynamics in [Dynamics::Ideal, lag(0.5, Some(4.0)), lag(0.3, None)] {
            let field = Arc::new(ObstacleField::new(&forest(seed, 25)));
            let cfg = config(big_arena(), dynamics);
            let (mut a, mut b) = (
                Planner::new(cfg.clone(), Arc::clone(&field)),
                Planner::new(cfg, Arc::clone(&field)),
            );
            let goal = Vector3::new(40.0, 20.0 - seed as f64, 6.0);
            let (mut p, mut v) = (
                Vector3::new(-40.0, -20.0 + seed as f64, 6.0),
                Vector3::zeros(),
            );
            for tick in 0..60u64 {
                let fast = a.plan_impl(tick, &p, &v, &goal, false);
                let full = b.plan_impl(tick, &p, &v, &goal, true);
                let mut fw = fast.work;
                fw.closed_loop_steps = full.work.closed_loop_steps;
                assert_eq!(
                    (
                        fast.bend_m,
                        fast.length_m,
                        fast.status,
                        fast.predicted_clearance_m,
                        fw
                    ),
                    (
                        full.bend_m,
                        full.length_m,
                        full.status,
                        full.predicted_clearance_m,
                        full.work
                    ),
                    "seed {seed} {dynamics:?} tick {tick}"
                );
                assert!(fast.work.closed_loop_steps <= full.work.closed_loop_steps);
                if fast.status == PlanStatus::NoPath {
                    break;
                }
                bends += usize::from(fast.status == PlanStatus::Bend);
                let target = fast.bend_m;
                let cmd = seek_velocity(&p, &target, 2.0, 0.1);
                v = step_dynamics(&dynamics, &v, &cmd, 0.1);
                p += v * 0.1;
            }
        }
    }
    assert!(bends >= 100, "only {bends} bent plans");
}
