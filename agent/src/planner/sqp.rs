//! The SQP both planners refine with (module docs of [`super`], step 3): minimise a path's
//! length over its bends subject to its clearance rows. Per iteration: the Lagrangian's
//! Hessian (the length's curvature minus the multipliers times the constraints' curvature,
//! made positive definite), an active-set QP over the near-active rows, a trust region, a
//! second-order correction back to feasibility, and only feasible iterates accepted.
//!
//! Generic over the variables' dimension so the one-bend path keeps nalgebra's fixed-size
//! 3-vectors and the k-bend path its dynamic ones (their arithmetic rounds differently).
use nalgebra::allocator::Allocator;
use nalgebra::{DMatrix, DVector, DefaultAllocator, DimDiff, DimSub, OMatrix, OVector, U1};

use super::ctx::Ctx;

/// Most rows the QP enumerates (the lowest values first): 2^8 active sets.
pub(super) const MAX_QP_ROWS: usize = 8;

pub(super) type Vector<D> = OVector<f64, D>;
pub(super) type Matrix<D> = OMatrix<f64, D, D>;
/// A path length's gradient and Hessian.
pub(super) type Derivatives<D> = (Vector<D>, Matrix<D>);

/// How a path's rows enter the QP and how a candidate step is formed and accepted. The two
/// forms round differently, and each planner's plans (pinned by the run digests) follow its
/// own.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Form {
    /// Few rows (one bend: two legs and the arena), in their order. Step
    /// `δ = H⁻¹(Aᵀλ − f)`; every row must hold to a tolerance relative to its value.
    Few,
    /// Many rows (k bends: one per leg and nearby obstacle): the [`MAX_QP_ROWS`] lowest,
    /// lowest first. Step `δ = −H⁻¹f + Σ λᵢ H⁻¹aᵢ`; the active rows hold by construction and
    /// the others must hold to a tolerance that grows with `‖a‖‖δ‖`, the rounding of `aᵀδ`.
    Many,
}

/// A path the SQP refines: its length, its constraint rows `g ≥ 0` with their gradients in
/// the variables, and the problem-specific derivatives.
pub(super) trait Path: Sized
where
    DefaultAllocator: Allocator<Self::Dim, Self::Dim> + Allocator<Self::Dim>,
{
    type Dim: DimSub<U1>;
    /// Multipliers of an accepted step, for the next iteration's constraint curvature.
    type Multipliers: Default;
    const FORM: Form;

    fn length(&self) -> f64;
    fn row_count(&self) -> usize;
    /// Row `j`: gradient and value.
    fn row(&self, j: usize) -> (&Vector<Self::Dim>, f64);
    /// The length's gradient and Hessian; None at a degenerate (zero-length) leg.
    fn length_derivatives(&self, ctx: &Ctx<'_>) -> Option<Derivatives<Self::Dim>>;
    /// `Σ λ_j ∇²g_j` for the rows with a positive multiplier.
    fn constraint_curvature(
        &self,
        ctx: &mut Ctx<'_>,
        lambda: &Self::Multipliers,
    ) -> Matrix<Self::Dim>;
    /// The multipliers `lam` of the rows `idx` of this path.
    fn multipliers(&self, idx: &[usize], lam: &[f64]) -> Self::Multipliers;
    /// The path moved by `delta`, evaluated.
    fn moved(&self, ctx: &mut Ctx<'_>, delta: &Vector<Self::Dim>) -> Self;

    fn feasible(&self) -> bool {
        (0..self.row_count()).all(|j| self.row(j).1 >= 0.0)
    }
}

fn nonzero<D: DimSub<U1>>(a: &Vector<D>) -> bool
where
    DefaultAllocator: Allocator<D>,
{
    a.iter().any(|&x| x != 0.0)
}

/// SQP refinement from a feasible path; returns the best feasible path found.
pub(super) fn refine<P: Path>(ctx: &mut Ctx<'_>, start: P, max_iter: u32) -> P
where
    DefaultAllocator:
        Allocator<P::Dim, P::Dim> + Allocator<P::Dim> + Allocator<DimDiff<P::Dim, U1>>,
{
    let mut cur = start;
    let scale = (ctx.goal - ctx.d).norm().max(1e-9);
    let mut radius = 0.1 * scale;
    let mut lambda = P::Multipliers::default();
    for _ in 0..max_iter {
        ctx.work.sqp_iterations += 1;
        let Some((grad_l, h_l)) = cur.length_derivatives(ctx) else {
            break;
        };
        // Without the constraints' curvature (they bend as much as the length does at a
        // corner) the convergence is only linear.
        let h_g = cur.constraint_curvature(ctx, &lambda);
        let h = positive_definite(&(h_l - h_g), 1e-3 / cur.length().max(1e-9));
        let idx = linearised(&cur, radius);
        let rows: Vec<(Vector<P::Dim>, f64)> = idx
            .iter()
            .map(|&j| {
                let (a, g) = cur.row(j);
                (a.clone(), g)
            })
            .collect();
        let Some((mut delta, lam)) = small_qp(&h, &grad_l, &rows, P::FORM) else {
            break;
        };
        let next_lambda = cur.multipliers(&idx, &lam);
        let norm = delta.norm();
        if norm <= 1e-13 * scale {
            break;
        }
        if norm > radius {
            delta *= radius / norm;
        }
        let mut trial = cur.moved(ctx, &delta);
        if !trial.feasible() {
            if let Some(corr) = correction(&trial, scale, radius) {
                trial = trial.moved(ctx, &corr);
            }
        }
        if trial.feasible() && trial.length() < cur.length() {
            let improvement = cur.length() - trial.length();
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

/// The rows that can become active within the trust region.
fn linearised<P: Path>(cur: &P, radius: f64) -> Vec<usize>
where
    DefaultAllocator: Allocator<P::Dim, P::Dim> + Allocator<P::Dim>,
{
    let mut idx: Vec<usize> = (0..cur.row_count())
        .filter(|&j| {
            let (a, g) = cur.row(j);
            g < 4.0 * radius && nonzero(a)
        })
        .collect();
    if P::FORM == Form::Many {
        idx.sort_by(|&a, &b| cur.row(a).1.total_cmp(&cur.row(b).1).then(a.cmp(&b)));
    }
    idx.truncate(MAX_QP_ROWS);
    idx
}

/// Second-order correction: the least-norm step back onto the violated rows, aimed a hair
/// inside (1e-12 of the scale) so rounding keeps it feasible; None unless finite and within
/// the trust region.
fn correction<P: Path>(trial: &P, scale: f64, radius: f64) -> Option<Vector<P::Dim>>
where
    DefaultAllocator: Allocator<P::Dim, P::Dim> + Allocator<P::Dim>,
{
    let viol: Vec<usize> = (0..trial.row_count())
        .filter(|&j| {
            let (a, g) = trial.row(j);
            g < 0.0 && nonzero(a)
        })
        .take(MAX_QP_ROWS)
        .collect();
    let first = *viol.first()?;
    let k = viol.len();
    let mut mm = DMatrix::<f64>::zeros(k, k);
    let mut rhs = DVector::<f64>::zeros(k);
    for (r, &i) in viol.iter().enumerate() {
        let (ai, gi) = trial.row(i);
        for (c, &j) in viol.iter().enumerate() {
            mm[(r, c)] = ai.dot(trial.row(j).0);
        }
        rhs[r] = -gi + 1e-12 * scale;
    }
    let mu = mm.lu().solve(&rhs)?;
    let mut corr = Vector::<P::Dim>::zeros_generic(trial.row(first).0.shape_generic().0, U1);
    for (r, &i) in viol.iter().enumerate() {
        corr += trial.row(i).0 * mu[r];
    }
    (corr.iter().all(|x| x.is_finite()) && corr.norm() < radius).then_some(corr)
}

/// Solves `min ½δᵀHδ + fᵀδ` s.t. `a_jᵀδ + g_j ≥ 0` by active-set enumeration (the first
/// [`MAX_QP_ROWS`] rows); the step and the rows' multipliers.
fn small_qp<D: DimSub<U1>>(
    h: &Matrix<D>,
    f: &Vector<D>,
    rows: &[(Vector<D>, f64)],
    form: Form,
) -> Option<(Vector<D>, Vec<f64>)>
where
    DefaultAllocator: Allocator<D, D> + Allocator<D>,
{
    let hinv = h.clone().try_inverse()?;
    let m = rows.len().min(MAX_QP_ROWS);
    let hinv_a: Vec<Vector<D>> = rows.iter().map(|(a, _)| &hinv * a).collect();
    let hinv_f = &hinv * f;
    let mut best: Option<(f64, Vector<D>, Vec<f64>)> = None;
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
            for (r, &i) in act.iter().enumerate() {
                lam[i] = lambda[r];
            }
            match form {
                Form::Few => {
                    let mut at_l = Vector::<D>::zeros_generic(f.shape_generic().0, U1);
                    for (r, &i) in act.iter().enumerate() {
                        at_l += &rows[i].0 * lambda[r];
                    }
                    &hinv * (at_l - f)
                }
                Form::Many => {
                    let mut d = -&hinv_f;
                    for (r, &i) in act.iter().enumerate() {
                        d += &hinv_a[i] * lambda[r];
                    }
                    d
                }
            }
        };
        let ok = match form {
            Form::Few => rows
                .iter()
                .all(|(a, g)| a.dot(&delta) + g >= -1e-12 * (1.0 + g.abs())),
            Form::Many => {
                let dn = delta.norm();
                rows.iter().enumerate().all(|(j, (a, g))| {
                    act.contains(&j)
                        || a.dot(&delta) + g >= -1e-12 * (1.0 + g.abs() + a.norm() * dn)
                })
            }
        };
        if ok && delta.iter().all(|x| x.is_finite()) {
            let obj = 0.5 * delta.dot(&(h * &delta)) + f.dot(&delta);
            if best.as_ref().is_none_or(|(o, _, _)| obj < *o) {
                best = Some((obj, delta, lam));
            }
        }
    }
    best.map(|(_, d, l)| (d, l))
}

/// The symmetric matrix with its eigenvalues clamped to at least `floor`.
fn positive_definite<D: DimSub<U1>>(m: &Matrix<D>, floor: f64) -> Matrix<D>
where
    DefaultAllocator: Allocator<D, D> + Allocator<D> + Allocator<DimDiff<D, U1>>,
{
    let (n, _) = m.shape_generic();
    let eig = m.clone().symmetric_eigen();
    let mut d = eig.eigenvalues;
    for x in d.iter_mut() {
        if x.is_nan() || *x < floor {
            *x = floor;
        }
    }
    let q = eig.eigenvectors;
    let r = &q * Matrix::<D>::from_diagonal(&d) * q.transpose();
    if r.iter().all(|x| x.is_finite()) {
        r
    } else {
        Matrix::<D>::identity_generic(n, n) * floor.max(1e-9)
    }
}

#[cfg(test)]
mod tests {
    use nalgebra::{DMatrix, DVector, Matrix3, Vector3};

    use super::*;

    #[test]
    fn positive_definite_clamps_low_and_nan_eigenvalues_only() {
        let m = Matrix3::from_diagonal(&Vector3::new(-1.0, 2.0, 0.0));
        let r = positive_definite(&m, 0.5);
        let want = Matrix3::from_diagonal(&Vector3::new(0.5, 2.0, 0.5));
        assert!((r - want).norm() < 1e-12, "{r}");
        // A NaN eigenvalue counts as too low.
        let nan = DMatrix::from_element(1, 1, f64::NAN);
        assert_eq!(
            positive_definite(&nan, 0.25),
            DMatrix::from_element(1, 1, 0.25)
        );
    }

    /// `min ½|δ|² − δx` s.t. `δx ≤ 0.5`: the bound is active with multiplier 0.5.
    #[test]
    fn small_qp_finds_the_active_bound_in_both_forms_and_sizes() {
        for form in [Form::Few, Form::Many] {
            let rows = [(Vector3::new(-1.0, 0.0, 0.0), 0.5)];
            let (d, lam) = small_qp(
                &Matrix3::identity(),
                &Vector3::new(-1.0, 0.0, 0.0),
                &rows,
                form,
            )
            .expect("solvable");
            assert!(
                (d - Vector3::new(0.5, 0.0, 0.0)).norm() < 1e-12,
                "{form:?}: {d}"
            );
            assert!((lam[0] - 0.5).abs() < 1e-12, "{form:?}: {lam:?}");
            let rows = [(DVector::from_vec(vec![-1.0, 0.0, 0.0]), 0.5)];
            let f = DVector::from_vec(vec![-1.0, 0.0, 0.0]);
            let (dd, _) = small_qp(&DMatrix::identity(3, 3), &f, &rows, form).expect("solvable");
            assert!(
                (dd[0] - 0.5).abs() < 1e-12 && dd[1] == 0.0 && dd[2] == 0.0,
                "{dd}"
            );
        }
    }

    #[test]
    fn small_qp_leaves_a_slack_row_inactive_and_refuses_a_singular_hessian() {
        // δx ≤ 5 does not bind: the unconstrained step, multiplier 0.
        let rows = [(Vector3::new(-1.0, 0.0, 0.0), 5.0)];
        let (d, lam) = small_qp(
            &Matrix3::identity(),
            &Vector3::new(-1.0, 0.0, 0.0),
            &rows,
            Form::Few,
        )
        .unwrap();
        assert_eq!(d, Vector3::new(1.0, 0.0, 0.0));
        assert_eq!(lam, vec![0.0]);
        assert!(small_qp(&Matrix3::zeros(), &Vector3::zeros(), &rows, Form::Few).is_none());
    }
}
