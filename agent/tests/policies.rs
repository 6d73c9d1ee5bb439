//! The policies: registry, finiteness, determinism, ORCA-α against clarabel, VR-ORCA's full
//! u_ij, slack, canonical problems, and the tracked/zero baselines.
use crate::common;

use nalgebra::Vector3;
use proptest::prelude::*;
use swarm_agent::lp::AlphaRow;
use swarm_agent::orca::{closest_approach, orca_pair};
use swarm_agent::policy::common::Limits;
use swarm_agent::policy::orca_alpha::{orca_alpha_solve, AlphaProblem};
use swarm_agent::policy::orca_full::Tracker;
use swarm_agent::policy::vr_orca::{vr_orca_solve, VrOutcome, VrParams};
use swarm_agent::policy::{OrcaAlpha, Policy, PolicyRegistry, VrOrca};
use swarm_agent::{make_policy, DroneContext, Observation, SensedNeighbour};
use swarm_world::protocol::{STATUS_INFEASIBLE, STATUS_SLACK, STATUS_SOLVER_FAILED};
use swarm_world::scenario::{builtin_default, Obstacle, Scenario};

fn scenario(policy: &str) -> Scenario {
    let mut s = builtin_default();
    s.policy.name = policy.to_string();
    s.obstacles = vec![Obstacle::Sphere {
        centre_m: [0.0, 0.0, 5.0],
        radius_m: 1.0,
    }];
    s.arena.min_m = [-50.0, -50.0, 0.0];
    s.arena.max_m = [50.0, 50.0, 20.0];
    s.goal.centre_m = [20.0, 0.0, 5.0];
    s.policy.fixed_compute_us = 1;
    s
}

fn context(policy: &str, drone: u32) -> DroneContext {
    context_of(&scenario(policy), drone)
}

/// Drone `drone`'s context of `s`, built as the agent builds it: from its map.
fn context_of(s: &Scenario, drone: u32) -> DroneContext {
    DroneContext::from_map(swarm_world::scenario::drone_map(s, "test", drone))
}

fn lim() -> Limits {
    Limits {
        drone: 0,
        r_min_m: 0.5,
        v_max_mps: 2.0,
        alpha0_mps: 2.0,
        dt_s: 0.1,
        tau_s: 3.0,
        pair_range_m: 10.0,
    }
}

#[test]
fn every_name_builds_and_reports_its_name() {
    for name in PolicyRegistry::builtin().names() {
        let p = make_policy(context(name, 0)).unwrap_or_else(|e| panic!("{name}: {e}"));
        assert_eq!(p.name(), name);
    }
    assert!(make_policy(context("nope", 0)).is_err());
}

fn v3() -> impl Strategy<Value = Vector3<f64>> {
    (-6.0f64..6.0, -6.0f64..6.0, -3.0f64..3.0).prop_map(|(x, y, z)| Vector3::new(x, y, z))
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 40, ..ProptestConfig::default() })]

    /// Finite, within v_max, for any neighbourhood (coincident and overlapping included), and
    /// the same observations give bit-identical decisions in a second instance.
    #[test]
    fn finite_bounded_and_deterministic(own in v3(), rel in prop::collection::vec(v3(), 0..12),
                                         coincide in any::<bool>()) {
        let own = own + Vector3::new(-10.0, 0.0, 6.0);
        let mut nbs: Vec<SensedNeighbour> = rel.iter().enumerate()
            .map(|(i, r)| SensedNeighbour { id: i as u32 + 1, relative_position_m: *r }).collect();
        if coincide && !nbs.is_empty() {
            nbs[0].relative_position_m = Vector3::zeros();
        }
        for name in PolicyRegistry::builtin().names() {
            let mut a = make_policy(context(name, 0)).unwrap();
            let mut b = make_policy(context(name, 0)).unwrap();
            for tick in 0..3u64 {
                let moved: Vec<SensedNeighbour> = nbs.iter()
                    .map(|n| SensedNeighbour { id: n.id, relative_position_m: n.relative_position_m * (1.0 - 0.01 * tick as f64) })
                    .collect();
                let obs = Observation { tick, sim_time_s: tick as f64 * 0.1, own_position_m: own, neighbours: &moved };
                let da = a.decide(&obs);
                let db = b.decide(&obs);
                prop_assert!(da.velocity_mps.iter().all(|x| x.is_finite()), "{}: {:?}", name, da);
                prop_assert!(da.velocity_mps.norm() <= 2.0 + 1e-9, "{}: {:?}", name, da);
                prop_assert_eq!(da, db, "{} not deterministic", name);
            }
        }
    }

    /// The fixed-time policies wait (`fixed-compute` spins, `fixed-delay` sleeps: 1 µs in
    /// `scenario`) and then decide as `straight` does, bit for bit: a run of either flies
    /// `straight`'s digest (the end-to-end tests' in-process twins rely on it).
    #[test]
    fn the_fixed_time_policies_decide_as_straight_does(own in v3(), rel in prop::collection::vec(v3(), 0..6)) {
        let own = own + Vector3::new(-10.0, 0.0, 6.0);
        let nbs: Vec<SensedNeighbour> = rel.iter().enumerate()
            .map(|(i, r)| SensedNeighbour { id: i as u32 + 1, relative_position_m: *r }).collect();
        let mut straight = make_policy(context("straight", 0)).unwrap();
        let mut timed: Vec<_> = ["fixed-compute", "fixed-delay"].iter()
            .map(|n| make_policy(context(n, 0)).unwrap()).collect();
        for tick in 0..3u64 {
            let obs = Observation { tick, sim_time_s: tick as f64 * 0.1, own_position_m: own, neighbours: &nbs };
            let want = straight.decide(&obs);
            for p in timed.iter_mut() {
                prop_assert_eq!(p.decide(&obs), want, "{}", p.name());
            }
        }
    }

    /// ORCA-α's closed form equals clarabel's QP optimum (feasible) or its min-max
    /// violation (infeasible) on random neighbourhoods, where clarabel is handed rows built
    /// in this test from the equations (`common::paper_orca`), not the implementation's.
    #[test]
    fn orca_alpha_matches_clarabel(rel in prop::collection::vec(v3(), 1..15), bend in v3()) {
        let own = Vector3::new(0.0, 0.0, 0.0);
        let bend = bend * 3.0 + Vector3::new(20.0, 0.0, 0.0);
        let goal = Vector3::new(40.0, 0.0, 0.0);
        let nbs: Vec<SensedNeighbour> = rel.iter().enumerate()
            .map(|(i, r)| SensedNeighbour { id: i as u32 + 1, relative_position_m: *r }).collect();
        let l = lim();
        let constants = common::paper_orca::PairConstants {
            r_min: l.r_min_m, alpha0: l.alpha0_mps, tau: l.tau_s, dt: l.dt_s,
        };
        let pairs = common::paper_orca::alpha_rows(&own, &bend, &goal, &rel, &constants);
        // Exactly head-on on a cone leg (n undefined): measure zero, skipped.
        prop_assume!(pairs.is_some());
        let pairs = pairs.unwrap_or_default();
        let mut rows: Vec<AlphaRow> = Vec::new();
        let problem = AlphaProblem { own_id: 0, own, bend, goal, neighbours: &nbs, obstacles: &[] };
        let (_r, sol) = orca_alpha_solve(&problem, &l, &mut rows);
        prop_assert_eq!(rows.len(), pairs.len());
        let delta = common::clarabel_alpha_min_max(&pairs, 2.0).unwrap();
        if delta < -1e-6 {
            prop_assert!(sol.feasible);
            let exact = common::clarabel_alpha(&pairs, 2.0, 2.0).unwrap();
            // clarabel is ~1e-4 accurate on degenerate active sets (algorithms.md §5).
            prop_assert!((sol.alpha - exact).abs() <= 1e-4, "{} vs {}", sol.alpha, exact);
        } else if delta > 1e-6 {
            prop_assert!(!sol.feasible);
            prop_assert!((sol.max_violation - delta).abs() <= 1e-6, "{} vs {}", sol.max_violation, delta);
        }
    }
}

#[test]
fn vr_orca_falls_back_to_exactly_the_orca_alpha_decision() {
    // A NaN penalty makes the joint QP refuse (non-finite objective): the fallback must be
    // orca-alpha's decision, bit for bit, plus STATUS_SOLVER_FAILED.
    let mut vr = VrOrca::new(context("vr-orca", 0));
    vr.params.penalty = f64::NAN;
    let mut alpha = OrcaAlpha::new(context("orca-alpha", 0));
    let own = Vector3::new(-10.0, 0.0, 5.0);
    let nbs = [
        SensedNeighbour {
            id: 2,
            relative_position_m: Vector3::new(1.0, 0.1, 0.0),
        },
        SensedNeighbour {
            id: 1,
            relative_position_m: Vector3::new(0.8, -0.2, 0.1),
        },
    ];
    for tick in 0..3u64 {
        let obs = Observation {
            tick,
            sim_time_s: tick as f64 * 0.1,
            own_position_m: own + Vector3::x() * (0.1 * tick as f64),
            neighbours: &nbs,
        };
        let want = alpha.decide(&obs);
        let got = vr.decide(&obs);
        assert_ne!(got.status & STATUS_SOLVER_FAILED, 0, "{got:?}");
        assert_eq!(got.status, want.status | STATUS_SOLVER_FAILED);
        assert_eq!(
            (got.velocity_mps, got.bend_m, got.alpha_mps, got.slack),
            (want.velocity_mps, want.bend_m, want.alpha_mps, want.slack)
        );
    }
}

#[test]
fn obstacle_rows_are_hard_in_orca_alpha() {
    // Flying straight at a wall 0.6 m away: the obstacle row caps α at (d − r_min)/τ_o.
    let own = Vector3::zeros();
    let bend = Vector3::new(10.0, 0.0, 0.0);
    let obstacles = [(Vector3::new(-1.0, 0.0, 0.0), -(0.6 - 0.5) / 1.0)];
    // A neighbour behind pushing forward (soft) cannot override it.
    let nbs = [SensedNeighbour {
        id: 1,
        relative_position_m: Vector3::new(-0.7, 0.0, 0.0),
    }];
    let mut rows = Vec::new();
    let problem = AlphaProblem {
        own_id: 0,
        own,
        bend,
        goal: bend,
        neighbours: &nbs,
        obstacles: &obstacles,
    };
    let (r, sol) = orca_alpha_solve(&problem, &lim(), &mut rows);
    assert!((r.x - 1.0).abs() < 1e-12);
    assert!(sol.alpha <= 0.1 + 1e-12, "{sol:?}");
}

/// algorithms.md §2.3's example: p = (4, 0.5, 0), v = (2, 0, 0), R = 1, τ = 3.
#[test]
fn half_u_leaves_the_pair_inside_the_velocity_obstacle() {
    let p = Vector3::new(4.0, 0.5, 0.0);
    let v = Vector3::new(2.0, 0.0, 0.0);
    let pair = orca_pair(&p, &v, 1.0, 3.0, 0.1);
    let none = closest_approach(&p, &v, 3.0);
    let half = closest_approach(&p, &(v + pair.u * 0.5), 3.0);
    let full = closest_approach(&p, &(v + pair.u), 3.0);
    assert!((none - 0.5).abs() < 1e-9, "{none}");
    assert!(
        (half - 0.75).abs() < 0.01 && half < 1.0 - 0.2,
        "½u: closest approach {half}"
    );
    assert!((full - 1.0).abs() < 1e-9, "full u: closest approach {full}");
}

fn two_drone_case(u_scale: f64) -> (f64, f64) {
    // Two drones converging on the same bend from opposite sides.
    let members = [
        (0u32, Vector3::new(0.0, 0.0, 5.0)),
        (1u32, Vector3::new(6.0, 0.0, 5.0)),
    ];
    let bend = Vector3::new(3.0, 0.4, 5.0);
    let goal = Vector3::new(3.0, 30.0, 5.0);
    // α0 = 0.95: the reference relative velocity sits inside the cut-off sphere.
    let l = Limits {
        pair_range_m: 20.0,
        alpha0_mps: 0.95,
        ..lim()
    };
    let (r0, r1) = (
        (bend - members[0].1).normalize(),
        (bend - members[1].1).normalize(),
    );
    let pair = orca_pair(
        &(members[1].1 - members[0].1),
        &((r0 - r1) * 0.95),
        0.5,
        3.0,
        0.1,
    );
    assert_eq!(pair.case, swarm_agent::orca::OrcaCase::Cutoff);
    assert!(pair.u.dot(&pair.n) > 0.0, "reference inside the VO");
    let sol = vr_orca_solve(
        &members,
        0,
        &bend,
        &goal,
        &[],
        &l,
        &VrParams {
            u_scale,
            ..VrParams::default()
        },
    );
    assert_eq!(sol.outcome, VrOutcome::Solved);
    assert!(sol.slack < 1e-7, "slack {}", sol.slack);
    let v_rel = sol.directions[0] * sol.alphas[0] - sol.directions[1] * sol.alphas[1];
    let p = members[1].1 - members[0].1;
    (closest_approach(&p, &v_rel, l.tau_s), l.r_min_m)
}

#[test]
fn joint_qp_with_full_u_keeps_the_pair_out_of_the_vo_and_half_u_does_not() {
    let (full, r) = two_drone_case(1.0);
    assert!(full >= r - 1e-5, "full u: closest approach {full} < R {r}");
    let (half, r) = two_drone_case(0.5);
    assert!(
        half < r - 1e-3,
        "½u: closest approach {half} should be inside R {r}"
    );
}

#[test]
fn identical_inputs_give_identical_joint_problems() {
    // Drone 0 and drone 1 sense the same neighbourhood and share a bend: their problems
    // (members sorted by id) have the same pair rows and differ only in the obstacle
    // half-spaces of `own`. Non-binding obstacle rows leave the α bit for bit the same.
    let members = [
        (0u32, Vector3::new(0.0, 0.0, 5.0)),
        (1u32, Vector3::new(2.0, 1.0, 5.0)),
        (2u32, Vector3::new(1.0, -1.5, 5.5)),
    ];
    let bend = Vector3::new(8.0, 0.0, 5.0);
    let goal = Vector3::new(20.0, 0.0, 5.0);
    let p = VrParams::default();
    let free = vr_orca_solve(&members, 0, &bend, &goal, &[], &lim(), &p);
    let a = vr_orca_solve(&members, 0, &bend, &goal, &[], &lim(), &p);
    let b = vr_orca_solve(&members, 1, &bend, &goal, &[], &lim(), &p);
    assert_eq!(a.alphas, b.alphas);
    assert_eq!(a.pairs, 3);
    // A binding obstacle in front of drone 0 (m = −x: α_0 r_0·m ≥ −0.1 ⇒ α_0 ≤ ~0.1) changes
    // drone 0's problem and only when `own` is drone 0.
    let wall = [(Vector3::new(-1.0, 0.0, 0.0), -0.1)];
    let a = vr_orca_solve(&members, 0, &bend, &goal, &wall, &lim(), &p);
    let b = vr_orca_solve(&members, 1, &bend, &goal, &wall, &lim(), &p);
    let r0 = a.directions[0];
    assert!(
        a.alphas[0] * r0.dot(&wall[0].0) >= wall[0].1 - 1e-6,
        "{:?}",
        a.alphas
    );
    assert!(
        a.alphas[0] < free.alphas[0] - 0.5,
        "{:?} vs {:?}",
        a.alphas,
        free.alphas
    );
    let r1 = b.directions[1];
    assert!(
        b.alphas[1] * r1.dot(&wall[0].0) >= wall[0].1 - 1e-6,
        "{:?}",
        b.alphas
    );
    // A far obstacle (rhs −100) binds nobody: the same α as without, to the interior-point
    // solver's accuracy (an extra row moves its central path by ~1e-4, algorithms.md §5).
    let far = [(Vector3::new(-1.0, 0.0, 0.0), -100.0)];
    let c = vr_orca_solve(&members, 0, &bend, &goal, &far, &lim(), &p);
    for (x, y) in c.alphas.iter().zip(&free.alphas) {
        assert!((x - y).abs() < 1e-3, "{:?} vs {:?}", c.alphas, free.alphas);
    }
}

#[test]
fn neighbour_order_does_not_change_a_decision() {
    // The policies sort what they sense: any order of the same neighbours, with an
    // obstacle in range, gives bit-identical decisions.
    let own = Vector3::new(-2.5, 0.3, 5.0);
    let nbs = [
        SensedNeighbour {
            id: 3,
            relative_position_m: Vector3::new(1.0, 0.8, 0.1),
        },
        SensedNeighbour {
            id: 1,
            relative_position_m: Vector3::new(1.4, -0.6, 0.0),
        },
        SensedNeighbour {
            id: 2,
            relative_position_m: Vector3::new(0.7, 0.1, -0.4),
        },
    ];
    let orders: [[usize; 3]; 3] = [[0, 1, 2], [2, 0, 1], [1, 2, 0]];
    for name in ["vr-orca", "orca-alpha"] {
        let mut decisions = Vec::new();
        for order in orders {
            let mut p = make_policy(context(name, 0)).unwrap();
            let sensed: Vec<SensedNeighbour> = order.iter().map(|&k| nbs[k]).collect();
            decisions.push(p.decide(&Observation {
                tick: 0,
                sim_time_s: 0.0,
                own_position_m: own,
                neighbours: &sensed,
            }));
        }
        assert!(
            decisions.windows(2).all(|w| w[0] == w[1]),
            "{name}: {decisions:?}"
        );
        assert!(
            decisions[0].velocity_mps.norm() > 0.0,
            "{name}: {decisions:?}"
        );
    }
}

#[test]
fn infeasible_joint_problem_is_solved_with_slack() {
    // Overlapping drones converging at v_max 0.1: no α can separate them within one step.
    let members = [
        (0u32, Vector3::new(0.0, 0.0, 5.0)),
        (1u32, Vector3::new(0.3, 0.0, 5.0)),
    ];
    let bend = Vector3::new(0.15, 0.0, 5.0);
    let goal = Vector3::new(0.15, 0.0, 5.0);
    let l = Limits {
        v_max_mps: 0.1,
        alpha0_mps: 0.1,
        ..lim()
    };
    let sol = vr_orca_solve(&members, 0, &bend, &goal, &[], &l, &VrParams::default());
    assert!(matches!(
        sol.outcome,
        VrOutcome::Solved | VrOutcome::AlmostSolved
    ));
    assert!(sol.slack > 1e-3, "slack {}", sol.slack);
    assert!(sol.alphas.iter().all(|a| a.abs() <= 0.1 + 1e-9));
    // The policy reports it.
    let mut s = scenario("vr-orca");
    s.v_max_mps = 0.1;
    s.preferred_speed_mps = 0.1;
    s.obstacles.clear();
    s.goal.centre_m = [0.15, 0.0, 5.0];
    let ctx = context_of(&s, 0);
    let mut p = make_policy(ctx).unwrap();
    let nbs = [SensedNeighbour {
        id: 1,
        relative_position_m: Vector3::new(0.3, 0.0, 0.0),
    }];
    let d = p.decide(&Observation {
        tick: 0,
        sim_time_s: 0.0,
        own_position_m: Vector3::new(0.0, 0.0, 5.0),
        neighbours: &nbs,
    });
    assert!(d.status & STATUS_SLACK != 0, "{d:?}");
    assert!(d.slack > 0.0);
}

#[test]
fn tracker_estimates_velocities_by_id() {
    let mut t = Tracker::default();
    let mut out = Vec::new();
    let own = Vector3::zeros();
    let a = |x: f64, y: f64| {
        vec![
            SensedNeighbour {
                id: 7,
                relative_position_m: Vector3::new(x, 0.0, 0.0),
            },
            SensedNeighbour {
                id: 3,
                relative_position_m: Vector3::new(0.0, y, 0.0),
            },
        ]
    };
    t.update(0, &own, &a(5.0, 2.0), 0.1, &mut out);
    assert_eq!(out, vec![Vector3::zeros(); 2]);
    t.update(1, &own, &a(4.9, 2.05), 0.1, &mut out);
    assert!((out[0] - Vector3::new(-1.0, 0.0, 0.0)).norm() < 1e-9);
    assert!((out[1] - Vector3::new(0.0, 0.5, 0.0)).norm() < 1e-9);
}

#[test]
fn orca_zero_is_never_infeasible_without_overlap() {
    let mut p = make_policy(context("orca-zero", 0)).unwrap();
    let own = Vector3::new(-10.0, 0.0, 6.0);
    let nbs: Vec<SensedNeighbour> = (0..10)
        .map(|i| {
            let a = i as f64 * 0.63;
            SensedNeighbour {
                id: i + 1,
                relative_position_m: Vector3::new(a.cos(), a.sin(), 0.1 * a)
                    * (0.6 + 0.05 * i as f64),
            }
        })
        .collect();
    let d = p.decide(&Observation {
        tick: 0,
        sim_time_s: 0.0,
        own_position_m: own,
        neighbours: &nbs,
    });
    assert_eq!(d.status & STATUS_INFEASIBLE, 0, "{d:?}");
}

#[test]
fn orca_tracked_avoids_a_tracked_oncoming_drone() {
    // A neighbour flies head-on toward us at 2 m/s. Once it is tracked, the command lies in
    // the ORCA half-space built from the estimates (own velocity from own positions) and
    // turns away from the straight line.
    let mut s = scenario("orca-tracked");
    s.obstacles.clear();
    let ctx = context_of(&s, 0);
    let mut p = make_policy(ctx).unwrap();
    let mut own = Vector3::new(0.0, 0.0, 5.0);
    let mut prev_own = own;
    let mut v_own = Vector3::zeros();
    for tick in 0..4u64 {
        let other = Vector3::new(6.0 - 0.2 * tick as f64, 0.05, 5.0);
        let rel = other - own;
        let nbs = [SensedNeighbour {
            id: 9,
            relative_position_m: rel,
        }];
        let d = p.decide(&Observation {
            tick,
            sim_time_s: 0.0,
            own_position_m: own,
            neighbours: &nbs,
        });
        if tick >= 2 {
            let pair = orca_pair(&rel, &(v_own - Vector3::new(-2.0, 0.0, 0.0)), 0.5, 3.0, 0.1);
            let plane = pair.half_plane(&v_own);
            assert!(
                plane.violation(&d.velocity_mps) <= 1e-9,
                "tick {tick}: {d:?} outside {plane:?}"
            );
            assert!(
                d.velocity_mps.y.abs() > 0.05,
                "tick {tick}: no avoidance {d:?}"
            );
        }
        prev_own = own;
        own += d.velocity_mps * 0.1;
        v_own = (own - prev_own) / 0.1;
    }
    let _ = prev_own;
}
