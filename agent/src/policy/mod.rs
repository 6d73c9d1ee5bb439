//! The [`Policy`] trait every controller implements; [`registry`] maps policy names to
//! implementations.
use std::sync::Arc;

use nalgebra::Vector3;
use swarm_geometry::ObstacleField;
use swarm_protocol::model::Obstacle;
use swarm_protocol::{DroneMap, MAX_LATER_BENDS};

pub mod bvc;
pub mod bvc_robust;
pub mod common;
mod fixed_compute;
pub mod orca_alpha;
pub mod orca_full;
pub mod registry;
mod straight;
pub mod vr_orca;

pub use bvc::Bvc;
pub use bvc_robust::BvcRobust;
pub use fixed_compute::{FixedCompute, FixedDelay};
pub use orca_alpha::OrcaAlpha;
pub use orca_full::OrcaFull;
pub use registry::{PolicyFactory, PolicyName, PolicyRegistry};
pub use straight::Straight;
pub use vr_orca::VrOrca;

/// One sensed neighbour, as a policy sees it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SensedNeighbour {
    /// The neighbour's id (drones can tell each other apart, but not talk).
    pub id: u32,
    /// Neighbour position minus own position, metres.
    pub relative_position_m: Vector3<f64>,
}

/// What a policy gets each tick: its sense frame, decoded. Nothing else.
#[derive(Debug, Clone, Copy)]
pub struct Observation<'a> {
    pub tick: u64,
    /// Simulated time, seconds.
    pub sim_time_s: f64,
    /// Own position, metres.
    pub own_position_m: Vector3<f64>,
    /// Neighbours in range, nearest first (ties by id).
    pub neighbours: &'a [SensedNeighbour],
}

/// What a policy answers.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Decision {
    /// Velocity command, m/s.
    pub velocity_mps: Vector3<f64>,
    /// Bend point S the drone flies toward (the goal when straight), metres.
    pub bend_m: Vector3<f64>,
    /// `STATUS_*` bits of `swarm_protocol`.
    pub status: u32,
    /// Speed along the own direction (α), m/s; 0 where not applicable.
    pub alpha_mps: f64,
    /// Slack used by the optimisation (0 when none).
    pub slack: f64,
    /// The bends after `bend_m` of a k-bend path, in flight order; the first
    /// `bend_count - 1` are meaningful, the rest 0 (`Command::later_bends_m`).
    pub later_bends_m: [Vector3<f64>; MAX_LATER_BENDS],
    /// Bends of the planned path: 0 (straight, no path, no planner), 1 up to 4.
    pub bend_count: u32,
}

impl Decision {
    /// Fly `velocity_mps` toward `bend_m` (the goal, for a policy without a planner), with
    /// no status bits, no α, no slack and no planned path (`bend_count` 0); set those with
    /// the `with_*` methods.
    pub fn toward(velocity_mps: Vector3<f64>, bend_m: Vector3<f64>) -> Decision {
        Decision {
            velocity_mps,
            bend_m,
            status: 0,
            alpha_mps: 0.0,
            slack: 0.0,
            later_bends_m: NO_LATER_BENDS,
            bend_count: 0,
        }
    }

    /// With these `STATUS_*` bits.
    pub fn with_status(self, status: u32) -> Decision {
        Decision { status, ..self }
    }

    /// With this speed along the own direction (α) and optimisation slack.
    pub fn with_alpha(self, alpha_mps: f64, slack: f64) -> Decision {
        Decision {
            alpha_mps,
            slack,
            ..self
        }
    }

    /// With a planned path of `bend_count` bends, `later_bends_m` after `bend_m`.
    pub fn with_path(
        self,
        later_bends_m: [Vector3<f64>; MAX_LATER_BENDS],
        bend_count: u32,
    ) -> Decision {
        Decision {
            later_bends_m,
            bend_count,
            ..self
        }
    }
}

/// [`Decision::later_bends_m`] of a path with at most one bend.
pub const NO_LATER_BENDS: [Vector3<f64>; MAX_LATER_BENDS] =
    [Vector3::new(0.0, 0.0, 0.0); MAX_LATER_BENDS];

/// Everything static a drone's brain knows: its id and its own map (goal, arena, obstacles,
/// limits, policy parameters; its own start, never the others').
#[derive(Debug, Clone)]
pub struct DroneContext {
    /// This drone's id.
    pub drone: u32,
    /// The map the world sent this drone.
    pub map: Arc<DroneMap>,
    /// The map's obstacles as queryable shapes.
    pub field: Arc<ObstacleField>,
}

impl DroneContext {
    /// The context of the drone `map` is for (builds the obstacle field).
    pub fn from_map(map: DroneMap) -> DroneContext {
        let obstacles: Vec<Obstacle> = map.obstacles.iter().map(Obstacle::from).collect();
        DroneContext {
            drone: map.drone,
            field: Arc::new(ObstacleField::new(&obstacles)),
            map: Arc::new(map),
        }
    }

    /// The scenario's `[policy.params]` value under `key`, as given.
    pub fn param(&self, key: &str) -> Option<&serde_json::Value> {
        self.map.policy.params.get(key)
    }

    /// `[policy.params]` `key` as a number (an integer too); `None` when absent, an error
    /// naming the key when it is something else.
    pub fn param_f64(&self, key: &str) -> Result<Option<f64>, PolicyError> {
        match self.param(key) {
            None => Ok(None),
            Some(v) => v.as_f64().map(Some).ok_or_else(|| PolicyError::Param {
                key: key.to_string(),
                expected: "a number",
                found: v.to_string(),
            }),
        }
    }
}

/// A drone's controller. Pure: the same sequence of observations gives the same decisions,
/// in any process (no clocks, no I/O, no unseeded randomness, no HashMap iteration).
pub trait Policy: Send {
    /// The policy's name as given to `--policy`.
    fn name(&self) -> &'static str;
    /// Computes this tick's command.
    fn decide(&mut self, observation: &Observation<'_>) -> Decision;
    /// This tick's command from the whole frame, or why there is none: what a policy in
    /// another language needs (the frame's flags and dropped-neighbour count; a Python
    /// policy that raised). On `Err` the agent sends nothing and ends with that error.
    /// Rust policies keep the default, which always answers with [`Policy::decide`].
    fn answer_frame(
        &mut self,
        frame: &swarm_protocol::SenseFrame,
        observation: &Observation<'_>,
    ) -> Result<Decision, String> {
        let _ = frame;
        Ok(self.decide(observation))
    }
}

/// The policy could not be built, or a registry refused a name.
#[derive(Debug, thiserror::Error)]
pub enum PolicyError {
    /// The name is not in the binary's registry.
    #[error("unknown policy {name:?}; {}choose one of: {known}", registry::did_you_mean_text(.suggestion))]
    Unknown {
        /// The name given.
        name: String,
        /// The registry's names, sorted, comma-separated.
        known: String,
        /// The registered name closest to `name`, when it looks like a typo of it.
        suggestion: Option<String>,
    },
    /// A second policy under a registered name.
    #[error("policy {name:?} is already registered: give the new policy another name")]
    Duplicate {
        /// The name given twice.
        name: String,
    },
    /// A name a registry cannot hold.
    #[error("policy name {name:?} is ill-formed ({reason}): use lowercase letters, digits and single '-' between them, starting with a letter")]
    IllFormedName {
        /// The name given.
        name: String,
        /// What is wrong with it.
        reason: String,
    },
    /// The drone's map could not be read.
    #[error("the drone's map: {0}")]
    Map(#[from] swarm_protocol::MapError),
    /// A `[policy.params]` value has the wrong type.
    #[error("policy.params.{key} must be {expected}, found {found} (fix it in the scenario's [policy.params])")]
    Param {
        /// The key under `[policy.params]`.
        key: String,
        /// What the policy accepts.
        expected: &'static str,
        /// The value given (JSON).
        found: String,
    },
}

/// Builds the policy named in the context with the built-in registry (tests and benches;
/// binaries build through their own [`PolicyRegistry`]).
pub fn make_policy(context: DroneContext) -> Result<Box<dyn Policy>, PolicyError> {
    PolicyRegistry::builtin().build(context)
}

#[cfg(test)]
mod tests {
    use super::*;
    use swarm_world::scenario::builtin_default;

    fn context_with(params: serde_json::Value) -> DroneContext {
        let mut s = builtin_default();
        let serde_json::Value::Object(params) = params else {
            unreachable!("an object")
        };
        s.policy.params = params;
        DroneContext::from_map(swarm_world::scenario::drone_map(&s, "test", 2))
    }

    #[test]
    fn params_are_read_from_the_map() {
        let c = context_with(serde_json::json!({"gain": 3, "ratio": 0.25, "mode": "fast"}));
        assert_eq!(c.drone, 2);
        assert_eq!(c.param("mode"), Some(&serde_json::json!("fast")));
        assert_eq!(c.param_f64("gain").unwrap(), Some(3.0));
        assert_eq!(c.param_f64("ratio").unwrap(), Some(0.25));
        assert_eq!(c.param_f64("absent").unwrap(), None);
        let e = c.param_f64("mode").unwrap_err().to_string();
        assert!(
            e.contains("policy.params.mode") && e.contains("\"fast\""),
            "{e}"
        );
    }
}
