//! Baselines in full 3-D velocity space, both aiming at the planner's bend:
//!
//! * `orca-tracked`: classic ORCA (RVO2-3D) where each neighbour's velocity is estimated from
//!   its sensed positions over recent ticks (by id) and the own velocity from own position
//!   differences; reference velocities = those estimates.
//! * `orca-zero`: reference velocity 0 for everyone (positions only): each plane reduces to
//!   `v·p̂ ≤ (‖p‖ − R)/(2τ)` (a velocity buffered-Voronoi cell; v = 0 is always feasible
//!   without overlaps).
//!
//! Both solve the f64 incremental LP ([`crate::lp::solve_velocity`]) with the obstacle
//! half-spaces as hard planes, and its min-max fallback (`STATUS_INFEASIBLE`).
use std::collections::BTreeMap;

use nalgebra::Vector3;
use swarm_protocol::STATUS_NO_PATH;

use super::common::{self, Brain, Limits};
use super::{Decision, DroneContext, Observation, Policy, SensedNeighbour};
use crate::lp::{solve_velocity, Plane, VelocitySolution};
use crate::orca::orca_pair;

/// Ticks after which an unseen neighbour's track is dropped.
const TRACK_TTL_TICKS: u64 = 5;

/// Velocity estimates of the neighbours from their sensed positions, by id.
#[derive(Debug, Clone, Default)]
pub struct Tracker {
    last: BTreeMap<u32, (u64, Vector3<f64>, Vector3<f64>)>,
}

impl Tracker {
    /// Updates with this tick's absolute positions and returns each neighbour's velocity
    /// estimate (finite difference over the ticks since it was last seen, ≤ 3; else zero).
    pub fn update(
        &mut self,
        tick: u64,
        own: &Vector3<f64>,
        neighbours: &[SensedNeighbour],
        dt: f64,
        out: &mut Vec<Vector3<f64>>,
    ) {
        out.clear();
        for nb in neighbours {
            let p = own + nb.relative_position_m;
            let v = match self.last.get(&nb.id) {
                Some(&(t, q, _)) if tick > t && tick - t <= 3 => (p - q) / ((tick - t) as f64 * dt),
                Some(&(t, _, v_prev)) if tick == t => v_prev,
                _ => Vector3::zeros(),
            };
            let v = if v.iter().all(|x| x.is_finite()) {
                v
            } else {
                Vector3::zeros()
            };
            self.last.insert(nb.id, (tick, p, v));
            out.push(v);
        }
        self.last
            .retain(|_, (t, _, _)| tick.saturating_sub(*t) <= TRACK_TTL_TICKS);
    }
}

/// What full-3-D ORCA solves for one drone: its reference and preferred velocities, and
/// what it senses with each neighbour's reference velocity.
#[derive(Debug, Clone, Copy)]
pub struct FullProblem<'a> {
    /// The drone's id (orders coincident neighbours, [`common::separated`]).
    pub own_id: u32,
    /// The own reference velocity.
    pub own_ref: Vector3<f64>,
    /// The velocity the LP steers toward.
    pub pref: Vector3<f64>,
    pub neighbours: &'a [SensedNeighbour],
    /// `refs[j]`: neighbour j's reference velocity.
    pub refs: &'a [Vector3<f64>],
    /// Obstacle half-spaces `(m, rhs)`: hard planes.
    pub obstacles: &'a [(Vector3<f64>, f64)],
}

/// The full-3-D ORCA core: planes from (own reference, neighbour references), obstacle planes
/// hard, LP toward the preferred velocity. Pure; reuses `planes`.
pub fn orca_full_solve(
    problem: &FullProblem,
    lim: &Limits,
    planes: &mut Vec<Plane>,
) -> VelocitySolution {
    let FullProblem {
        own_id,
        own_ref,
        pref,
        neighbours,
        refs,
        obstacles,
    } = *problem;
    planes.clear();
    for (m, rhs) in obstacles {
        planes.push(Plane {
            point: m * *rhs,
            normal: *m,
        });
    }
    let num_hard = planes.len();
    for (nb, v_j) in neighbours.iter().zip(refs) {
        let p = common::separated(&nb.relative_position_m, own_id, nb.id);
        let pair = orca_pair(&p, &(own_ref - v_j), lim.r_min_m, lim.tau_s, lim.dt_s);
        planes.push(pair.half_plane(&own_ref));
    }
    solve_velocity(planes, num_hard, lim.v_max_mps, &pref)
}

/// `orca-tracked` (`zero_reference = false`) or `orca-zero` (`true`).
#[derive(Debug)]
pub struct OrcaFull {
    brain: Brain,
    zero_reference: bool,
    tracker: Tracker,
    sorted: Vec<SensedNeighbour>,
    refs: Vec<Vector3<f64>>,
    planes: Vec<Plane>,
    obstacles: Vec<(Vector3<f64>, f64)>,
}

impl OrcaFull {
    /// `orca-tracked`.
    pub fn tracked(context: DroneContext) -> Self {
        Self::new(context, false)
    }

    /// `orca-zero`.
    pub fn zero(context: DroneContext) -> Self {
        Self::new(context, true)
    }

    fn new(context: DroneContext, zero_reference: bool) -> Self {
        OrcaFull {
            brain: Brain::new(&context),
            zero_reference,
            tracker: Tracker::default(),
            sorted: Vec::new(),
            refs: Vec::new(),
            planes: Vec::new(),
            obstacles: Vec::new(),
        }
    }
}

impl Policy for OrcaFull {
    fn name(&self) -> &'static str {
        if self.zero_reference {
            "orca-zero"
        } else {
            "orca-tracked"
        }
    }

    fn decide(&mut self, obs: &Observation<'_>) -> Decision {
        let v_own = self.brain.own_velocity(obs);
        common::canonical(obs.neighbours, &mut self.sorted);
        self.tracker.update(
            obs.tick,
            &obs.own_position_m,
            &self.sorted,
            self.brain.lim.dt_s,
            &mut self.refs,
        );
        let (plan, status) = self.brain.plan(obs, &v_own);
        if status & STATUS_NO_PATH != 0 {
            return common::hover(obs, status);
        }
        let (r, speed) = common::direction(
            &obs.own_position_m,
            &plan.bend_m,
            &self.brain.goal,
            &self.brain.lim,
        );
        let pref = r * speed;
        let own_ref = if self.zero_reference {
            for v in self.refs.iter_mut() {
                *v = Vector3::zeros();
            }
            Vector3::zeros()
        } else {
            v_own
        };
        common::obstacle_half_spaces(
            &self.brain.field,
            &obs.own_position_m,
            &self.brain.lim,
            &mut self.obstacles,
        );
        let problem = FullProblem {
            own_id: self.brain.lim.drone,
            own_ref,
            pref,
            neighbours: &self.sorted,
            refs: &self.refs,
            obstacles: &self.obstacles,
        };
        let sol = orca_full_solve(&problem, &self.brain.lim, &mut self.planes);
        let d = common::velocity_decision(&sol, plan.bend_m, status, self.brain.lim.v_max_mps);
        common::with_path(d, &plan)
    }
}
