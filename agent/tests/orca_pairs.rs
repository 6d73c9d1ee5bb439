//! `orca::orca_pair` against RVO2-3D's planes (`agent/tests/data/rvo2-3d/orca_pairs.csv`), with the
//! tolerances of `agent/tests/data/rvo2-3d/README.md`, plus antisymmetry and the VO-boundary property.
use crate::common;

use nalgebra::Vector3;
use proptest::prelude::*;
use swarm_agent::orca::{closest_approach, orca_pair, OrcaCase};

fn col(header: &[String], name: &str) -> usize {
    header
        .iter()
        .position(|h| h == name)
        .unwrap_or_else(|| panic!("column {name} missing"))
}

fn v3(row: &[String], i: usize) -> Vector3<f64> {
    let f = |k: usize| -> f64 {
        // The file holds f32 values printed with 9 digits: parse as f32 for the exact bits.
        row[k].parse::<f32>().expect("number") as f64
    };
    Vector3::new(f(i), f(i + 1), f(i + 2))
}

#[test]
fn matches_rvo2_3d_reference_pairs() {
    let (h, rows) = common::read_csv("orca_pairs.csv");
    assert_eq!(rows.len(), 9000, "orca_pairs.csv should hold 9000 rows");
    let (ci, pi, vi, ri, ti, di, vii, ui, ni, qi) = (
        col(&h, "case"),
        col(&h, "px"),
        col(&h, "vx"),
        col(&h, "R"),
        col(&h, "tau"),
        col(&h, "dt"),
        col(&h, "vix"),
        col(&h, "ux"),
        col(&h, "nx"),
        col(&h, "qx"),
    );
    let mut worst = [(0.0f64, 0.0f64, 0.0f64); 3];
    let mut counts = [0usize; 3];
    for (line, row) in rows.iter().enumerate() {
        let p = v3(row, pi);
        let v = v3(row, vi);
        let r: f64 = row[ri].parse::<f32>().unwrap() as f64;
        let tau: f64 = row[ti].parse::<f32>().unwrap() as f64;
        let dt: f64 = row[di].parse::<f32>().unwrap() as f64;
        let v_i = v3(row, vii);
        let (u_ref, n_ref, q_ref) = (v3(row, ui), v3(row, ni), v3(row, qi));
        let got = orca_pair(&p, &v, r, tau, dt);
        assert_eq!(got.case.label(), row[ci], "row {line}: case label");
        let q = got.half_plane(&v_i).point;
        let du = (got.u - u_ref).amax();
        let dn = (got.n - n_ref).amax();
        let dq = (q - q_ref).amax();
        let k = match got.case {
            OrcaCase::Cutoff => 0,
            OrcaCase::Cone => 1,
            OrcaCase::Collision => 2,
        };
        counts[k] += 1;
        worst[k] = (worst[k].0.max(du), worst[k].1.max(dn), worst[k].2.max(dq));
        match got.case {
            OrcaCase::Cutoff | OrcaCase::Collision => {
                assert!(
                    du <= 1e-4 && dn <= 1e-4 && dq <= 1e-4,
                    "row {line} ({}): du {du:e} dn {dn:e} dq {dq:e}",
                    row[ci]
                );
            }
            OrcaCase::Cone => {
                // README: 1e-3 on u and q, 2e-3 on n (or the per-row 1/s² bound).
                let s = p.cross(&v).norm() / (p.norm() * v.norm());
                let tol_n = (1e-5 + 1e-5 / (s * s)).max(2e-3);
                let tol_u = (1e-5 + 4e-6 * v.norm().max(1.0) / (s * s)).max(1e-3);
                assert!(
                    du <= tol_u && dq <= tol_u && dn <= tol_n,
                    "row {line} (cone, s = {s}): du {du:e} dn {dn:e} dq {dq:e}"
                );
            }
        }
    }
    assert_eq!(counts, [3000, 3000, 3000]);
    eprintln!("max |Δ| (u, n, q) per case cutoff/cone/collision: {worst:?}");
}

#[test]
fn exactly_head_on_is_finite_and_antisymmetric() {
    for (p, v) in [
        (Vector3::new(5.0, 0.0, 0.0), Vector3::new(3.0, 0.0, 0.0)),
        (Vector3::new(0.0, 0.0, -4.0), Vector3::new(0.0, 0.0, -2.5)),
        (Vector3::new(1.0, 1.0, 1.0), Vector3::new(2.0, 2.0, 2.0)),
        (Vector3::new(0.3, 0.0, 0.0), Vector3::new(1.0, 0.0, 0.0)), // collision, along p
        (Vector3::new(0.3, 0.0, 0.0), Vector3::new(3.0, 0.0, 0.0)), // collision, w = 0 at dt 0.1
    ] {
        let a = orca_pair(&p, &v, 1.0, 3.0, 0.1);
        let b = orca_pair(&-p, &-v, 1.0, 3.0, 0.1);
        assert!(a.u.iter().chain(a.n.iter()).all(|x| x.is_finite()), "{a:?}");
        assert!((a.n.norm() - 1.0).abs() < 1e-12, "unit normal {a:?}");
        assert_eq!(a.n, -b.n);
        assert_eq!(a.u, -b.u);
        assert_eq!(a.case, b.case);
    }
    // Head-on inside the cone: the normal is perpendicular to p and u = R t n.
    let a = orca_pair(
        &Vector3::new(5.0, 0.0, 0.0),
        &Vector3::new(3.0, 0.0, 0.0),
        1.0,
        3.0,
        0.1,
    );
    assert_eq!(a.case, OrcaCase::Cone);
    assert!(a.n.x.abs() < 1e-15);
    assert!((a.u.norm() - 1.0 * 3.0 / 5.0).abs() < 1e-12);
}

fn vec3(range: f64) -> impl Strategy<Value = Vector3<f64>> {
    (-range..range, -range..range, -range..range).prop_map(|(x, y, z)| Vector3::new(x, y, z))
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(2000))]

    /// n_ji = −n_ij and u_ji = −u_ij, bit for bit, in every branch.
    #[test]
    fn antisymmetric(p in vec3(20.0), v in vec3(6.0), r in 0.1f64..2.0, tau in 0.5f64..10.0,
                     dt in 0.05f64..0.25) {
        let a = orca_pair(&p, &v, r, tau, dt);
        let b = orca_pair(&-p, &-v, r, tau, dt);
        prop_assert_eq!(a.n, -b.n);
        prop_assert_eq!(a.u, -b.u);
        prop_assert_eq!(a.case, b.case);
        prop_assert!(a.u.iter().chain(a.n.iter()).all(|x| x.is_finite()));
    }

    /// After applying u, the relative velocity is on the boundary of VO^τ: its closest
    /// approach within τ is exactly R (cone leg or cut-off sphere).
    #[test]
    fn u_lands_on_vo_boundary(dir in vec3(1.0), dist in 1.05f64..20.0, v in vec3(6.0),
                              r in 0.1f64..2.0, tau in 0.5f64..10.0) {
        prop_assume!(dir.norm() > 0.1);
        let p = dir.normalize() * dist * r;
        let pair = orca_pair(&p, &v, r, tau, 0.1);
        prop_assume!(pair.case != OrcaCase::Collision);
        let moved = v + pair.u;
        let d = closest_approach(&p, &moved, tau);
        prop_assert!((d - r).abs() <= 1e-7 * (1.0 + p.norm()),
            "closest approach {} vs R {} ({:?})", d, r, pair.case);
        // Inside ⇔ u·n > 0.
        let inside = closest_approach(&p, &v, tau) < r;
        if (closest_approach(&p, &v, tau) - r).abs() > 1e-9 {
            prop_assert_eq!(inside, pair.u.dot(&pair.n) > 0.0);
        }
        // Moving a bit further along n leaves the VO.
        let out = moved + pair.n * 1e-6;
        prop_assert!(closest_approach(&p, &out, tau) >= r - 1e-9);
    }
}
