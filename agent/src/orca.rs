//! 3-D ORCA for one pair of drones: the vector `u` (smallest change of the relative velocity
//! that reaches the boundary of the truncated velocity obstacle) and the outward normal `n`
//! (van den Berg et al.; RVO2-3D's `Agent::computeNewVelocity`, re-derived in f64).
//!
//! Conventions (RVO2-3D's): `p = p_j − p_i` (relative
//! position), `v = v_i − v_j` (relative velocity), `R` the combined radius (here `r_min`,
//! centre to centre), `τ` the time horizon, `Δt` the time step (collision case only).
//!
//! Never NaN for finite inputs: the exactly head-on case (and `w = 0` in the collision case)
//! gets a normal perpendicular to `p` chosen by a fixed rule that is odd in `p`, so
//! `n_ji = −n_ij` and `u_ji = −u_ij` hold bit for bit.
use nalgebra::Vector3;

/// Which part of the velocity-obstacle boundary the projection landed on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum OrcaCase {
    /// The cut-off sphere `B(p/τ, R/τ)`.
    Cutoff,
    /// The cone leg.
    Cone,
    /// Already overlapping (`‖p‖ ≤ R`): projection onto `B(p/Δt, R/Δt)`.
    Collision,
}

impl OrcaCase {
    /// The label used by `agent/tests/data/rvo2-3d/orca_pairs.csv`.
    pub fn label(self) -> &'static str {
        match self {
            OrcaCase::Cutoff => "cutoff",
            OrcaCase::Cone => "cone",
            OrcaCase::Collision => "collision",
        }
    }
}

/// The ORCA result for one pair.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OrcaPair {
    /// Smallest change of `v` that reaches the VO boundary, m/s.
    pub u: Vector3<f64>,
    /// Unit outward normal of the VO at that boundary point (zero only for coincident drones
    /// with zero relative velocity, where no direction can be derived from the data).
    pub n: Vector3<f64>,
    /// Branch taken.
    pub case: OrcaCase,
}

impl OrcaPair {
    /// The drone-`i` ORCA half-space with responsibility ½ around reference velocity
    /// `v_opt`: `{x : (x − (v_opt + u/2))·n ≥ 0}`.
    pub fn half_plane(&self, v_opt: &Vector3<f64>) -> crate::lp::Plane {
        crate::lp::Plane {
            point: v_opt + self.u * 0.5,
            normal: self.n,
        }
    }
}

/// A unit vector perpendicular to `p`, odd in `p` (`perp(−p) = −perp(p)` exactly): `e × p`
/// normalised, with `e` the coordinate axis of the smallest `|p_k|` (lowest index on ties;
/// the choice depends on `|p|` only, so it is the same for `p` and `−p`). Zero for `p = 0`.
pub fn antisymmetric_perpendicular(p: &Vector3<f64>) -> Vector3<f64> {
    let a = p.abs();
    let k = if a.x <= a.y && a.x <= a.z {
        0
    } else if a.y <= a.z {
        1
    } else {
        2
    };
    let mut e = Vector3::zeros();
    e[k] = 1.0;
    let c = e.cross(p);
    let l = c.norm();
    if l > 0.0 && l.is_finite() {
        c / l
    } else {
        Vector3::zeros()
    }
}

/// ORCA `u`, `n` and branch for relative position `p = p_j − p_i`, relative velocity
/// `v = v_i − v_j`, combined radius `combined_radius_m`, horizon `tau_s` and step `dt_s`.
///
/// Inputs are assumed finite with `tau_s, dt_s > 0`; the result is finite for every such
/// input. `u·n > 0` exactly when `v` is inside the VO.
pub fn orca_pair(
    p: &Vector3<f64>,
    v: &Vector3<f64>,
    combined_radius_m: f64,
    tau_s: f64,
    dt_s: f64,
) -> OrcaPair {
    let r = combined_radius_m;
    let dist_sq = p.norm_squared();
    let r_sq = r * r;
    if dist_sq > r_sq {
        let inv_tau = 1.0 / tau_s;
        let w = v - p * inv_tau;
        let w_len_sq = w.norm_squared();
        let dot = w.dot(p);
        if dot < 0.0 && dot * dot > r_sq * w_len_sq {
            // Cut-off sphere (w ≠ 0 here since dot < 0).
            let w_len = w_len_sq.sqrt();
            let n = w / w_len;
            return OrcaPair {
                u: n * (r * inv_tau - w_len),
                n,
                case: OrcaCase::Cutoff,
            };
        }
        // Cone leg.
        let a = dist_sq;
        let b = p.dot(v);
        // Guard a − R² → 0 (almost touching); the collision branch takes a − R² ≤ 0.
        let den = (a - r_sq).max(1e-12 * a);
        let c = v.norm_squared() - p.cross(v).norm_squared() / den;
        let disc = (b * b - a * c).max(0.0);
        let t = (b + disc.sqrt()) / a;
        let ww = v - p * t;
        let ww_len = ww.norm();
        let scale = v.norm() + t.abs() * a.sqrt();
        let n = if ww_len > 1e-12 * scale && ww_len.is_finite() {
            ww / ww_len
        } else {
            // Exactly (or numerically) head-on: any normal ⟂ p is a boundary normal.
            antisymmetric_perpendicular(p)
        };
        let ww_len = if n == Vector3::zeros() { 0.0 } else { ww_len };
        let u = n * (r * t - ww_len);
        return OrcaPair {
            u: finite_or_zero(u),
            n,
            case: OrcaCase::Cone,
        };
    }
    // Collision: remove the overlap within one step.
    let inv_dt = 1.0 / dt_s;
    let w = v - p * inv_dt;
    let w_len = w.norm();
    let n = if w_len > 0.0 && w_len.is_finite() {
        w / w_len
    } else {
        antisymmetric_perpendicular(p)
    };
    let u = if n == Vector3::zeros() {
        Vector3::zeros()
    } else {
        n * (r * inv_dt - w_len)
    };
    OrcaPair {
        u: finite_or_zero(u),
        n,
        case: OrcaCase::Collision,
    }
}

fn finite_or_zero(v: Vector3<f64>) -> Vector3<f64> {
    if v.iter().all(|x| x.is_finite()) {
        v
    } else {
        Vector3::zeros()
    }
}

/// Closest approach of two drones over `[0, τ]` when their relative velocity is `v`
/// (`p = p_j − p_i`, `v = v_i − v_j`): `min_t ‖p − t v‖`. Used by tests and the docs.
pub fn closest_approach(p: &Vector3<f64>, v: &Vector3<f64>, tau_s: f64) -> f64 {
    let vv = v.norm_squared();
    let t = if vv > 0.0 {
        (p.dot(v) / vv).clamp(0.0, tau_s)
    } else {
        0.0
    };
    (p - v * t).norm()
}
