//! The incremental LP (LP1–LP4) against RVO2-3D (`agent/tests/data/rvo2-3d/orca_lp.csv`, README
//! tolerances) and against clarabel; the 1-D α LP against clarabel.
use crate::common;

use nalgebra::Vector3;
use proptest::prelude::*;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use swarm_agent::lp::{solve_alpha, solve_velocity, AlphaRow, Plane};

fn f(s: &str) -> f64 {
    s.trim().parse::<f32>().expect("number") as f64
}

const NON_UNIQUE: [usize; 9] = [290, 291, 309, 709, 932, 1217, 1708, 1913, 1917];

#[test]
fn matches_rvo2_3d_reference_lp() {
    let (h, rows) = common::read_csv("orca_lp.csv");
    assert_eq!(h[5], "planes");
    assert_eq!(rows.len(), 2000);
    let (mut worst_feasible, mut worst_infeasible, mut n_inf) = (0.0f64, 0.0f64, 0);
    let mut extra_non_unique = Vec::new();
    for row in &rows {
        let id: usize = row[0].parse().unwrap();
        let max_speed = f(&row[1]);
        let pref = Vector3::new(f(&row[2]), f(&row[3]), f(&row[4]));
        let planes: Vec<Plane> = row[5]
            .split(';')
            .map(|g| {
                let x: Vec<f64> = g.split_whitespace().map(f).collect();
                assert_eq!(x.len(), 6);
                Plane {
                    point: Vector3::new(x[0], x[1], x[2]),
                    normal: Vector3::new(x[3], x[4], x[5]),
                }
            })
            .collect();
        let expected = Vector3::new(f(&row[6]), f(&row[7]), f(&row[8]));
        let infeasible = row[9].trim() == "1";
        let got = solve_velocity(&planes, 0, max_speed, &pref);
        assert_eq!(got.infeasible, infeasible, "id {id}: infeasibility flag");
        assert!(got.velocity.norm() <= max_speed + 1e-5, "id {id}: speed");
        let d = (got.velocity - expected).amax();
        if !infeasible {
            worst_feasible = worst_feasible.max(d);
            assert!(d <= 1e-5, "id {id}: |Δ| = {d:e} (feasible)");
            for p in &planes {
                assert!(
                    -p.violation(&got.velocity) >= -1e-4,
                    "id {id}: plane violated"
                );
            }
        } else {
            n_inf += 1;
            let viol_ref = planes
                .iter()
                .map(|p| p.violation(&expected))
                .fold(f64::MIN, f64::max);
            assert!(
                (got.max_violation - viol_ref).abs() <= 2e-5,
                "id {id}: δ {} vs {viol_ref}",
                got.max_violation
            );
            if NON_UNIQUE.contains(&id) {
                continue;
            }
            if d > 1e-4 {
                // A different point is only acceptable when the minimiser is provably not
                // unique: both points attain δ*, so (convexity) the whole segment does.
                let mid = (got.velocity + expected) * 0.5;
                let viol_mid = planes
                    .iter()
                    .map(|p| p.violation(&mid))
                    .fold(f64::MIN, f64::max);
                assert!(
                    viol_mid <= got.max_violation + 2e-5 && viol_ref <= got.max_violation + 2e-5,
                    "id {id}: |Δ| = {d:e} (infeasible) and the minimiser is unique"
                );
                extra_non_unique.push(id);
            } else {
                worst_infeasible = worst_infeasible.max(d);
            }
        }
    }
    assert_eq!(n_inf, 400);
    // Row 618: planes 3 and 6 are antiparallel and fix δ*; the optimum set is a segment.
    assert!(
        extra_non_unique.len() <= 2,
        "too many differing rows: {extra_non_unique:?}"
    );
    eprintln!(
        "max |Δ| feasible {worst_feasible:e}, infeasible {worst_infeasible:e}; \
         other point with equal δ* (non-unique minimiser): {extra_non_unique:?}"
    );
}

fn random_planes(rng: &mut ChaCha8Rng, m: usize, r: f64) -> Vec<Plane> {
    let h: f64 = rng.random_range(0.0..1.2);
    (0..m)
        .map(|_| {
            let n = loop {
                let v = Vector3::new(
                    rng.random_range(-1.0..1.0),
                    rng.random_range(-1.0..1.0),
                    rng.random_range(-1.0..1.0),
                );
                if v.norm() > 0.1 && v.norm() <= 1.0 {
                    break v.normalize();
                }
            };
            let off: f64 = rng.random_range(-1.0..h) * r;
            Plane {
                point: n * off,
                normal: n,
            }
        })
        .collect()
}

#[test]
fn matches_clarabel_on_random_instances() {
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let (mut feas, mut inf) = (0, 0);
    for _ in 0..600 {
        let m = rng.random_range(1..16);
        let r: f64 = rng.random_range(0.5..3.0);
        let planes = random_planes(&mut rng, m, r);
        let pref = Vector3::new(
            rng.random_range(-1.5..1.5),
            rng.random_range(-1.5..1.5),
            rng.random_range(-1.5..1.5),
        ) * r;
        let got = solve_velocity(&planes, 0, r, &pref);
        let delta = common::clarabel_min_max_violation(&planes, r).expect("LP4 oracle");
        if delta < -1e-6 {
            feas += 1;
            assert!(!got.infeasible);
            let exact = common::clarabel_velocity(&planes, r, &pref).expect("QP oracle");
            assert!(
                (got.velocity - exact).amax() <= 1e-5,
                "{:?} vs {exact:?}",
                got.velocity
            );
        } else if delta > 1e-6 {
            inf += 1;
            assert!(got.infeasible);
            assert!(
                (got.max_violation - delta).abs() <= 1e-6,
                "δ {} vs {delta}",
                got.max_violation
            );
        }
        assert!(got.velocity.norm() <= r + 1e-9);
    }
    assert!(feas > 100 && inf > 50, "coverage {feas}/{inf}");
}

#[test]
fn hard_planes_stay_hard_in_the_fallback() {
    // Hard: x ≥ 0.5 (obstacle). Soft, contradictory: x ≤ −1 and x ≥ 1.5 ... all along x.
    let e = Vector3::x();
    let planes = [
        Plane {
            point: e * 0.5,
            normal: e,
        },
        Plane {
            point: -e,
            normal: -e,
        },
        Plane {
            point: e * 0.2,
            normal: e,
        },
    ];
    let got = solve_velocity(&planes, 1, 2.0, &Vector3::zeros());
    assert!(got.infeasible);
    assert!(
        got.velocity.x >= 0.5 - 1e-9,
        "hard plane violated: {:?}",
        got.velocity
    );
    // Without the hard flag the min-max point would be at x = −0.4 (violation 0.6 each).
    let soft = solve_velocity(&planes[1..], 0, 2.0, &Vector3::zeros());
    assert!((soft.velocity.x + 0.4).abs() < 1e-9, "{:?}", soft.velocity);
}

#[test]
fn non_finite_input_gives_zero() {
    let planes = [Plane {
        point: Vector3::new(f64::NAN, 0.0, 0.0),
        normal: Vector3::x(),
    }];
    let got = solve_velocity(&planes, 0, 2.0, &Vector3::x());
    assert_eq!(got.velocity, Vector3::zeros());
    let a = solve_alpha(
        &[AlphaRow {
            a: f64::NAN,
            b: 0.0,
        }],
        0,
        1.0,
        2.0,
    );
    assert_eq!(a.alpha, 0.0);
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(500))]

    /// The closed-form α (interval clamp, or min-max fallback) equals clarabel's optimum.
    #[test]
    fn alpha_matches_clarabel(rows in prop::collection::vec((-1.0f64..1.0, -2.0f64..2.0), 1..20),
                              alpha0 in -3.0f64..3.0, v in 0.5f64..3.0) {
        let ar: Vec<AlphaRow> = rows.iter().map(|&(a, b)| AlphaRow { a, b }).collect();
        let got = solve_alpha(&ar, 0, alpha0, v);
        prop_assert!(got.alpha.abs() <= v + 1e-12);
        let delta = common::clarabel_alpha_min_max(&rows, v).unwrap();
        if delta < -1e-6 {
            prop_assert!(got.feasible);
            let exact = common::clarabel_alpha(&rows, alpha0, v).unwrap();
            prop_assert!((got.alpha - exact).abs() <= 1e-6, "{} vs {}", got.alpha, exact);
        } else if delta > 1e-6 {
            prop_assert!(!got.feasible);
            prop_assert!((got.max_violation - delta).abs() <= 1e-7, "δ {} vs {}", got.max_violation, delta);
        }
    }
}
