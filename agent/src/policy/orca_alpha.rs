//! `orca-alpha`: the paper's Algorithm 3, corrected (docs/paper.md §IV).
//!
//! Drone k plans its bend S_k, assumes every sensed drone j flies toward S_k
//! (`r_j = unit(S_k − d_j)`, `v_j^ref = α0 r_j`, clamped near S), builds the ORCA plane of each
//! pair from those reference velocities and solves the 1-D LP in α_k in closed form
//! ([`crate::lp::solve_alpha`]): `min |α − α0|` s.t. `(α r_k − (v_k^ref + u/2))·n ≥ 0`,
//! `|α| ≤ v_max`, plus the obstacle half-spaces (§1.8) as hard rows. When the interval is
//! empty, the α with the smallest largest violation (hard rows kept) is flown and
//! `STATUS_INFEASIBLE` is set; `slack` reports that violation.
use nalgebra::Vector3;
use swarm_protocol::{STATUS_INFEASIBLE, STATUS_NO_PATH};

use super::common::{self, Brain, Limits};
use super::{Decision, DroneContext, Observation, Policy, SensedNeighbour, NO_LATER_BENDS};
use crate::lp::{solve_alpha, AlphaRow, AlphaSolution};
use crate::orca::orca_pair;

/// What ORCA-α solves for one drone: where it is and flies to, and what it senses.
#[derive(Debug, Clone, Copy)]
pub struct AlphaProblem<'a> {
    /// The drone's id (orders coincident neighbours, [`common::separated`]).
    pub own_id: u32,
    /// The drone's position.
    pub own: Vector3<f64>,
    /// Its planned bend, which every neighbour is assumed to fly toward too.
    pub bend: Vector3<f64>,
    pub goal: Vector3<f64>,
    /// Canonical order expected.
    pub neighbours: &'a [SensedNeighbour],
    /// Obstacle half-spaces `(m, rhs)`: hard rows.
    pub obstacles: &'a [(Vector3<f64>, f64)],
}

/// The ORCA-α core for one drone: rows for every neighbour and obstacle half-space, then
/// the closed-form LP. Pure; reuses `rows`.
pub fn orca_alpha_solve(
    problem: &AlphaProblem,
    lim: &Limits,
    rows: &mut Vec<AlphaRow>,
) -> (Vector3<f64>, AlphaSolution) {
    let AlphaProblem {
        own_id,
        own,
        bend,
        goal,
        neighbours,
        obstacles,
    } = *problem;
    let (r_k, speed_k) = common::direction(&own, &bend, &goal, lim);
    let v_k = r_k * speed_k;
    rows.clear();
    for (m, rhs) in obstacles {
        rows.push(AlphaRow {
            a: r_k.dot(m),
            b: *rhs,
        });
    }
    let num_hard = rows.len();
    for nb in neighbours {
        let p = common::separated(&nb.relative_position_m, own_id, nb.id);
        let d_j = own + p;
        let (r_j, speed_j) = common::direction(&d_j, &bend, &goal, lim);
        let v = v_k - r_j * speed_j;
        let pair = orca_pair(&p, &v, lim.r_min_m, lim.tau_s, lim.dt_s);
        rows.push(AlphaRow {
            a: r_k.dot(&pair.n),
            b: (v_k + pair.u * 0.5).dot(&pair.n),
        });
    }
    let sol = solve_alpha(rows, num_hard, speed_k, lim.v_max_mps);
    (r_k, sol)
}

/// ORCA-α's solve-and-decide, with its reusable buffers: `orca-alpha` flies it every tick,
/// `vr-orca` falls back to it when its joint QP fails (one function, so the two cannot drift).
#[derive(Debug, Default)]
pub struct AlphaDecider {
    sorted: Vec<SensedNeighbour>,
    rows: Vec<AlphaRow>,
}

impl AlphaDecider {
    /// A decider with room for `neighbours` rows (plus obstacle rows), so deciding on a
    /// frame of up to that many neighbours never allocates.
    pub fn with_capacity(neighbours: usize) -> Self {
        AlphaDecider {
            sorted: Vec::with_capacity(neighbours),
            rows: Vec::with_capacity(neighbours + 16),
        }
    }

    /// [`orca_alpha_solve`] on the canonical neighbours of `obs`, flown toward `bend`:
    /// `status` plus `STATUS_INFEASIBLE` and the smallest largest violation as slack when
    /// the interval was empty (slack 0 otherwise). Not yet passed through
    /// [`common::finite`].
    pub fn decide(
        &mut self,
        brain: &Brain,
        obs: &Observation<'_>,
        bend: &Vector3<f64>,
        obstacles: &[(Vector3<f64>, f64)],
        mut status: u32,
    ) -> Decision {
        common::canonical(obs.neighbours, &mut self.sorted);
        let problem = AlphaProblem {
            own_id: brain.lim.drone,
            own: obs.own_position_m,
            bend: *bend,
            goal: brain.goal,
            neighbours: &self.sorted,
            obstacles,
        };
        let (r, sol) = orca_alpha_solve(&problem, &brain.lim, &mut self.rows);
        if !sol.feasible {
            status |= STATUS_INFEASIBLE;
        }
        Decision {
            velocity_mps: r * sol.alpha,
            bend_m: *bend,
            status,
            alpha_mps: sol.alpha,
            slack: if sol.feasible {
                0.0
            } else {
                sol.max_violation.max(0.0)
            },
            later_bends_m: NO_LATER_BENDS,
            bend_count: 0,
        }
    }
}

/// The `orca-alpha` policy.
#[derive(Debug)]
pub struct OrcaAlpha {
    brain: Brain,
    alpha: AlphaDecider,
    obstacles: Vec<(Vector3<f64>, f64)>,
    /// Use the obstacle half-spaces (default true).
    pub obstacle_rows: bool,
}

impl OrcaAlpha {
    /// For one drone.
    pub fn new(context: DroneContext) -> Self {
        OrcaAlpha {
            brain: Brain::new(&context),
            // Room for a full frame up front: deciding never allocates in steady state.
            alpha: AlphaDecider::with_capacity(swarm_protocol::MAX_NEIGHBOURS),
            obstacles: Vec::with_capacity(16),
            obstacle_rows: true,
        }
    }
}

impl Policy for OrcaAlpha {
    fn name(&self) -> &'static str {
        "orca-alpha"
    }

    fn decide(&mut self, obs: &Observation<'_>) -> Decision {
        let v_own = self.brain.own_velocity(obs);
        let (plan, status) = self.brain.plan(obs, &v_own);
        if status & STATUS_NO_PATH != 0 {
            return common::hover(obs, status);
        }
        if self.obstacle_rows {
            common::obstacle_half_spaces(
                &self.brain.field,
                &obs.own_position_m,
                &self.brain.lim,
                &mut self.obstacles,
            );
        } else {
            self.obstacles.clear();
        }
        let d = self
            .alpha
            .decide(&self.brain, obs, &plan.bend_m, &self.obstacles, status);
        common::with_path(common::finite(d, self.brain.lim.v_max_mps), &plan)
    }
}
