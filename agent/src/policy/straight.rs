//! `straight`: fly toward the goal at the preferred speed, ignoring everyone. The spine's
//! smoke-test policy and the lower bound of every comparison.
use nalgebra::Vector3;
use swarm_protocol::STATUS_STRAIGHT;

use super::{Decision, DroneContext, Observation, Policy, NO_LATER_BENDS};

/// Flies straight at the goal centre, slowing so as not to overshoot it within one step.
#[derive(Debug)]
pub struct Straight {
    goal_m: Vector3<f64>,
    speed_mps: f64,
    dt_s: f64,
}

impl Straight {
    /// A straight policy for the drone of `context`.
    pub fn new(context: DroneContext) -> Self {
        let s = &context.map;
        Straight {
            goal_m: Vector3::from(s.goal.centre_m),
            speed_mps: s.preferred_speed_mps,
            dt_s: s.dt_s,
        }
    }
}

impl Policy for Straight {
    fn name(&self) -> &'static str {
        "straight"
    }

    fn decide(&mut self, observation: &Observation<'_>) -> Decision {
        let to_goal = self.goal_m - observation.own_position_m;
        let distance_m = to_goal.norm();
        let velocity_mps = if distance_m > 1e-12 {
            to_goal * (self.speed_mps.min(distance_m / self.dt_s) / distance_m)
        } else {
            Vector3::zeros()
        };
        Decision {
            velocity_mps,
            bend_m: self.goal_m,
            status: STATUS_STRAIGHT,
            alpha_mps: velocity_mps.norm(),
            slack: 0.0,
            later_bends_m: NO_LATER_BENDS,
            bend_count: 0,
        }
    }
}
