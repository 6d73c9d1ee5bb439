//! `potential-field`: an example policy written outside the project's policy module, the
//! way a user writes one. Each tick it adds
//!
//! * an attractive pull toward the goal centre at the preferred speed (slowing so as not to
//!   overshoot it within one step), and
//! * a repulsive push away from every sensed neighbour closer than the influence radius
//!   (`3 × r_min`), and away from the nearest obstacle surface closer than that radius: at
//!   distance d the push is `repulsion_gain × (1 − d / radius)` m/s, so it fades linearly to
//!   zero at the radius,
//!
//! then clamps the sum to `v_max`. `repulsion_gain` (m/s) comes from the scenario's
//! `[policy.params]` (default [`DEFAULT_REPULSION_GAIN_MPS`]; a wrong type or a negative
//! value is refused, naming the key).
//!
//! Pure and deterministic: it reads only the observation and its context, keeps no clock and
//! draws no random number, and sums the neighbours in the observation's order (nearest
//! first, ties by id), so multi-process and in-process runs fly bit for bit the same.
//! No guarantee of separation: a potential field can deadlock or be pushed through another
//! drone's safety distance; it is an example, not a safe controller.
use swarm_agent::nalgebra::Vector3;
use swarm_agent::{Decision, DroneContext, Observation, Policy, PolicyError};

/// The policy's name in the registry.
pub const NAME: &str = "potential-field";

/// `repulsion_gain` when `[policy.params]` does not set it, m/s.
pub const DEFAULT_REPULSION_GAIN_MPS: f64 = 1.5;

/// The influence radius of a neighbour or obstacle, in multiples of `r_min`.
pub const RADIUS_PER_R_MIN: f64 = 3.0;

/// One drone's potential-field controller.
#[derive(Debug)]
pub struct PotentialField {
    drone: u32,
    goal_m: Vector3<f64>,
    preferred_speed_mps: f64,
    v_max_mps: f64,
    dt_s: f64,
    radius_m: f64,
    repulsion_gain_mps: f64,
    /// The map and the obstacles as queryable shapes.
    context: DroneContext,
}

impl PotentialField {
    /// The controller of the drone of `context`; refuses a `repulsion_gain` that is not a
    /// finite number ≥ 0 (the error names the key).
    pub fn new(context: DroneContext) -> Result<PotentialField, PolicyError> {
        let repulsion_gain_mps = context
            .param_f64("repulsion_gain")?
            .unwrap_or(DEFAULT_REPULSION_GAIN_MPS);
        if !(repulsion_gain_mps.is_finite() && repulsion_gain_mps >= 0.0) {
            return Err(PolicyError::Param {
                key: "repulsion_gain".into(),
                expected: "a finite number >= 0",
                found: repulsion_gain_mps.to_string(),
            });
        }
        let s = context.map.clone();
        Ok(PotentialField {
            drone: context.drone,
            goal_m: Vector3::from(s.goal.centre_m),
            preferred_speed_mps: s.preferred_speed_mps.min(s.v_max_mps),
            v_max_mps: s.v_max_mps,
            dt_s: s.dt_s.max(1e-6),
            radius_m: RADIUS_PER_R_MIN * s.r_min_m,
            repulsion_gain_mps,
            context,
        })
    }

    /// The push away from something at `offset_m` (its position minus ours), distance `d`.
    fn push(&self, offset_m: &Vector3<f64>, d: f64, other: u32) -> Vector3<f64> {
        if d >= self.radius_m {
            return Vector3::zeros();
        }
        // Coincident: no direction to push along, so split by id (the other drone does the
        // opposite), deterministically.
        let away = if d > 1e-9 {
            -offset_m / d
        } else if self.drone < other {
            -Vector3::x()
        } else {
            Vector3::x()
        };
        away * (self.repulsion_gain_mps * (1.0 - d / self.radius_m))
    }
}

impl Policy for PotentialField {
    fn name(&self) -> &'static str {
        NAME
    }

    fn decide(&mut self, observation: &Observation<'_>) -> Decision {
        let own_m = observation.own_position_m;
        let to_goal = self.goal_m - own_m;
        let goal_distance_m = to_goal.norm();
        let mut velocity_mps = if goal_distance_m > 1e-12 {
            to_goal * (self.preferred_speed_mps.min(goal_distance_m / self.dt_s) / goal_distance_m)
        } else {
            Vector3::zeros()
        };
        for n in observation.neighbours {
            let d = n.relative_position_m.norm();
            velocity_mps += self.push(&n.relative_position_m, d, n.id);
        }
        let field = &self.context.field;
        if let Some((k, d)) = field.nearest(&own_m) {
            if let Some(closest_m) = field.closest_point_m(k, &own_m) {
                // Inside an obstacle (d = 0) the closest point is our own position: no push.
                if d > 0.0 {
                    velocity_mps += self.push(&(closest_m - own_m), d, u32::MAX);
                }
            }
        }
        let speed_mps = velocity_mps.norm();
        if speed_mps > self.v_max_mps {
            velocity_mps *= self.v_max_mps / speed_mps;
        }
        // No planner: no status bits, no path beyond the goal as the bend.
        Decision::toward(velocity_mps, self.goal_m)
    }
}
