//! The closed-loop prediction of the one-bend planner (CL-RRT style): the drone's own
//! controller ([`seek_velocity`]) and dynamics model ([`step_dynamics`]) flown along
//! start → bend → goal, and the tube / arena bounds certified from it.
//!
//! [`Planner::predict`] simulates every step (and returns the points). The planner itself
//! calls [`Planner::predict_bound`], which simulates the same steps but stops once the
//! prediction has converged onto its final leg and bounds the rest in closed form
//! ([`tail_deviation_m`]); the bound is only used when it cannot change the plan's decision
//! (see `predict_bound`), so plans are the same as with the full simulation.
use nalgebra::Vector3;
use swarm_protocol::model::Dynamics;

use super::{arena_clearance, leg_distances, Planner};

/// One step of the drone dynamics model: new velocity from velocity `v` and command `cmd`.
/// Ideal: the command. First-order lag: exact exponential step toward the command, with the
/// change limited to `accel_limit · dt`. The position then advances by `v_new · dt`.
pub fn step_dynamics(
    dynamics: &Dynamics,
    v: &Vector3<f64>,
    cmd: &Vector3<f64>,
    dt_s: f64,
) -> Vector3<f64> {
    match *dynamics {
        Dynamics::Ideal => *cmd,
        Dynamics::FirstOrderLag {
            time_constant_s,
            accel_limit_mps2,
        } => {
            let k = lag_gain(time_constant_s, dt_s);
            let mut dv = (cmd - v) * k;
            if let Some(a) = accel_limit_mps2 {
                let max = (a * dt_s).max(0.0);
                let n = dv.norm();
                if n > max && n > 0.0 {
                    dv *= max / n;
                }
            }
            v + dv
        }
    }
}

/// The controller the prediction assumes (and the policies use without neighbours): fly at
/// `speed` toward `target`, slowing so as not to overshoot it within one step.
pub fn seek_velocity(
    p: &Vector3<f64>,
    target: &Vector3<f64>,
    speed: f64,
    dt_s: f64,
) -> Vector3<f64> {
    let d = target - p;
    let l = d.norm();
    if l > 0.0 && l.is_finite() {
        d * (speed.min(l / dt_s) / l)
    } else {
        Vector3::zeros()
    }
}

/// Per-step gain of the first-order lag: the exact exponential step `1 − e^(−dt/τ)`.
fn lag_gain(time_constant_s: f64, dt_s: f64) -> f64 {
    if time_constant_s > 0.0 {
        1.0 - (-dt_s / time_constant_s).exp()
    } else {
        1.0
    }
}

/// Result of a closed-loop prediction.
#[derive(Debug, Clone, PartialEq)]
pub struct Prediction {
    /// Predicted positions, the start first.
    pub points: Vec<Vector3<f64>>,
    /// Largest distance of a predicted step from the legs (tube radius), metres.
    pub tube_m: f64,
    /// Smallest arena clearance of a predicted point, metres.
    pub arena_clearance_m: f64,
}

/// Result of [`Planner::predict_bound`]: certified bounds of the whole predicted closed loop.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PredictionBound {
    /// Upper bound of the tube radius of [`Prediction::tube_m`], metres.
    pub tube_m: f64,
    /// Lower bound of [`Prediction::arena_clearance_m`], metres.
    pub arena_clearance_m: f64,
    /// Steps simulated, the start included (the rest was bounded in closed form).
    pub steps: u32,
}

/// Rounding allowance of a closed-form tail bound, relative to the coordinates' magnitude:
/// the simulated points carry rounding of a few ulps per step that a closed form does not
/// see (it is far below the planner's check tolerance of 1e-9 m).
pub(super) const TAIL_ROUNDING: f64 = 256.0 * f64::EPSILON;

/// How far the rest of the final phase (target = goal, the loop not yet stopped) can stray
/// from the segment `[p, goal]`, metres, in exact arithmetic; None when no bound is
/// certified (a lag still far from converged, or an acceleration limit that could engage).
///
/// Ideal: each step moves to `p + cmd·dt`, on `[p, goal]` (seek never overshoots), so every
/// later point is on `[p, goal]`: 0.
///
/// First-order lag with gain k (no clamp engaged): `v' = cmd + (1 − k)·w` with the velocity
/// error `w = v − cmd`, so a step is the ideal step (on `[p_j, goal]`, as the loop only goes
/// on while `l = ‖goal − p‖ > h = speed·dt`, where `cmd = speed·unit(goal − p)`) plus
/// `δ_j = (1 − k)·w_j·dt`; the distance to the convex `[p, goal]` thus grows by at most
/// `|δ_j|` per step. The error evolves as `w_{j+1} = (1 − k)·w_j + cmd_j − cmd_{j+1}` and,
/// with `‖x/|x| − y/|y|‖ ≤ 2‖x − y‖/|x|`, `|cmd_j − cmd_{j+1}| ≤ 2·speed·|δ_j|/l_{j+1}`, so
/// `|w_{j+1}| ≤ (1 − k)(1 + 2h/l_{j+1})·|w_j|`: a factor `q < 1` while `l ≥ R` (summed
/// as a geometric series), then multiplied step by step on the last `≤ (R + h)/(h − Δ)`
/// steps (`l > h`). `l` drops by `h ± |δ|` per step, `|δ| ≤ Δ`. The clamp stays off while `k·|w| ≤ accel·dt`, checked on the bound of `|w|`.
pub(super) fn tail_deviation_m(
    dynamics: &Dynamics,
    dt_s: f64,
    speed_mps: f64,
    distance_to_goal_m: f64,
    velocity_error_mps: f64,
) -> Option<f64> {
    let Dynamics::FirstOrderLag {
        time_constant_s,
        accel_limit_mps2,
    } = *dynamics
    else {
        return Some(0.0);
    };
    let (k, h, l0, w0) = (
        lag_gain(time_constant_s, dt_s),
        speed_mps * dt_s,
        distance_to_goal_m,
        velocity_error_mps,
    );
    if !(k > 0.0 && h > 0.0 && l0 > h && w0.is_finite() && w0 >= 0.0) {
        return None;
    }
    let one_k = 1.0 - k;
    // |w| cap: the clamp stays off, and |δ| ≤ Δ ≤ h/2 (so l keeps decreasing).
    let clamp_cap = accel_limit_mps2.map_or(f64::INFINITY, |a| (a * dt_s).max(0.0) / k);
    let step_cap = if one_k > 0.0 {
        h / (2.0 * one_k * dt_s)
    } else {
        f64::INFINITY
    };
    let w_cap = clamp_cap.min(step_cap);
    if w0 > w_cap {
        return None;
    }
    if one_k <= 0.0 {
        return Some(0.0);
    }
    // The step counts depend on an assumed cap of |w| (through Δ); try tight caps first and
    // keep the first one that the resulting bound of |w| respects.
    [w0 * 1e3, w0 * 1e8, w_cap]
        .into_iter()
        .filter(|&w| w <= w_cap)
        .find_map(|w_assumed| lag_tail_deviation(k, h, dt_s, l0, w0, w_assumed))
}

/// [`tail_deviation_m`] for one assumed cap `w_assumed ≥ w0` of the velocity error.
fn lag_tail_deviation(k: f64, h: f64, dt_s: f64, l0: f64, w0: f64, w_assumed: f64) -> Option<f64> {
    let one_k = 1.0 - k;
    let big_delta = one_k * dt_s * w_assumed;
    // Far regime: q = (1 − k)(1 + 2h/R) ≤ 1 − k/2.
    let r_far = 4.0 * h * one_k / k + h;
    let q = one_k * (1.0 + 2.0 * h / r_far);
    let n_far = if l0 > r_far {
        ((l0 - r_far) / (h + big_delta)).floor()
    } else {
        0.0
    };
    let l_up = l0 - n_far * (h - big_delta);
    let n_near = ((l_up - h).max(0.0) / (h - big_delta)).ceil();
    if n_near > 4096.0 {
        return None;
    }
    // Near regime step by step, with the lower bound of l of each step.
    let mut w = w0 * (n_far * q.ln()).exp();
    let mut sum_w = w0 / (1.0 - q);
    let mut l_low = l0 - n_far * (h + big_delta);
    for _ in 0..n_near as u32 {
        l_low = (l_low - h - big_delta).max(h);
        w *= one_k * (1.0 + 2.0 * h / l_low);
        if w.is_nan() || w > w_assumed {
            return None;
        }
        sum_w += w;
    }
    let dev = one_k * dt_s * sum_w;
    dev.is_finite().then_some(dev)
}

/// When the final-phase early exit is tried (cheap, but not free: not every step).
fn exit_due(final_steps: u32) -> bool {
    final_steps < 4 || final_steps.is_multiple_of(8)
}

/// What `simulate` reports.
struct Simulated {
    tube_m: f64,
    arena_clearance_m: f64,
    steps: u32,
}

/// Early-exit rule of [`Planner::predict_bound`].
#[derive(Clone, Copy)]
struct ExitRule {
    negligible_tube_m: f64,
    arena_needed_m: f64,
}

impl Planner {
    /// Predicts the closed loop start → bend → goal with the drone's controller
    /// ([`seek_velocity`]) and dynamics ([`step_dynamics`]), starting at `start_velocity`.
    pub fn predict(
        &self,
        start: &Vector3<f64>,
        start_velocity: &Vector3<f64>,
        bend: &Vector3<f64>,
        goal: &Vector3<f64>,
    ) -> Prediction {
        let mut points = Vec::new();
        let sim = self.simulate(start, start_velocity, bend, goal, Some(&mut points), None);
        Prediction {
            points,
            tube_m: sim.tube_m,
            arena_clearance_m: sim.arena_clearance_m,
        }
    }

    /// Certified bounds of [`Planner::predict`]'s tube and arena clearance, without
    /// simulating the whole path: once the prediction is on its final leg (target = goal) the
    /// rest is bounded in closed form — it stays within [`tail_deviation_m`] of the segment
    /// from the current point to the goal, so its tube is at most
    /// `min_i max(d_i(p), d_i(goal)) + dev` (the leg distances are convex) and its arena
    /// clearance at least `min(a(p), a(goal)) − dev` (the arena clearance is a minimum of
    /// affine functions: concave, so minimal at an endpoint of a segment; 1-Lipschitz).
    ///
    /// The closed form is used only when it cannot change a decision taken from the result:
    /// the tube bound is at most the tube so far (then it equals the full simulation's) or at
    /// most `negligible_tube_m` (a tube the planner's check accepts whatever its value), and
    /// the arena bound is at least the clearance so far (then equal) or at least
    /// `arena_needed_m`. Otherwise the simulation goes on.
    pub fn predict_bound(
        &self,
        start: &Vector3<f64>,
        start_velocity: &Vector3<f64>,
        bend: &Vector3<f64>,
        goal: &Vector3<f64>,
        negligible_tube_m: f64,
        arena_needed_m: f64,
    ) -> PredictionBound {
        let rule = ExitRule {
            negligible_tube_m,
            arena_needed_m,
        };
        let sim = self.simulate(start, start_velocity, bend, goal, None, Some(rule));
        PredictionBound {
            tube_m: sim.tube_m,
            arena_clearance_m: sim.arena_clearance_m,
            steps: sim.steps,
        }
    }

    /// The prediction loop shared by [`Planner::predict`] (every point, no exit) and
    /// [`Planner::predict_bound`] (no points, early exit): the same arithmetic step by step.
    fn simulate(
        &self,
        start: &Vector3<f64>,
        start_velocity: &Vector3<f64>,
        bend: &Vector3<f64>,
        goal: &Vector3<f64>,
        mut points: Option<&mut Vec<Vector3<f64>>>,
        exit: Option<ExitRule>,
    ) -> Simulated {
        let cfg = &self.config;
        let dt = cfg.dt_s.max(1e-6);
        let speed = cfg.speed_mps.max(1e-6);
        let ideal = matches!(cfg.dynamics, Dynamics::Ideal);
        let total = (bend - start).norm() + (goal - bend).norm();
        let lag = match cfg.dynamics {
            Dynamics::FirstOrderLag {
                time_constant_s, ..
            } => time_constant_s.max(0.0),
            Dynamics::Ideal => 0.0,
        };
        let max_steps =
            ((3.0 * total / (speed * dt)) + 20.0 * lag / dt + 100.0).min(200_000.0) as usize;
        let switch = if ideal {
            1e-9 * (1.0 + bend.norm())
        } else {
            speed * dt
        };
        let stop = if ideal {
            1e-9 * (1.0 + goal.norm())
        } else {
            speed * dt
        };
        let (mut p, mut v) = (*start, *start_velocity);
        if !v.iter().all(|x| x.is_finite()) {
            v = Vector3::zeros();
        }
        let mut to_bend = (bend - start).norm() > switch;
        if let Some(points) = points.as_deref_mut() {
            points.clear();
            points.reserve(max_steps.min(4096) + 1);
            points.push(p);
        }
        let (mut tube, mut arena_min) = (0.0f64, arena_clearance(&cfg.arena, &p).0);
        let mut prev_dist = leg_distances(start, bend, goal, &p);
        let mut steps = 1u32;
        let mut final_steps = 0u32;
        // Constant parts of the tail bound.
        let goal_dist = leg_distances(start, bend, goal, goal);
        let goal_arena = arena_clearance(&cfg.arena, goal).0;
        let scale = [start, bend, goal]
            .iter()
            .flat_map(|x| x.iter())
            .fold(1.0f64, |m, x| m.max(x.abs()));
        for _ in 0..max_steps {
            if to_bend && ((bend - p).norm() <= switch || (bend - p).dot(&(bend - start)) <= 0.0) {
                to_bend = false;
            }
            let target = if to_bend { bend } else { goal };
            if !to_bend && (goal - p).norm() <= stop {
                break;
            }
            let cmd = seek_velocity(&p, target, speed, dt);
            if let Some(rule) = exit {
                if target == goal {
                    if exit_due(final_steps) {
                        let allow = TAIL_ROUNDING * (scale + p.amax());
                        let dev = tail_deviation_m(
                            &cfg.dynamics,
                            dt,
                            speed,
                            (goal - p).norm(),
                            (v - cmd).norm(),
                        );
                        if let Some(dev) = dev {
                            let slack = dev + allow;
                            let tail_tube = prev_dist
                                .0
                                .max(goal_dist.0)
                                .min(prev_dist.1.max(goal_dist.1))
                                + slack;
                            let tail_arena =
                                arena_clearance(&cfg.arena, &p).0.min(goal_arena) - slack;
                            let tube_ok = tail_tube <= tube || tail_tube <= rule.negligible_tube_m;
                            let arena_ok =
                                tail_arena >= arena_min || tail_arena >= rule.arena_needed_m;
                            if tube_ok && arena_ok {
                                return Simulated {
                                    tube_m: tube.max(tail_tube),
                                    arena_clearance_m: arena_min.min(tail_arena),
                                    steps,
                                };
                            }
                        }
                    }
                    final_steps += 1;
                }
            }
            v = step_dynamics(&cfg.dynamics, &v, &cmd, dt);
            let q = p + v * dt;
            let dist = leg_distances(start, bend, goal, &q);
            // Tube bound of the step p→q: the distance to each (convex) leg is convex along
            // the step, so every point of it is within max(d_i(p), d_i(q)) of leg i.
            let bound = dist.0.max(prev_dist.0).min(dist.1.max(prev_dist.1));
            tube = tube.max(bound);
            arena_min = arena_min.min(arena_clearance(&cfg.arena, &q).0);
            p = q;
            prev_dist = dist;
            steps += 1;
            if let Some(points) = points.as_deref_mut() {
                points.push(p);
            }
        }
        Simulated {
            tube_m: tube,
            arena_clearance_m: arena_min,
            steps,
        }
    }
}
