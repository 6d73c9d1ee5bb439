//! `vr-orca`: the paper's Section V — one joint QP over the α of the whole sensed
//! neighbourhood (the drone itself included), with the **full** `u_ij` (docs/paper.md §V).
//!
//! Members are ordered by id (so two drones with the same data build the same problem); for
//! every pair within the pair range, with reference velocities `v^ref = α0 r` toward the
//! observer's bend:
//!
//! `(r_i·n) α_i − (r_j·n) α_j + s_ij ≥ (v_i^ref − v_j^ref + u_ij)·n`,  `s_ij ≥ 0`,
//! `|α_i| ≤ v_max`, minimise `Σ (α_i − α0_i)² + ρ Σ s_ij` (P = 2I, q = −2α0; exact L1
//! penalty). The own obstacle half-spaces enter as rows on α_k with their own slack (10ρ).
//! clarabel: verbose off, one thread, presolve off, fixed tolerances, no time limit (a wall
//! clock would make the result depend on the machine). Every `SolverStatus` maps to an
//! outcome; anything but Solved/AlmostSolved falls back to the ORCA-α 1-D solution with
//! `STATUS_SOLVER_FAILED`.
use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettings, DefaultSolver, IPSolver, NonnegativeConeT, SolverStatus, SupportedConeT,
};
use nalgebra::Vector3;
use swarm_protocol::{STATUS_NO_PATH, STATUS_SLACK, STATUS_SOLVER_FAILED};

use super::common::{self, Brain, Limits};
use super::orca_alpha::AlphaDecider;
use super::{Decision, DroneContext, Observation, Policy, NO_LATER_BENDS};
use crate::orca::orca_pair;

/// Penalty ρ per unit of pair slack (m/s).
pub const SLACK_PENALTY: f64 = 1e4;
/// Slack above which `STATUS_SLACK` is reported.
pub const SLACK_REPORT: f64 = 1e-6;

/// Parameters of the joint problem.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VrParams {
    /// Multiplier of `u_ij` in the joint constraint: 1 (correct, default). The paper writes
    /// ½; only the test that shows why that is wrong sets it.
    pub u_scale: f64,
    /// Slack penalty ρ.
    pub penalty: f64,
}

impl Default for VrParams {
    fn default() -> Self {
        VrParams {
            u_scale: 1.0,
            penalty: SLACK_PENALTY,
        }
    }
}

/// How the joint QP ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum VrOutcome {
    /// Solved to tolerance.
    Solved,
    /// clarabel's reduced tolerances (accepted).
    AlmostSolved,
    /// Anything else (infeasible, iteration limit, numerical error…): fallback used.
    Failed(SolverStatus),
}

/// Result of [`vr_orca_solve`].
#[derive(Debug, Clone, PartialEq)]
pub struct VrSolution {
    /// α of every member, in member order (empty on failure).
    pub alphas: Vec<f64>,
    /// Direction r of every member.
    pub directions: Vec<Vector3<f64>>,
    /// Sum of all slacks.
    pub slack: f64,
    pub outcome: VrOutcome,
    /// Pair rows built.
    pub pairs: usize,
}

fn settings() -> DefaultSettings<f64> {
    DefaultSettings {
        verbose: false,
        max_threads: 1,
        presolve_enable: false,
        max_iter: 100,
        tol_gap_abs: 1e-8,
        tol_gap_rel: 1e-8,
        tol_feas: 1e-8,
        ..DefaultSettings::default()
    }
}

/// Builds and solves the joint QP. `members` = (id, absolute position), sorted by id by the
/// caller; `obstacles` = the own half-spaces (m, rhs) of member `own`.
pub fn vr_orca_solve(
    members: &[(u32, Vector3<f64>)],
    own: usize,
    bend: &Vector3<f64>,
    goal: &Vector3<f64>,
    obstacles: &[(Vector3<f64>, f64)],
    lim: &Limits,
    params: &VrParams,
) -> VrSolution {
    let n = members.len();
    let mut dirs = Vec::with_capacity(n);
    let mut speeds = Vec::with_capacity(n);
    for (_, p) in members {
        let (r, s) = common::direction(p, bend, goal, lim);
        dirs.push(r);
        speeds.push(s);
    }
    // Pair rows: (i, j, a_i, a_j, b) meaning a_i α_i − a_j α_j + s ≥ b.
    let mut pairs: Vec<(usize, usize, f64, f64, f64)> = Vec::new();
    let range_sq = lim.pair_range_m * lim.pair_range_m;
    for i in 0..n {
        for j in i + 1..n {
            let raw = members[j].1 - members[i].1;
            if raw.norm_squared() > range_sq {
                continue;
            }
            let p = common::separated(&raw, members[i].0, members[j].0);
            let (vi, vj) = (dirs[i] * speeds[i], dirs[j] * speeds[j]);
            let pair = orca_pair(&p, &(vi - vj), lim.r_min_m, lim.tau_s, lim.dt_s);
            let b = (vi - vj + pair.u * params.u_scale).dot(&pair.n);
            pairs.push((i, j, dirs[i].dot(&pair.n), dirs[j].dot(&pair.n), b));
        }
    }
    let m = pairs.len();
    let o = obstacles.len();
    let nv = n + m + o;
    // Objective.
    let p_mat =
        CscMatrix::new_from_triplets(nv, nv, (0..n).collect(), (0..n).collect(), vec![2.0; n]);
    let mut q = vec![0.0; nv];
    for i in 0..n {
        q[i] = -2.0 * speeds[i];
    }
    for x in q.iter_mut().skip(n).take(m) {
        *x = params.penalty;
    }
    for x in q.iter_mut().skip(n + m) {
        *x = 10.0 * params.penalty;
    }
    // Constraints A x ≤ b.
    let (mut ii, mut jj, mut vv, mut bb) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    let mut row = 0;
    for (k, &(i, j, ai, aj, b)) in pairs.iter().enumerate() {
        ii.extend_from_slice(&[row, row, row]);
        jj.extend_from_slice(&[i, j, n + k]);
        vv.extend_from_slice(&[-ai, aj, -1.0]);
        bb.push(-b);
        row += 1;
    }
    for (k, (mvec, rhs)) in obstacles.iter().enumerate() {
        ii.extend_from_slice(&[row, row]);
        jj.extend_from_slice(&[own, n + m + k]);
        vv.extend_from_slice(&[-dirs[own].dot(mvec), -1.0]);
        bb.push(-rhs);
        row += 1;
    }
    for k in 0..m + o {
        ii.push(row);
        jj.push(n + k);
        vv.push(-1.0);
        bb.push(0.0);
        row += 1;
    }
    for i in 0..n {
        ii.extend_from_slice(&[row, row + 1]);
        jj.extend_from_slice(&[i, i]);
        vv.extend_from_slice(&[1.0, -1.0]);
        bb.extend_from_slice(&[lim.v_max_mps, lim.v_max_mps]);
        row += 2;
    }
    let a_mat = CscMatrix::new_from_triplets(row, nv, ii, jj, vv);
    let cones: Vec<SupportedConeT<f64>> = vec![NonnegativeConeT(row)];
    let failed = |status| VrSolution {
        alphas: Vec::new(),
        directions: dirs.clone(),
        slack: 0.0,
        outcome: VrOutcome::Failed(status),
        pairs: m,
    };
    if q.iter().chain(bb.iter()).any(|x| !x.is_finite()) {
        return failed(SolverStatus::NumericalError);
    }
    let Ok(mut solver) = DefaultSolver::new(&p_mat, &q, &a_mat, &bb, &cones, settings()) else {
        return failed(SolverStatus::Unsolved);
    };
    solver.solve();
    let sol = &solver.solution;
    let outcome = match sol.status {
        SolverStatus::Solved => VrOutcome::Solved,
        SolverStatus::AlmostSolved => VrOutcome::AlmostSolved,
        other => return failed(other),
    };
    if sol.x.iter().any(|x| !x.is_finite()) {
        return failed(SolverStatus::NumericalError);
    }
    let alphas: Vec<f64> = sol.x[..n]
        .iter()
        .map(|a| a.clamp(-lim.v_max_mps, lim.v_max_mps))
        .collect();
    let slack = sol.x[n..].iter().map(|s| s.max(0.0)).sum();
    VrSolution {
        alphas,
        directions: dirs,
        slack,
        outcome,
        pairs: m,
    }
}

/// The `vr-orca` policy.
#[derive(Debug)]
pub struct VrOrca {
    brain: Brain,
    members: Vec<(u32, Vector3<f64>)>,
    alpha: AlphaDecider,
    obstacles: Vec<(Vector3<f64>, f64)>,
    /// QP parameters.
    pub params: VrParams,
}

impl VrOrca {
    /// For one drone.
    pub fn new(context: DroneContext) -> Self {
        VrOrca {
            brain: Brain::new(&context),
            members: Vec::new(),
            alpha: AlphaDecider::default(),
            obstacles: Vec::new(),
            params: VrParams::default(),
        }
    }
}

impl Policy for VrOrca {
    fn name(&self) -> &'static str {
        "vr-orca"
    }

    fn decide(&mut self, obs: &Observation<'_>) -> Decision {
        let v_own = self.brain.own_velocity(obs);
        let (plan, mut status) = self.brain.plan(obs, &v_own);
        if status & STATUS_NO_PATH != 0 {
            return common::hover(obs, status);
        }
        let own_id = self.brain.lim.drone;
        let own_p = obs.own_position_m;
        common::obstacle_half_spaces(
            &self.brain.field,
            &own_p,
            &self.brain.lim,
            &mut self.obstacles,
        );
        self.members.clear();
        self.members.push((own_id, own_p));
        for nb in obs.neighbours {
            self.members.push((nb.id, own_p + nb.relative_position_m));
        }
        // Canonical: by id (ties — duplicate ids — by position, lexicographically).
        self.members.sort_by(|a, b| {
            a.0.cmp(&b.0)
                .then(a.1.x.total_cmp(&b.1.x))
                .then(a.1.y.total_cmp(&b.1.y))
                .then(a.1.z.total_cmp(&b.1.z))
        });
        let own = self
            .members
            .iter()
            .position(|&(id, p)| id == own_id && p == own_p)
            .unwrap_or(0);
        let sol = vr_orca_solve(
            &self.members,
            own,
            &plan.bend_m,
            &self.brain.goal,
            &self.obstacles,
            &self.brain.lim,
            &self.params,
        );
        let decision = match sol.outcome {
            VrOutcome::Solved | VrOutcome::AlmostSolved => {
                if sol.slack > SLACK_REPORT {
                    status |= STATUS_SLACK;
                }
                let alpha = sol.alphas[own];
                Decision {
                    velocity_mps: sol.directions[own] * alpha,
                    bend_m: plan.bend_m,
                    status,
                    alpha_mps: alpha,
                    slack: sol.slack,
                    later_bends_m: NO_LATER_BENDS,
                    bend_count: 0,
                }
            }
            // The fallback flies the 1-D ORCA-α solution (its slack: 0 when feasible).
            VrOutcome::Failed(_) => self.alpha.decide(
                &self.brain,
                obs,
                &plan.bend_m,
                &self.obstacles,
                status | STATUS_SOLVER_FAILED,
            ),
        };
        common::with_path(common::finite(decision, self.brain.lim.v_max_mps), &plan)
    }
}
