//! The one-bend planner (the paper's Algorithm 2, made exact and closed-loop safe).
//!
//! Minimise `L(S) = ‖S − D‖ + ‖G − S‖` over bends `S` whose legs `D→S` and `S→G` keep a
//! clearance `c = r_min + tracking_margin` from every obstacle, inside the arena. The method:
//!
//! 1. **Straight** when the segment `D→G` is clear (and its predicted trajectory verifies).
//! 2. **Informed sampling** (Gammell et al.) in the prolate spheroid with foci `D`, `G`:
//!    growing shells until a feasible bend exists, then samples inside the spheroid of the
//!    best length. The previous tick's bend is always a candidate (warm start). Draws come from
//!    a ChaCha8 stream keyed by (scenario seed, drone, tick).
//! 3. **SQP refinement** of the best distinct candidates: linearised leg-clearance constraints
//!    (witness-point gradients), a trust region, a second-order correction back to
//!    feasibility; only feasible iterates are accepted. The optimum sits on a corner of two
//!    active constraints, where pattern search stalls at ~1e-3; this reaches ~1e-9.
//! 4. **Closed-loop verification** of every bend before it is returned: the drone's own
//!    controller (fly at `α0` toward S, switch to G) and dynamics model ([`step_dynamics`])
//!    are simulated; every predicted step is within a measured tube `e` of the legs, so the
//!    trajectory's clearance is at least `min(leg clearances) − e` (a certified bound, no
//!    sampling of the trajectory against the obstacles), and every predicted point is
//!    checked against the arena. When that bound is below `c`, the planner re-plans with
//!    `c + e` (CL-RRT style) up to [`MAX_ROUNDS`] times.
//!
//! Outcomes are values ([`PlanStatus`]); nothing panics. Per tick, the warm path costs a few
//! clearance queries: straight check, re-verification and (usually one) SQP step of the
//! previous bend, and a handful of informed samples.
use std::sync::Arc;

use nalgebra::Vector3;
use rand_chacha::ChaCha8Rng;
use swarm_geometry::{segment_point_distance_m, ObstacleField};
use swarm_protocol::model::Arena;

mod closed_loop;
mod ctx;
mod graph;
mod multi;
mod refine;
mod refine_k;
mod sampling;
mod sqp;
mod types;
pub use closed_loop::{seek_velocity, step_dynamics, Prediction, PredictionBound};
use ctx::Ctx;
use refine::Eval;
pub use sampling::plan_rng;
use sampling::Spheroid;
use sqp::{refine, Path as _};
use types::bend_array;
pub use types::{Plan, PlanStatus, PlanWork, PlannerConfig, MAX_BENDS};

/// Re-planning rounds with a widened clearance after a failed closed-loop check.
pub const MAX_ROUNDS: usize = 4;
/// Candidates refined per cold plan.
const REFINE_CANDIDATES: usize = 3;
/// Shell growth factor of the feasibility search.
pub(super) const SHELL_GROWTH: f64 = 1.3;

/// Arena clearance of `p` and its gradient (the inward normal of the nearest face).
fn arena_clearance(arena: &Arena, p: &Vector3<f64>) -> (f64, Vector3<f64>) {
    let mut best = f64::INFINITY;
    let mut grad = Vector3::zeros();
    for i in 0..3 {
        let lo = p[i] - arena.min_m[i];
        if lo < best {
            best = lo;
            grad = Vector3::zeros();
            grad[i] = 1.0;
        }
        let hi = arena.max_m[i] - p[i];
        if hi < best {
            best = hi;
            grad = Vector3::zeros();
            grad[i] = -1.0;
        }
    }
    (best, grad)
}

/// The one-bend planner of one drone (keeps the previous bend between calls).
#[derive(Debug, Clone)]
pub struct Planner {
    config: PlannerConfig,
    field: Arc<ObstacleField>,
    previous: Option<Vector3<f64>>,
    /// Where the drone was when `previous` was last confirmed.
    previous_start: Option<Vector3<f64>>,
    /// The previous k-bend path's bends (`max_bends > 1` only; see `multi`).
    multi: Option<Vec<Vector3<f64>>>,
    /// Where the drone was when `multi` was last confirmed.
    multi_start: Option<Vector3<f64>>,
}

impl Planner {
    /// A planner over `field`.
    pub fn new(config: PlannerConfig, field: Arc<ObstacleField>) -> Self {
        Planner {
            config,
            field,
            previous: None,
            previous_start: None,
            multi: None,
            multi_start: None,
        }
    }

    /// The configuration.
    pub fn config(&self) -> &PlannerConfig {
        &self.config
    }

    /// The bend kept from the last call (None after a straight or no-path plan).
    pub fn previous_bend(&self) -> Option<Vector3<f64>> {
        self.previous
    }

    /// Forgets the previous bend (the next call is cold).
    pub fn reset(&mut self) {
        self.previous = None;
        self.previous_start = None;
        self.multi = None;
        self.multi_start = None;
    }

    /// Plans from `start` (moving at `start_velocity`, for the dynamics model) to `goal` at
    /// tick `tick`. Deterministic in (config, field, previous bend, inputs, tick).
    pub fn plan(
        &mut self,
        tick: u64,
        start: &Vector3<f64>,
        start_velocity: &Vector3<f64>,
        goal: &Vector3<f64>,
    ) -> Plan {
        if self.config.max_bends > 1 {
            return self.plan_multi(tick, start, start_velocity, goal);
        }
        self.plan_impl(tick, start, start_velocity, goal, false)
    }

    /// [`Planner::plan`]; `full_prediction` simulates every predicted step (tests compare).
    fn plan_impl(
        &mut self,
        tick: u64,
        start: &Vector3<f64>,
        start_velocity: &Vector3<f64>,
        goal: &Vector3<f64>,
        full_prediction: bool,
    ) -> Plan {
        let mut work = PlanWork::default();
        let no_path = |work: PlanWork| Plan {
            bend_m: *start,
            length_m: 0.0,
            status: PlanStatus::NoPath,
            predicted_clearance_m: 0.0,
            work,
            bends_m: bend_array(&[]),
            bend_count: 0,
        };
        if !start.iter().chain(goal.iter()).all(|x| x.is_finite()) {
            self.previous = None;
            return no_path(work);
        }
        let v0 = if start_velocity.iter().all(|x| x.is_finite()) {
            *start_velocity
        } else {
            Vector3::zeros()
        };
        let field = Arc::clone(&self.field);
        let cfg = self.config.clone();
        let c_nominal = cfg.r_min_m + cfg.tracking_margin_m.max(0.0);
        // Never demand more than the endpoints have (a drone already too close must still be
        // able to move away; a goal near an obstacle must stay reachable).
        let end_clear = |p: &Vector3<f64>| field.nearest(p).map_or(f64::INFINITY, |(_, d)| d);
        let c_floor = end_clear(start).min(end_clear(goal)) * (1.0 - 1e-9);
        let a_floor = arena_clearance(&cfg.arena, start)
            .0
            .min(arena_clearance(&cfg.arena, goal).0)
            .max(0.0);
        let mut c_round = c_nominal;
        let mut rng = plan_rng(cfg.seed, cfg.drone, tick);
        for round in 0..MAX_ROUNDS {
            work.rounds = round as u32 + 1;
            let mut ctx = Ctx {
                field: &field,
                arena: &cfg.arena,
                d: *start,
                goal: *goal,
                c: c_round.min(c_floor),
                c_arena: cfg.r_min_m.min(a_floor),
                work,
            };
            let result = self.search(&mut ctx, &mut rng, round == 0);
            work = ctx.work;
            let Some((bend, leg_clear, straight)) = result else {
                self.previous = None;
                return no_path(work);
            };
            let need = c_nominal.min(c_floor);
            let tol = 1e-9 * (1.0 + need);
            // A tube ≤ tol/2 passes the leg check below whatever its exact value, and an arena
            // clearance ≥ c_arena passes the arena check: the prediction may bound the rest
            // of the path in closed form once its bound decides no less than the simulation.
            let pred = if full_prediction {
                let p = self.predict(start, &v0, &bend, goal);
                PredictionBound {
                    tube_m: p.tube_m,
                    arena_clearance_m: p.arena_clearance_m,
                    steps: p.points.len() as u32,
                }
            } else {
                self.predict_bound(start, &v0, &bend, goal, 0.5 * tol, ctx.c_arena)
            };
            work.closed_loop_steps += pred.steps;
            let arena_ok = pred.arena_clearance_m >= ctx.c_arena - tol;
            // The legs keep `leg_clear` (the search clearance) and the trajectory stays within
            // the tube, so it keeps `need` when the legs keep `need + tube`: a certified check
            // by two early-exit queries.
            let check = (need + pred.tube_m - tol).max(0.0);
            let legs_ok = leg_clear >= check || {
                work.clearance_queries += 2;
                field.segment_is_clear(start, &bend, check)
                    && field.segment_is_clear(&bend, goal, check)
            };
            let bound = if legs_ok {
                need
            } else {
                leg_clear - pred.tube_m
            };
            if legs_ok && arena_ok {
                self.previous = if straight { None } else { Some(bend) };
                self.previous_start = if straight { None } else { Some(*start) };
                return Plan {
                    bend_m: bend,
                    length_m: (bend - start).norm() + (goal - bend).norm(),
                    status: if straight {
                        PlanStatus::Straight
                    } else {
                        PlanStatus::Bend
                    },
                    predicted_clearance_m: bound,
                    work,
                    bends_m: bend_array(if straight {
                        &[]
                    } else {
                        std::slice::from_ref(&bend)
                    }),
                    bend_count: usize::from(!straight),
                };
            }
            let arena_gap = (ctx.c_arena - pred.arena_clearance_m).max(0.0);
            c_round =
                c_round.max(ctx.c) + 1.1 * pred.tube_m.max(arena_gap) + 1e-6 * (1.0 + c_round);
            if c_round > c_floor {
                break;
            }
        }
        self.previous = None;
        no_path(work)
    }

    /// One search at clearance `ctx.c`: Some((bend, min leg clearance, straight)).
    fn search(
        &self,
        ctx: &mut Ctx<'_>,
        rng: &mut ChaCha8Rng,
        allow_warm: bool,
    ) -> Option<(Vector3<f64>, f64, bool)> {
        let (d, goal) = (ctx.d, ctx.goal);
        let f = (goal - d).norm();
        // 1. Straight.
        ctx.work.clearance_queries += 1;
        if f <= 1e-12 || ctx.field.segment_is_clear(&d, &goal, ctx.c) {
            return Some((goal, ctx.c, true));
        }
        let mut candidates: Vec<Eval> = Vec::new();
        // 2a. Warm: the previous bend, refined, plus a few informed samples.
        if allow_warm {
            if let Some(prev) = self.previous {
                if ctx.screen(&prev) {
                    // On the previous first leg the optimum is unchanged (same tangent line):
                    // skip the refinement; otherwise a few Newton-SQP steps re-converge.
                    let on_leg = self.previous_start.is_some_and(|d0| {
                        segment_point_distance_m(&d0, &prev, &d) <= 1e-9 * (1.0 + f)
                    });
                    let mut best = if on_leg {
                        Eval {
                            s: prev,
                            length: (prev - d).norm() + (goal - prev).norm(),
                            g: [0.0; 3],
                            grad: [Vector3::zeros(); 3],
                        }
                    } else {
                        let e = ctx.eval(&prev);
                        refine(ctx, e, 3)
                    };
                    let sph = Spheroid::new(&d, &goal, best.length);
                    for _ in 0..self.config.warm_samples {
                        ctx.work.samples += 1;
                        let s = sph.sample(rng);
                        if ctx.screen(&s) {
                            let e = ctx.eval(&s);
                            if e.feasible() {
                                let r = refine(ctx, e, self.config.max_sqp_iterations);
                                if r.length < best.length {
                                    best = r;
                                }
                            }
                        }
                    }
                    return Some((best.s, ctx.c, false));
                }
            }
        }
        ctx.work.cold = true;
        if let Some(prev) = self.previous {
            let e = ctx.eval(&prev);
            if e.feasible() {
                candidates.push(e);
            }
        }
        // 2b. Shells until something is feasible.
        let diag = ctx.arena_diag();
        let c_max = f + 2.0 * diag;
        let mut c = f * 1.02 + 1e-9;
        let n = self.config.samples;
        while candidates.is_empty() && c <= c_max * SHELL_GROWTH {
            let sph = Spheroid::new(&d, &goal, c.min(c_max));
            for _ in 0..n {
                ctx.work.samples += 1;
                let s = sph.sample(rng);
                if ctx.screen(&s) {
                    let e = ctx.eval(&s);
                    if e.feasible() {
                        candidates.push(e);
                    }
                }
            }
            c *= SHELL_GROWTH;
        }
        if candidates.is_empty() {
            return None;
        }
        // 2c. Informed samples within the best spheroid.
        let best_len = candidates
            .iter()
            .map(|e| e.length)
            .fold(f64::INFINITY, f64::min);
        let sph = Spheroid::new(&d, &goal, best_len);
        for _ in 0..n {
            ctx.work.samples += 1;
            let s = sph.sample(rng);
            if ctx.screen(&s) {
                let e = ctx.eval(&s);
                if e.feasible() {
                    candidates.push(e);
                }
            }
        }
        // 3. Refine the best distinct candidates (stable sort: ties keep sampling order).
        candidates.sort_by(|a, b| a.length.total_cmp(&b.length));
        let sep = 0.05 * f;
        let mut chosen: Vec<Eval> = Vec::new();
        for e in candidates {
            if chosen.len() >= REFINE_CANDIDATES {
                break;
            }
            if chosen.iter().all(|c| (c.s - e.s).norm() > sep) {
                chosen.push(e);
            }
        }
        let mut best: Option<Eval> = None;
        for e in chosen {
            let r = refine(ctx, e, self.config.max_sqp_iterations);
            if best.is_none_or(|b| r.length < b.length) {
                best = Some(r);
            }
        }
        best.map(|b| (b.s, ctx.c, false))
    }
}

/// Distances of `p` to the legs `a→s` and `s→g`.
fn leg_distances(
    a: &Vector3<f64>,
    s: &Vector3<f64>,
    g: &Vector3<f64>,
    p: &Vector3<f64>,
) -> (f64, f64) {
    (
        segment_point_distance_m(a, s, p),
        segment_point_distance_m(s, g, p),
    )
}

#[cfg(test)]
mod tests;
#[cfg(test)]
mod tests_kbend;
