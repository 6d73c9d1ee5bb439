//! The small linear programs of ORCA, in f64.
//!
//! * [`solve_velocity`]: RVO2-3D's incremental LP (`linearProgram1..3`) — the point of
//!   `{‖x‖ ≤ r} ∩ half-spaces` closest to a preferred velocity — and its fallback
//!   (`linearProgram4`), the point of the ball that minimises the largest violation. Unlike
//!   RVO2-3D, the first `num_hard` planes can be kept hard in the fallback (obstacles, as in
//!   RVO2-2D).
//! * [`solve_alpha`]: the 1-D LP of ORCA-α (`a_k α ≥ b_k`, `|α| ≤ v_max`, `min |α − α0|`) in
//!   closed form, with the min-max-violation fallback.
//!
//! Plane order is the processing order (it matters at rounding level, as in RVO2-3D). No
//! allocation on the feasible path of [`solve_alpha`]; [`solve_velocity`] allocates only in
//! the fallback.
use nalgebra::Vector3;

/// A half-space `{x : (x − point)·normal ≥ 0}` (`normal` unit length, or zero = no constraint).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Plane {
    /// A point on the boundary.
    pub point: Vector3<f64>,
    /// Unit normal pointing into the permitted side.
    pub normal: Vector3<f64>,
}

impl Plane {
    /// How much `x` violates the plane (`> 0` = outside).
    #[inline]
    pub fn violation(&self, x: &Vector3<f64>) -> f64 {
        self.normal.dot(&(self.point - x))
    }
}

/// Parallelism threshold on squared sines (RVO2-3D's `RVO_EPSILON`).
const EPS: f64 = 1e-5;
/// Threshold on the α coefficient below which a row is treated as constant.
const ALPHA_EPS: f64 = 1e-12;

/// Result of [`solve_velocity`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VelocitySolution {
    /// The new velocity (always finite, `‖v‖ ≤ max_speed` up to rounding).
    pub velocity: Vector3<f64>,
    /// True when the planes had no common point in the ball and the fallback was used.
    pub infeasible: bool,
    /// Largest violation over all planes at `velocity` (≤ 0 when feasible).
    pub max_violation: f64,
    /// True when even the hard planes were mutually infeasible (all were treated as soft).
    pub hard_infeasible: bool,
}

struct Line {
    dir: Vector3<f64>,
    point: Vector3<f64>,
}

fn lp1(
    planes: &[Plane],
    plane_no: usize,
    line: &Line,
    radius: f64,
    opt: &Vector3<f64>,
    dir_opt: bool,
) -> Option<Vector3<f64>> {
    let dot = line.point.dot(&line.dir);
    let disc = dot * dot + radius * radius - line.point.norm_squared();
    if disc < 0.0 {
        return None;
    }
    let sq = disc.sqrt();
    let mut t_left = -dot - sq;
    let mut t_right = -dot + sq;
    for plane in &planes[..plane_no] {
        let num = (plane.point - line.point).dot(&plane.normal);
        let den = line.dir.dot(&plane.normal);
        if den * den <= EPS {
            if num > 0.0 {
                return None;
            }
            continue;
        }
        let t = num / den;
        if den >= 0.0 {
            t_left = t_left.max(t);
        } else {
            t_right = t_right.min(t);
        }
        if t_left > t_right {
            return None;
        }
    }
    Some(if dir_opt {
        if opt.dot(&line.dir) > 0.0 {
            line.point + line.dir * t_right
        } else {
            line.point + line.dir * t_left
        }
    } else {
        let t = line.dir.dot(&(opt - line.point));
        line.point + line.dir * t.clamp(t_left, t_right)
    })
}

fn lp2(
    planes: &[Plane],
    plane_no: usize,
    radius: f64,
    opt: &Vector3<f64>,
    dir_opt: bool,
) -> Option<Vector3<f64>> {
    let pk = &planes[plane_no];
    let plane_dist = pk.point.dot(&pk.normal);
    let plane_dist_sq = plane_dist * plane_dist;
    let radius_sq = radius * radius;
    if plane_dist_sq > radius_sq {
        return None;
    }
    let plane_radius_sq = radius_sq - plane_dist_sq;
    let centre = pk.normal * plane_dist;
    let mut result = if dir_opt {
        let plane_opt = opt - pk.normal * opt.dot(&pk.normal);
        let len_sq = plane_opt.norm_squared();
        if len_sq <= EPS {
            centre
        } else {
            centre + plane_opt * (plane_radius_sq / len_sq).sqrt()
        }
    } else {
        let r = opt + pk.normal * (pk.point - opt).dot(&pk.normal);
        if r.norm_squared() > radius_sq {
            let to = r - centre;
            let l = to.norm_squared();
            if l > 0.0 {
                centre + to * (plane_radius_sq / l).sqrt()
            } else {
                centre
            }
        } else {
            r
        }
    };
    for i in 0..plane_no {
        let pi = &planes[i];
        if pi.violation(&result) > 0.0 {
            let cross = pi.normal.cross(&pk.normal);
            if cross.norm_squared() <= EPS {
                // Parallel: plane i excludes plane k entirely (given the violation).
                return None;
            }
            let dir = cross.normalize();
            let line_normal = dir.cross(&pk.normal);
            let point = pk.point
                + line_normal
                    * ((pi.point - pk.point).dot(&pi.normal) / line_normal.dot(&pi.normal));
            result = lp1(planes, i, &Line { dir, point }, radius, opt, dir_opt)?;
        }
    }
    Some(result)
}

/// RVO2-3D's `linearProgram3`: returns `(number of planes processed, result)`; fewer than
/// `planes.len()` means plane `k` could not be satisfied (result = best before it).
fn lp3(planes: &[Plane], radius: f64, opt: &Vector3<f64>, dir_opt: bool) -> (usize, Vector3<f64>) {
    let mut result = if dir_opt {
        opt * radius
    } else if opt.norm_squared() > radius * radius {
        opt.normalize() * radius
    } else {
        *opt
    };
    for k in 0..planes.len() {
        if planes[k].violation(&result) > 0.0 {
            match lp2(planes, k, radius, opt, dir_opt) {
                Some(r) => result = r,
                None => return (k, result),
            }
        }
    }
    (planes.len(), result)
}

/// `linearProgram4` with the first `num_hard` planes kept hard: from `begin`, for every soft
/// plane violated more than the current worst, push as far into it as possible within the
/// bisectors of the earlier soft planes.
fn lp4(planes: &[Plane], num_hard: usize, begin: usize, radius: f64, result: &mut Vector3<f64>) {
    let mut distance = 0.0f64;
    let mut proj: Vec<Plane> = Vec::with_capacity(planes.len());
    for i in begin.max(num_hard)..planes.len() {
        let pi = planes[i];
        if pi.violation(result) > distance {
            proj.clear();
            proj.extend_from_slice(&planes[..num_hard]);
            for pj in &planes[num_hard..i] {
                let cross = pj.normal.cross(&pi.normal);
                let point = if cross.norm_squared() <= EPS {
                    if pi.normal.dot(&pj.normal) > 0.0 {
                        // Same direction: plane j is implied by plane i's shift.
                        continue;
                    }
                    (pi.point + pj.point) * 0.5
                } else {
                    let line_normal = cross.cross(&pi.normal);
                    pi.point
                        + line_normal
                            * ((pj.point - pi.point).dot(&pj.normal) / line_normal.dot(&pj.normal))
                };
                let d = pj.normal - pi.normal;
                let l = d.norm();
                if l <= 0.0 {
                    continue;
                }
                proj.push(Plane {
                    point,
                    normal: d / l,
                });
            }
            let temp = *result;
            let (done, r) = lp3(&proj, radius, &pi.normal, true);
            // A failure here is rounding (the current result is feasible by construction):
            // keep the previous result, as RVO2 does.
            *result = if done < proj.len() { temp } else { r };
            distance = pi.violation(result);
        }
    }
}

fn max_violation(planes: &[Plane], x: &Vector3<f64>) -> f64 {
    planes
        .iter()
        .map(|p| p.violation(x))
        .fold(f64::NEG_INFINITY, f64::max)
}

/// Minimises `‖x − pref‖` over `{‖x‖ ≤ max_speed}` ∩ all planes (LP1–LP3). When that is
/// empty, returns a point of the ball minimising the largest violation of the soft planes
/// (`planes[num_hard..]`) subject to the hard ones (`planes[..num_hard]`); if the hard
/// planes alone are infeasible, of all planes (LP4). Never panics; the result is finite
/// for finite inputs (non-finite inputs give zero velocity, flagged infeasible).
pub fn solve_velocity(
    planes: &[Plane],
    num_hard: usize,
    max_speed: f64,
    pref: &Vector3<f64>,
) -> VelocitySolution {
    let num_hard = num_hard.min(planes.len());
    let finite_in = pref.iter().all(|x| x.is_finite())
        && max_speed.is_finite()
        && planes
            .iter()
            .all(|p| p.point.iter().chain(p.normal.iter()).all(|x| x.is_finite()));
    if !finite_in {
        return VelocitySolution {
            velocity: Vector3::zeros(),
            infeasible: true,
            max_violation: f64::INFINITY,
            hard_infeasible: false,
        };
    }
    let radius = max_speed.max(0.0);
    let (done, mut v) = lp3(planes, radius, pref, false);
    let mut infeasible = false;
    let mut hard_infeasible = false;
    if done < planes.len() {
        infeasible = true;
        if done < num_hard {
            // Hard planes conflict: is the hard set alone feasible?
            let (hd, hv) = lp3(&planes[..num_hard], radius, pref, false);
            if hd < num_hard {
                hard_infeasible = true;
                v = hv;
                lp4(planes, 0, hd, radius, &mut v);
            } else {
                v = hv;
                lp4(planes, num_hard, num_hard, radius, &mut v);
            }
        } else {
            lp4(planes, num_hard, done, radius, &mut v);
        }
    }
    if !v.iter().all(|x| x.is_finite()) {
        v = Vector3::zeros();
    }
    VelocitySolution {
        velocity: v,
        infeasible,
        max_violation: max_violation(planes, &v),
        hard_infeasible,
    }
}

/// One constraint `a·α ≥ b` of the 1-D LP.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AlphaRow {
    /// Coefficient (`r·n`).
    pub a: f64,
    /// Right-hand side.
    pub b: f64,
}

/// Result of [`solve_alpha`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AlphaSolution {
    /// The speed along the own direction, `|α| ≤ v_max`.
    pub alpha: f64,
    /// False when the interval was empty and the min-max-violation fallback was used.
    pub feasible: bool,
    /// Largest violation `max_k (b_k − a_k α)` over the soft rows at `alpha` (≤ 0 when
    /// feasible; the minimum possible value otherwise).
    pub max_violation: f64,
    /// True when the hard rows alone were infeasible (all rows were then treated as soft).
    pub hard_infeasible: bool,
}

/// Feasible interval `[lo, hi]` of `{α : a α ≥ b − shift}` intersected with `[lo, hi]`.
fn interval(rows: &[AlphaRow], shift: f64, mut lo: f64, mut hi: f64) -> (f64, f64) {
    for r in rows {
        let b = r.b - shift;
        if r.a > ALPHA_EPS {
            lo = lo.max(b / r.a);
        } else if r.a < -ALPHA_EPS {
            hi = hi.min(b / r.a);
        } else if b > 1e-9 {
            return (1.0, -1.0);
        }
    }
    (lo, hi)
}

fn worst(rows: &[AlphaRow], alpha: f64) -> f64 {
    rows.iter()
        .map(|r| r.b - r.a * alpha)
        .fold(f64::NEG_INFINITY, f64::max)
}

fn finite_or_zero(x: f64) -> f64 {
    if x.is_finite() {
        x
    } else {
        0.0
    }
}

/// Minimises `max_k (b_k − a_k α)` over `[lo, hi]` (convex, piecewise linear): bisection on
/// the sign of (decreasing part − increasing part), which crosses at the minimiser.
fn min_max_violation(rows: &[AlphaRow], lo: f64, hi: f64) -> f64 {
    let dec = |x: f64| {
        rows.iter()
            .filter(|r| r.a > 0.0)
            .map(|r| r.b - r.a * x)
            .fold(f64::NEG_INFINITY, f64::max)
    };
    let inc = |x: f64| {
        rows.iter()
            .filter(|r| r.a <= 0.0)
            .map(|r| r.b - r.a * x)
            .fold(f64::NEG_INFINITY, f64::max)
    };
    if dec(hi) >= inc(hi) {
        return worst(rows, hi);
    }
    if dec(lo) <= inc(lo) {
        return worst(rows, lo);
    }
    let (mut l, mut h) = (lo, hi);
    for _ in 0..200 {
        let m = 0.5 * (l + h);
        if m <= l || m >= h {
            break;
        }
        if dec(m) > inc(m) {
            l = m;
        } else {
            h = m;
        }
    }
    worst(rows, l).min(worst(rows, h))
}

/// The 1-D LP of ORCA-α: `min |α − alpha_pref|` s.t. `a_k α ≥ b_k` for every row and
/// `|α| ≤ v_max`, in closed form (interval clamp). When the interval is empty: the `α` with
/// the smallest largest violation of the soft rows (`rows[num_hard..]`) within the interval
/// of the hard ones, and among those the one closest to `alpha_pref`. If the hard rows
/// alone are empty, every row is treated as soft.
pub fn solve_alpha(
    rows: &[AlphaRow],
    num_hard: usize,
    alpha_pref: f64,
    v_max: f64,
) -> AlphaSolution {
    let num_hard = num_hard.min(rows.len());
    let v_max = if v_max.is_finite() {
        v_max.max(0.0)
    } else {
        0.0
    };
    let alpha_pref = if alpha_pref.is_finite() {
        alpha_pref
    } else {
        0.0
    };
    if rows.iter().any(|r| !r.a.is_finite() || !r.b.is_finite()) {
        return AlphaSolution {
            alpha: 0.0,
            feasible: false,
            max_violation: f64::INFINITY,
            hard_infeasible: false,
        };
    }
    let (lo, hi) = interval(rows, 0.0, -v_max, v_max);
    if lo <= hi {
        let alpha = alpha_pref.clamp(lo, hi);
        return AlphaSolution {
            alpha,
            feasible: true,
            max_violation: finite_or_zero(worst(rows, alpha)),
            hard_infeasible: false,
        };
    }
    let (mut hlo, mut hhi) = interval(&rows[..num_hard], 0.0, -v_max, v_max);
    let mut soft = &rows[num_hard..];
    let mut hard = &rows[..num_hard];
    let mut hard_infeasible = false;
    if hlo > hhi {
        hard_infeasible = true;
        soft = rows;
        hard = &rows[..0];
        hlo = -v_max;
        hhi = v_max;
    }
    let delta = min_max_violation(soft, hlo, hhi);
    // The arg-min set: every soft row shifted by δ* (plus rounding room).
    let tol = 1e-12 * (1.0 + delta.abs());
    let (mut slo, mut shi) = interval(soft, delta + tol, hlo, hhi);
    let (h2lo, h2hi) = interval(hard, 0.0, slo, shi);
    slo = h2lo;
    shi = h2hi;
    let alpha = if slo <= shi {
        alpha_pref.clamp(slo, shi)
    } else {
        0.5 * (slo + shi)
    };
    let alpha = if alpha.is_finite() {
        alpha.clamp(-v_max, v_max)
    } else {
        0.0
    };
    AlphaSolution {
        alpha,
        feasible: false,
        max_violation: finite_or_zero(worst(soft, alpha)),
        hard_infeasible,
    }
}
