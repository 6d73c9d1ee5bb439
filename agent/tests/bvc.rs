//! `bvc`'s guarantee: with ideal dynamics (the drone flies the commanded velocity) and every
//! neighbour sensed, no pair ever comes closer than `r_min`, during a step included, in
//! random dense swarms converging on one goal; and it gets there.
use nalgebra::Vector3;
use proptest::prelude::*;
use swarm_agent::{make_policy, DroneContext, Observation, Policy, SensedNeighbour};

use swarm_world::scenario::{load_str, Overrides, Scenario};

const R_MIN_M: f64 = 0.5;

fn scenario(starts: &[Vector3<f64>], goal: [f64; 3], obstacle: bool) -> Scenario {
    let list: Vec<String> = starts
        .iter()
        .map(|p| format!("[{}, {}, {}]", p.x, p.y, p.z))
        .collect();
    let ball = if obstacle {
        "[[obstacles]]\nkind = \"sphere\"\ncentre_m = [20.0, 20.0, 5.0]\nradius_m = 1.5\n"
    } else {
        ""
    };
    let text = format!(
        "dt_s = 0.1\nr_min_m = {R_MIN_M}\nv_max_mps = 2.0\nsensing_range_m = 10.0\nmax_ticks = 400\n\
         [arena]\nmin_m = [0.0, 0.0, 0.0]\nmax_m = [40.0, 40.0, 10.0]\n\
         [drones]\nstarts_m = [{}]\n\
         [goal]\ncentre_m = [{}, {}, {}]\nradius_m = 1.0\nland_on_arrival = true\n\
         [policy]\nname = \"bvc\"\nplanner_samples = 60\n{ball}",
        list.join(", "),
        goal[0],
        goal[1],
        goal[2]
    );
    load_str(&text, "bvc.toml", &Overrides::default()).unwrap_or_else(|e| panic!("{e}"))
}

/// Smallest distance between two drones moving linearly from `a0`/`b0` by `da`/`db`.
fn swept_m(a0: &Vector3<f64>, da: &Vector3<f64>, b0: &Vector3<f64>, db: &Vector3<f64>) -> f64 {
    let p = b0 - a0;
    let v = db - da;
    let t = if v.norm_squared() > 1e-18 {
        (-p.dot(&v) / v.norm_squared()).clamp(0.0, 1.0)
    } else {
        0.0
    };
    (p + v * t).norm()
}

/// Flies the swarm with ideal dynamics; returns (smallest distance, drones arrived).
fn fly(s: &Scenario, ticks: u64) -> (f64, usize) {
    let n = s.drones();
    let mut policies: Vec<Box<dyn Policy>> = (0..n)
        .map(|i| {
            make_policy(DroneContext::from_map(swarm_world::scenario::drone_map(
                s, "t", i as u32,
            )))
            .expect("bvc")
        })
        .collect();
    let mut p: Vec<Vector3<f64>> = s.starts_m.iter().map(|x| Vector3::from(*x)).collect();
    let mut active = vec![true; n];
    let goal = Vector3::from(s.goal.centre_m);
    let mut closest = f64::INFINITY;
    for tick in 0..ticks {
        let mut step = vec![Vector3::zeros(); n];
        for i in (0..n).filter(|&i| active[i]) {
            let nbs: Vec<SensedNeighbour> = (0..n)
                .filter(|&j| j != i && active[j] && (p[j] - p[i]).norm() <= s.sensing_range_m)
                .map(|j| SensedNeighbour {
                    id: j as u32,
                    relative_position_m: p[j] - p[i],
                })
                .collect();
            let d = policies[i].decide(&Observation {
                tick,
                sim_time_s: tick as f64 * s.dt_s,
                own_position_m: p[i],
                neighbours: &nbs,
            });
            assert!(d.velocity_mps.norm() <= s.v_max_mps + 1e-9);
            step[i] = d.velocity_mps * s.dt_s;
        }
        for i in (0..n).filter(|&i| active[i]) {
            for j in (i + 1..n).filter(|&j| active[j]) {
                closest = closest.min(swept_m(&p[i], &step[i], &p[j], &step[j]));
            }
        }
        for i in 0..n {
            p[i] += step[i];
            if active[i] && (p[i] - goal).norm() <= s.goal.radius_m {
                active[i] = false;
            }
        }
        if !active.iter().any(|a| *a) {
            break;
        }
    }
    (closest, active.iter().filter(|a| !**a).count())
}

fn starts() -> impl Strategy<Value = Vec<Vector3<f64>>> {
    // 6–14 drones in a 7 × 7 × 3 m box, kept only at least r_min apart.
    prop::collection::vec((2.0f64..9.0, 2.0f64..9.0, 3.5f64..6.5), 6..15).prop_map(|v| {
        let mut kept: Vec<Vector3<f64>> = Vec::new();
        for (x, y, z) in v {
            let p = Vector3::new(x, y, z);
            if kept.iter().all(|q| (q - p).norm() >= R_MIN_M * 1.05) {
                kept.push(p);
            }
        }
        kept
    })
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 16, ..ProptestConfig::default() })]

    /// No pair ever below r_min, in dense random swarms converging on one goal, with and
    /// without an obstacle on the way.
    #[test]
    fn bvc_never_loses_separation(starts in starts(), gx in 14.0f64..30.0, gy in 14.0f64..30.0,
                                  obstacle in any::<bool>()) {
        prop_assume!(starts.len() >= 4);
        // The goal region (radius 1 m) clear of the sphere (radius 1.5 m at (20, 20, 5)) by
        // r_min: a goal inside the obstacle is a scenario the loader refuses.
        prop_assume!(!obstacle || (gx - 20.0).hypot(gy - 20.0) > 1.5 + 1.0 + R_MIN_M);
        let s = scenario(&starts, [gx, gy, 5.0], obstacle);
        let (closest, _) = fly(&s, 150);
        prop_assert!(closest >= R_MIN_M - 1e-9, "closest {closest}");
    }
}

#[test]
fn bvc_brings_a_dense_swarm_home_without_a_loss() {
    // A 3 × 3 × 2 block 1 m apart (denser than two r_min) to a goal 25 m away.
    let starts: Vec<Vector3<f64>> = (0..18)
        .map(|k| {
            Vector3::new(
                3.0 + (k % 3) as f64,
                10.0 + ((k / 3) % 3) as f64,
                4.0 + (k / 9) as f64,
            )
        })
        .collect();
    let s = scenario(&starts, [28.0, 12.0, 5.0], false);
    let (closest, arrived) = fly(&s, 400);
    assert!(closest >= R_MIN_M - 1e-9, "closest {closest}");
    assert_eq!(arrived, 18, "closest {closest}");
}
