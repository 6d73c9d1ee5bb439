//! The planner's search context and SQP refinement: constraint evaluation with witness-point
//! gradients, the small active-set QP, and the refinement loop (module docs of
//! [`super`], step 3).
use nalgebra::{Matrix3, Vector3};
use swarm_geometry::ObstacleField;
use swarm_protocol::model::Arena;

use super::{arena_clearance, PlanWork};

#[derive(Debug, Clone, Copy)]
pub(super) struct Eval {
    pub(super) s: Vector3<f64>,
    pub(super) length: f64,
    /// Constraint values (≥ 0 feasible): leg 1, leg 2, arena.
    pub(super) g: [f64; 3],
    pub(super) grad: [Vector3<f64>; 3],
}

impl Eval {
    pub(super) fn feasible(&self) -> bool {
        self.g.iter().all(|&g| g >= 0.0)
    }
}

/// Search context of one call.
pub(super) struct Ctx<'a> {
    pub(super) field: &'a ObstacleField,
    pub(super) arena: &'a Arena,
    pub(super) d: Vector3<f64>,
    pub(super) goal: Vector3<f64>,
    /// Obstacle clearance required of the legs.
    pub(super) c: f64,
    /// Arena margin required of S.
    pub(super) c_arena: f64,
    pub(super) work: PlanWork,
}

impl Ctx<'_> {
    pub(super) fn leg(
        &mut self,
        a: &Vector3<f64>,
        b: &Vector3<f64>,
        s_end_is_b: bool,
    ) -> (f64, Vector3<f64>, f64) {
        self.work.clearance_queries += 1;
        match self.field.segment_clearance(a, b) {
            None => (f64::INFINITY, Vector3::zeros(), 0.0),
            Some(sc) => {
                if sc.distance_m <= 0.0 {
                    return (0.0, Vector3::zeros(), sc.distance_m);
                }
                let m = (sc.point_on_segment_m - sc.point_on_obstacle_m) / sc.distance_m;
                let ab = b - a;
                let l2 = ab.norm_squared();
                let t = if l2 > 0.0 {
                    ((sc.point_on_segment_m - a).dot(&ab) / l2).clamp(0.0, 1.0)
                } else {
                    0.0
                };
                // d(dist)/dS: S is b (leg D→S) or a (leg S→G).
                let w = if s_end_is_b { t } else { 1.0 - t };
                (sc.distance_m, m * w, sc.distance_m)
            }
        }
    }

    pub(super) fn eval(&mut self, s: &Vector3<f64>) -> Eval {
        let (d, goal) = (self.d, self.goal);
        let (c1, g1, _) = self.leg(&d, s, true);
        let (c2, g2, _) = self.leg(s, &goal, false);
        let (ca, ga) = arena_clearance(self.arena, s);
        Eval {
            s: *s,
            length: (s - d).norm() + (goal - s).norm(),
            g: [
                finite_big(c1 - self.c),
                finite_big(c2 - self.c),
                finite_big(ca - self.c_arena),
            ],
            grad: [g1, g2, ga],
        }
    }

    /// Cheap feasibility screen (early-exit queries).
    pub(super) fn screen(&mut self, s: &Vector3<f64>) -> bool {
        if !s.iter().all(|x| x.is_finite()) || arena_clearance(self.arena, s).0 < self.c_arena {
            return false;
        }
        self.work.clearance_queries += 1;
        if !self.field.segment_is_clear(&self.d, s, self.c) {
            return false;
        }
        self.work.clearance_queries += 1;
        self.field.segment_is_clear(s, &self.goal, self.c)
    }
}

fn finite_big(x: f64) -> f64 {
    if x.is_nan() {
        -1.0
    } else {
        x.min(1e12)
    }
}

/// Solves `min ½δᵀHδ + fᵀδ` s.t. `a_jᵀδ + g_j ≥ 0` (≤ 3 rows) by active-set enumeration.
fn small_qp(
    h: &Matrix3<f64>,
    f: &Vector3<f64>,
    rows: &[(Vector3<f64>, f64)],
) -> Option<(Vector3<f64>, [f64; 3])> {
    let hinv = h.try_inverse()?;
    let m = rows.len().min(3);
    let mut best: Option<(f64, Vector3<f64>, [f64; 3])> = None;
    for mask in 0u32..(1 << m) {
        let act: Vec<usize> = (0..m).filter(|j| mask & (1 << j) != 0).collect();
        let k = act.len();
        let mut lam = [0.0f64; 3];
        let delta = if k == 0 {
            -(hinv * f)
        } else {
            // A H⁻¹ Aᵀ λ = A H⁻¹ f − g.
            let mut mm = nalgebra::DMatrix::<f64>::zeros(k, k);
            let mut rhs = nalgebra::DVector::<f64>::zeros(k);
            for (r, &i) in act.iter().enumerate() {
                let hi = hinv * rows[i].0;
                for (c, &j) in act.iter().enumerate() {
                    mm[(r, c)] = rows[j].0.dot(&hi);
                }
                rhs[r] = hi.dot(f) - rows[i].1;
            }
            let lambda = match mm.lu().solve(&rhs) {
                Some(l) => l,
                None => continue,
            };
            if lambda.iter().any(|&l| l < -1e-12 || !l.is_finite()) {
                continue;
            }
            let mut at_l = Vector3::zeros();
            for (r, &i) in act.iter().enumerate() {
                at_l += rows[i].0 * lambda[r];
                lam[i] = lambda[r];
            }
            hinv * (at_l - f)
        };
        let ok = rows
            .iter()
            .all(|(a, g)| a.dot(&delta) + g >= -1e-12 * (1.0 + g.abs()));
        if ok && delta.iter().all(|x| x.is_finite()) {
            let obj = 0.5 * delta.dot(&(h * delta)) + f.dot(&delta);
            if best.is_none_or(|(o, _, _)| obj < o) {
                best = Some((obj, delta, lam));
            }
        }
    }
    best.map(|(_, d, l)| (d, l))
}

/// `∇²g_j` for the constraints with a positive multiplier, by forward differences of the
/// analytic (witness-point) gradients.
fn constraint_hessians(ctx: &mut Ctx<'_>, cur: &Eval, lambda: &[f64; 3]) -> Matrix3<f64> {
    let mut total = Matrix3::zeros();
    if lambda.iter().all(|&l| l <= 0.0) {
        return total;
    }
    let h = 1e-7 * (1.0 + cur.s.norm());
    let mut cols = [[Vector3::zeros(); 3]; 3];
    for k in 0..3 {
        let mut p = cur.s;
        p[k] += h;
        let e = ctx.eval(&p);
        for (col, (ge, gc)) in cols.iter_mut().zip(e.grad.iter().zip(cur.grad.iter())) {
            col[k] = (ge - gc) / h;
        }
    }
    for (col, &l) in cols.iter().zip(lambda.iter()) {
        if l > 0.0 {
            let m = Matrix3::from_columns(col);
            total += (m + m.transpose()) * (0.5 * l);
        }
    }
    total
}

/// The symmetric matrix with its eigenvalues clamped to at least `floor`.
fn positive_definite(m: &Matrix3<f64>, floor: f64) -> Matrix3<f64> {
    let eig = m.symmetric_eigen();
    let mut d = eig.eigenvalues;
    for x in d.iter_mut() {
        if x.is_nan() || *x < floor {
            *x = floor;
        }
    }
    let q = eig.eigenvectors;
    let r = q * Matrix3::from_diagonal(&d) * q.transpose();
    if r.iter().all(|x| x.is_finite()) {
        r
    } else {
        Matrix3::identity() * floor.max(1e-9)
    }
}

/// SQP refinement from a feasible evaluation; returns the best feasible point found.
pub(super) fn refine(ctx: &mut Ctx<'_>, start: Eval, max_iter: u32) -> Eval {
    let mut cur = start;
    let scale = (ctx.goal - ctx.d).norm().max(1e-9);
    let mut radius = 0.1 * scale;
    let mut lambda = [0.0f64; 3];
    for _ in 0..max_iter {
        ctx.work.sqp_iterations += 1;
        let s = cur.s;
        let (ra, rb) = (s - ctx.d, s - ctx.goal);
        let (la, lb) = (ra.norm(), rb.norm());
        if la < 1e-12 || lb < 1e-12 {
            break;
        }
        let (a, b) = (ra / la, rb / lb);
        let grad_l = a + b;
        let i3 = Matrix3::identity();
        // Hessian of the Lagrangian: L's curvature minus the multipliers times the
        // constraints' curvature (the constraints bend as much as L does at a corner, so
        // leaving them out gives only linear convergence), made positive definite.
        let h_l = (i3 - a * a.transpose()) / la + (i3 - b * b.transpose()) / lb;
        let h_g = constraint_hessians(ctx, &cur, &lambda);
        let h = positive_definite(&(h_l - h_g), 1e-3 / cur.length.max(1e-9));
        // Linearise the constraints that can become active within the trust region.
        let idx: Vec<usize> = (0..3)
            .filter(|&j| cur.g[j] < 4.0 * radius && cur.grad[j] != Vector3::zeros())
            .collect();
        let rows: Vec<(Vector3<f64>, f64)> = idx.iter().map(|&j| (cur.grad[j], cur.g[j])).collect();
        let Some((mut delta, lam)) = small_qp(&h, &grad_l, &rows) else {
            break;
        };
        let mut next_lambda = [0.0f64; 3];
        for (r, &j) in idx.iter().enumerate() {
            next_lambda[j] = lam[r];
        }
        let n = delta.norm();
        if n <= 1e-13 * scale {
            break;
        }
        if n > radius {
            delta *= radius / n;
        }
        let mut trial = ctx.eval(&(s + delta));
        if !trial.feasible() {
            // Second-order correction: least-norm step back onto the violated constraints.
            let viol: Vec<usize> = (0..3)
                .filter(|&j| trial.g[j] < 0.0 && trial.grad[j] != Vector3::zeros())
                .collect();
            if !viol.is_empty() {
                let k = viol.len();
                let mut mm = nalgebra::DMatrix::<f64>::zeros(k, k);
                let mut rhs = nalgebra::DVector::<f64>::zeros(k);
                for (r, &i) in viol.iter().enumerate() {
                    for (c, &j) in viol.iter().enumerate() {
                        mm[(r, c)] = trial.grad[i].dot(&trial.grad[j]);
                    }
                    // Aim a hair inside (relative 1e-12) so rounding keeps it feasible.
                    rhs[r] = -trial.g[i] + 1e-12 * scale;
                }
                if let Some(mu) = mm.lu().solve(&rhs) {
                    let mut corr = Vector3::zeros();
                    for (r, &i) in viol.iter().enumerate() {
                        corr += trial.grad[i] * mu[r];
                    }
                    if corr.iter().all(|x| x.is_finite()) && corr.norm() < radius {
                        trial = ctx.eval(&(trial.s + corr));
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

impl Ctx<'_> {
    pub(super) fn arena_diag(&self) -> f64 {
        let e = Vector3::from(self.arena.max_m) - Vector3::from(self.arena.min_m);
        let n = e.norm();
        if n.is_finite() {
            n
        } else {
            1e3
        }
    }
}
