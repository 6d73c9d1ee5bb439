//! ORCA-α's rows written out from the equations, independently of `swarm_agent::orca` and
//! `orca_alpha_solve`: the oracle tests compare the implementation's α with clarabel's
//! solution of *these* rows. Equations: van den Berg et al., "Reciprocal n-body collision
//! avoidance" (2011) §IV for u and n (as RVO2-3D computes them), and the paper's
//! parametrisation v = α r with r = unit(S − d) toward the observer's own bend S.
use nalgebra::Vector3;

/// u and n of the truncated velocity obstacle of a neighbour at relative position `p`
/// (neighbour minus own) with relative velocity `v` (own minus neighbour), combined radius
/// `r`, horizon `tau`, step `dt`. None when n is undefined (exactly head-on on a cone leg).
pub fn u_and_n(
    p: &Vector3<f64>,
    v: &Vector3<f64>,
    r: f64,
    tau: f64,
    dt: f64,
) -> Option<(Vector3<f64>, Vector3<f64>)> {
    let p2 = p.norm_squared();
    if p2 <= r * r {
        // Already overlapping: leave the overlap within one step (cut-off ball at p/dt).
        let w = v - p / dt;
        let wl = w.norm();
        if wl < 1e-12 {
            return None;
        }
        let n = w / wl;
        return Some(((r / dt - wl) * n, n));
    }
    let w = v - p / tau;
    let wp = w.dot(p);
    if wp < 0.0 && wp * wp > r * r * w.norm_squared() {
        // Nearest boundary point on the cut-off ball B(p/τ, r/τ).
        let wl = w.norm();
        if wl < 1e-12 {
            return None;
        }
        let n = w / wl;
        return Some(((r / tau - wl) * n, n));
    }
    // Nearest boundary point on the cone leg: ww = v − t p with the ball B(t p, r t) tangent.
    let a = p2;
    let b = p.dot(v);
    let c = v.norm_squared() - p.cross(v).norm_squared() / (p2 - r * r);
    let disc = b * b - a * c;
    if disc < 0.0 {
        return None;
    }
    let t = (b + disc.sqrt()) / a;
    let ww = v - p * t;
    let l = ww.norm();
    if l < 1e-9 {
        return None;
    }
    let n = ww / l;
    Some(((r * t - l) * n, n))
}

/// The direction and speed the paper assigns to a drone at `d` flying to bend `s` (then the
/// goal): unit(S − d) at α0, slowed to reach S within one step rather than overshoot it.
pub fn heading(
    d: &Vector3<f64>,
    s: &Vector3<f64>,
    goal: &Vector3<f64>,
    alpha0: f64,
    dt: f64,
) -> (Vector3<f64>, f64) {
    for target in [s, goal] {
        let off = target - d;
        let l = off.norm();
        if l > 1e-9 {
            return (off / l, alpha0.min(l / dt));
        }
    }
    (Vector3::zeros(), 0.0)
}

/// The constants of every pair's row: combined radius, preferred speed α0, horizon τ, step.
#[derive(Debug, Clone, Copy)]
pub struct PairConstants {
    pub r_min: f64,
    pub alpha0: f64,
    pub tau: f64,
    pub dt: f64,
}

/// The rows `a α ≥ b` of drone k at `own` with bend `s` for neighbours at relative
/// positions `rel`: a = r_k·n, b = (v_k + u/2)·n with v_k = α0 r_k and every neighbour
/// assumed at α0 toward k's bend (the paper's intention model). None if any n is undefined.
pub fn alpha_rows(
    own: &Vector3<f64>,
    s: &Vector3<f64>,
    goal: &Vector3<f64>,
    rel: &[Vector3<f64>],
    k: &PairConstants,
) -> Option<Vec<(f64, f64)>> {
    let (r_k, speed_k) = heading(own, s, goal, k.alpha0, k.dt);
    let v_k = r_k * speed_k;
    rel.iter()
        .map(|p| {
            let (r_j, speed_j) = heading(&(own + p), s, goal, k.alpha0, k.dt);
            let (u, n) = u_and_n(p, &(v_k - r_j * speed_j), k.r_min, k.tau, k.dt)?;
            Some((r_k.dot(&n), (v_k + u * 0.5).dot(&n)))
        })
        .collect()
}
