//! SQP refinement of a path with k bends `D → S1 → … → Sk → G` over all bend points at once
//! (the k-bend generalisation of [`super::refine`]): minimise the summed leg lengths subject
//! to every leg keeping clearance `c` from the obstacles and every bend keeping `c_arena`
//! from the arena faces. The same method as the one-bend refinement: witness-point
//! gradients, the Lagrangian's Hessian with finite-difference constraint curvature, an
//! active-set QP over the near-active rows, a trust region, a second-order correction, and
//! only feasible iterates accepted.
use nalgebra::{DMatrix, DVector, Matrix3, Vector3};
use swarm_geometry::ObstacleField;
use swarm_protocol::model::Arena;

use super::{arena_clearance, PlanWork};

/// Obstacles within `c + ROW_BAND_M` of a leg get a constraint row (farther ones cannot
/// become active within a trust-region step of the refinement's usual size).
const ROW_BAND_M: f64 = 2.0;
/// Most rows the QP enumerates (the lowest values first): 2^8 active sets.
const MAX_QP_ROWS: usize = 8;

/// Key of a constraint row: leg `j` against obstacle `k`, or the arena at bend `i`.
fn leg_key(j: usize, k: usize) -> u64 {
    ((j as u64) << 32) | k as u64
}
fn arena_key(i: usize) -> u64 {
    (1u64 << 63) | i as u64
}

/// One constraint `g ≥ 0` and its gradient with respect to the stacked bends (3k).
#[derive(Debug, Clone)]
pub(super) struct Row {
    key: u64,
    g: f64,
    grad: DVector<f64>,
    leg: bool,
}

/// A k-bend path evaluated: length and constraint rows (one per leg and nearby obstacle —
/// a middle leg touches two obstacles at the optimum, so one nearest-obstacle row per leg
/// would be non-smooth — and one per bend for the arena).
#[derive(Debug, Clone)]
pub(super) struct PathEval {
    /// The bends in flight order.
    pub(super) bends: Vec<Vector3<f64>>,
    /// Summed leg lengths, metres.
    pub(super) length: f64,
    rows: Vec<Row>,
}

impl PathEval {
    pub(super) fn feasible(&self) -> bool {
        self.rows.iter().all(|r| r.g >= 0.0)
    }

    /// A lower bound of every leg's clearance beyond `c`, metres.
    pub(super) fn leg_margin(&self) -> f64 {
        self.rows
            .iter()
            .filter(|r| r.leg)
            .map(|r| r.g)
            .fold(ROW_BAND_M, f64::min)
    }
}

/// Search context of one k-bend call.
pub(super) struct PathCtx<'a> {
    pub(super) field: &'a ObstacleField,
    pub(super) arena: &'a Arena,
    pub(super) d: Vector3<f64>,
    pub(super) goal: Vector3<f64>,
    /// Obstacle clearance required of the legs.
    pub(super) c: f64,
    /// Arena margin required of the bends.
    pub(super) c_arena: f64,
    pub(super) work: PlanWork,
}

/// The path's vertices `D, S1, …, Sk, G`.
fn vertices(d: &Vector3<f64>, bends: &[Vector3<f64>], g: &Vector3<f64>) -> Vec<Vector3<f64>> {
    let mut v = Vec::with_capacity(bends.len() + 2);
    v.push(*d);
    v.extend_from_slice(bends);
    v.push(*g);
    v
}

/// Summed leg lengths of `D → bends → G`.
pub(super) fn path_length(d: &Vector3<f64>, bends: &[Vector3<f64>], g: &Vector3<f64>) -> f64 {
    vertices(d, bends, g)
        .windows(2)
        .map(|w| (w[1] - w[0]).norm())
        .sum()
}

fn finite_big(x: f64) -> f64 {
    if x.is_nan() {
        -1.0
    } else {
        x.min(1e12)
    }
}

impl PathCtx<'_> {
    /// Evaluates the path `D → bends → G`.
    pub(super) fn eval(&mut self, bends: &[Vector3<f64>]) -> PathEval {
        let k = bends.len();
        let n = 3 * k;
        let verts = vertices(&self.d, bends, &self.goal);
        let mut rows = Vec::new();
        let field = self.field;
        for j in 0..=k {
            let (a, b) = (verts[j], verts[j + 1]);
            self.work.clearance_queries += 1;
            for obstacle in field.candidates_near_segment(&a, &b, self.c + ROW_BAND_M) {
                let Some(sc) = field.segment_clearance_to(obstacle, &a, &b) else {
                    continue;
                };
                let mut gr = DVector::zeros(n);
                if sc.distance_m > 0.0 {
                    let m = (sc.point_on_segment_m - sc.point_on_obstacle_m) / sc.distance_m;
                    let ab = b - a;
                    let l2 = ab.norm_squared();
                    let t = if l2 > 0.0 {
                        ((sc.point_on_segment_m - a).dot(&ab) / l2).clamp(0.0, 1.0)
                    } else {
                        0.0
                    };
                    // Vertex j is bend j − 1, vertex j + 1 is bend j (when they are bends).
                    if j >= 1 {
                        gr.fixed_rows_mut::<3>(3 * (j - 1))
                            .copy_from(&(m * (1.0 - t)));
                    }
                    if j < k {
                        gr.fixed_rows_mut::<3>(3 * j).copy_from(&(m * t));
                    }
                }
                rows.push(Row {
                    key: leg_key(j, obstacle),
                    g: finite_big(sc.distance_m - self.c),
                    grad: gr,
                    leg: true,
                });
            }
        }
        for (i, s) in bends.iter().enumerate() {
            let (ca, ga) = arena_clearance(self.arena, s);
            let mut gr = DVector::zeros(n);
            gr.fixed_rows_mut::<3>(3 * i).copy_from(&ga);
            rows.push(Row {
                key: arena_key(i),
                g: finite_big(ca - self.c_arena),
                grad: gr,
                leg: false,
            });
        }
        PathEval {
            bends: bends.to_vec(),
            length: path_length(&self.d, bends, &self.goal),
            rows,
        }
    }
}

/// `min ½δᵀHδ + fᵀδ` s.t. `a_jᵀδ + g_j ≥ 0` by active-set enumeration (few rows).
fn small_qp(
    hinv: &DMatrix<f64>,
    h: &DMatrix<f64>,
    f: &DVector<f64>,
    rows: &[(DVector<f64>, f64)],
) -> Option<(DVector<f64>, Vec<f64>)> {
    let m = rows.len().min(MAX_QP_ROWS);
    let hinv_a: Vec<DVector<f64>> = rows.iter().map(|(a, _)| hinv * a).collect();
    let hinv_f = hinv * f;
    let mut best: Option<(f64, DVector<f64>, Vec<f64>)> = None;
    for mask in 0u32..(1 << m) {
        let act: Vec<usize> = (0..m).filter(|j| mask & (1 << j) != 0).collect();
        let k = act.len();
        let mut lam = vec![0.0f64; rows.len()];
        let delta = if k == 0 {
            -&hinv_f
        } else {
            // A H⁻¹ Aᵀ λ = A H⁻¹ f − g.
            let mut mm = DMatrix::<f64>::zeros(k, k);
            let mut rhs = DVector::<f64>::zeros(k);
            for (r, &i) in act.iter().enumerate() {
                for (c, &j) in act.iter().enumerate() {
                    mm[(r, c)] = rows[j].0.dot(&hinv_a[i]);
                }
                rhs[r] = hinv_a[i].dot(f) - rows[i].1;
            }
            let Some(lambda) = mm.lu().solve(&rhs) else {
                continue;
            };
            if lambda.iter().any(|&l| l < -1e-12 || !l.is_finite()) {
                continue;
            }
            let mut d = -&hinv_f;
            for (r, &i) in act.iter().enumerate() {
                d += &hinv_a[i] * lambda[r];
                lam[i] = lambda[r];
            }
            d
        };
        // Active rows hold by construction; the others must hold up to rounding.
        let dn = delta.norm();
        let ok = rows.iter().enumerate().all(|(j, (a, g))| {
            act.contains(&j) || a.dot(&delta) + g >= -1e-12 * (1.0 + g.abs() + a.norm() * dn)
        });
        if ok && delta.iter().all(|x| x.is_finite()) {
            let obj = 0.5 * delta.dot(&(h * &delta)) + f.dot(&delta);
            if best.as_ref().is_none_or(|(o, _, _)| obj < *o) {
                best = Some((obj, delta, lam));
            }
        }
    }
    best.map(|(_, d, l)| (d, l))
}

/// The summed length's gradient and Hessian with respect to the stacked bends.
fn length_derivatives(
    d: &Vector3<f64>,
    bends: &[Vector3<f64>],
    g: &Vector3<f64>,
) -> Option<(DVector<f64>, DMatrix<f64>)> {
    let k = bends.len();
    let verts = vertices(d, bends, g);
    let mut grad = DVector::zeros(3 * k);
    let mut hess = DMatrix::zeros(3 * k, 3 * k);
    for j in 0..=k {
        let e = verts[j + 1] - verts[j];
        let l = e.norm();
        if l < 1e-12 {
            return None;
        }
        let u = e / l;
        let block = (Matrix3::identity() - u * u.transpose()) / l;
        // Leg j runs from vertex j (bend j − 1) to vertex j + 1 (bend j).
        let from = (j >= 1).then(|| 3 * (j - 1));
        let to = (j < k).then(|| 3 * j);
        if let Some(a) = from {
            let mut r = grad.fixed_rows_mut::<3>(a);
            r -= u;
            let mut b = hess.fixed_view_mut::<3, 3>(a, a);
            b += block;
        }
        if let Some(b) = to {
            let mut r = grad.fixed_rows_mut::<3>(b);
            r += u;
            let mut m = hess.fixed_view_mut::<3, 3>(b, b);
            m += block;
        }
        if let (Some(a), Some(b)) = (from, to) {
            let mut m = hess.fixed_view_mut::<3, 3>(a, b);
            m -= block;
            let mut m = hess.fixed_view_mut::<3, 3>(b, a);
            m -= block;
        }
    }
    Some((grad, hess))
}

/// `Σ λ_j ∇²g_j` by forward differences of the analytic gradients (rows with `λ_j > 0`,
/// matched by key).
fn constraint_curvature(
    ctx: &mut PathCtx<'_>,
    cur: &PathEval,
    lambda: &[(u64, f64)],
) -> DMatrix<f64> {
    let n = 3 * cur.bends.len();
    let mut total = DMatrix::zeros(n, n);
    let active: Vec<(u64, f64)> = lambda.iter().copied().filter(|&(_, l)| l > 0.0).collect();
    if active.is_empty() {
        return total;
    }
    let scale = cur.bends.iter().fold(1.0f64, |m, b| m.max(b.norm()));
    let h = 1e-7 * scale;
    let base: Vec<Option<&Row>> = active
        .iter()
        .map(|(key, _)| cur.rows.iter().find(|r| r.key == *key))
        .collect();
    let mut cols: Vec<DMatrix<f64>> = active.iter().map(|_| DMatrix::zeros(n, n)).collect();
    for col in 0..n {
        let mut bends = cur.bends.clone();
        bends[col / 3][col % 3] += h;
        let e = ctx.eval(&bends);
        for ((m, (key, _)), b) in cols.iter_mut().zip(&active).zip(&base) {
            if let (Some(b), Some(r)) = (b, e.rows.iter().find(|r| r.key == *key)) {
                let diff = (&r.grad - &b.grad) / h;
                m.set_column(col, &diff);
            }
        }
    }
    for (m, &(_, l)) in cols.iter().zip(&active) {
        total += (m + m.transpose()) * (0.5 * l);
    }
    total
}

/// The symmetric matrix with its eigenvalues clamped to at least `floor`.
fn positive_definite(m: &DMatrix<f64>, floor: f64) -> DMatrix<f64> {
    let n = m.nrows();
    let eig = m.clone().symmetric_eigen();
    let mut d = eig.eigenvalues;
    for x in d.iter_mut() {
        if x.is_nan() || *x < floor {
            *x = floor;
        }
    }
    let q = eig.eigenvectors;
    let r = &q * DMatrix::from_diagonal(&d) * q.transpose();
    if r.iter().all(|x| x.is_finite()) {
        r
    } else {
        DMatrix::identity(n, n) * floor.max(1e-9)
    }
}

fn moved(bends: &[Vector3<f64>], delta: &DVector<f64>) -> Vec<Vector3<f64>> {
    bends
        .iter()
        .enumerate()
        .map(|(i, b)| b + delta.fixed_rows::<3>(3 * i))
        .collect()
}

/// SQP refinement from a feasible path; returns the best feasible path found.
pub(super) fn refine_path(ctx: &mut PathCtx<'_>, start: PathEval, max_iter: u32) -> PathEval {
    let mut cur = start;
    let n = 3 * cur.bends.len();
    if n == 0 {
        return cur;
    }
    let scale = (ctx.goal - ctx.d).norm().max(1e-9);
    let mut radius = 0.1 * scale;
    let mut lambda: Vec<(u64, f64)> = Vec::new();
    for _ in 0..max_iter {
        ctx.work.sqp_iterations += 1;
        let Some((grad_l, h_l)) = length_derivatives(&ctx.d, &cur.bends, &ctx.goal) else {
            break;
        };
        let h_g = constraint_curvature(ctx, &cur, &lambda);
        let h = positive_definite(&(h_l - h_g), 1e-3 / cur.length.max(1e-9));
        let Some(hinv) = h.clone().try_inverse() else {
            break;
        };
        // Linearise the constraints that can become active within the trust region.
        let mut idx: Vec<usize> = (0..cur.rows.len())
            .filter(|&j| {
                let r = &cur.rows[j];
                r.g < 4.0 * radius && r.grad.iter().any(|&x| x != 0.0)
            })
            .collect();
        idx.sort_by(|&a, &b| cur.rows[a].g.total_cmp(&cur.rows[b].g).then(a.cmp(&b)));
        idx.truncate(MAX_QP_ROWS);
        let rows: Vec<(DVector<f64>, f64)> = idx
            .iter()
            .map(|&j| (cur.rows[j].grad.clone(), cur.rows[j].g))
            .collect();
        let Some((mut delta, lam)) = small_qp(&hinv, &h, &grad_l, &rows) else {
            break;
        };
        let next_lambda: Vec<(u64, f64)> = idx
            .iter()
            .zip(&lam)
            .map(|(&j, &l)| (cur.rows[j].key, l))
            .collect();
        let norm = delta.norm();
        if norm <= 1e-13 * scale {
            break;
        }
        if norm > radius {
            delta *= radius / norm;
        }
        let mut trial = ctx.eval(&moved(&cur.bends, &delta));
        if !trial.feasible() {
            // Second-order correction: least-norm step back onto the violated constraints.
            let viol: Vec<usize> = (0..trial.rows.len())
                .filter(|&j| {
                    let r = &trial.rows[j];
                    r.g < 0.0 && r.grad.iter().any(|&x| x != 0.0)
                })
                .take(MAX_QP_ROWS)
                .collect();
            if !viol.is_empty() {
                let k = viol.len();
                let mut mm = DMatrix::<f64>::zeros(k, k);
                let mut rhs = DVector::<f64>::zeros(k);
                for (r, &i) in viol.iter().enumerate() {
                    for (c, &j) in viol.iter().enumerate() {
                        mm[(r, c)] = trial.rows[i].grad.dot(&trial.rows[j].grad);
                    }
                    // Aim a hair inside so rounding keeps it feasible.
                    rhs[r] = -trial.rows[i].g + 1e-12 * scale;
                }
                if let Some(mu) = mm.lu().solve(&rhs) {
                    let mut corr = DVector::zeros(n);
                    for (r, &i) in viol.iter().enumerate() {
                        corr += &trial.rows[i].grad * mu[r];
                    }
                    if corr.iter().all(|x| x.is_finite()) && corr.norm() < radius {
                        trial = ctx.eval(&moved(&trial.bends, &corr));
                    }
                }
            }
        }
        if trial.feasible() && trial.length < cur.length {
            let improvement = cur.length - trial.length;
            cur = trial;
            lambda = next_lambda;
            radius = (radius * 2.0).min(0.5 * scale);
            if improvement <= 1e-15 * scale {
                break;
            }
        } else {
            radius = delta.norm() * 0.25;
            if radius < 1e-12 * scale {
                break;
            }
        }
    }
    cur
}
