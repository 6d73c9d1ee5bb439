//! The shapes and models a drone is told about, shared by the scenario (which resolves
//! them), the map (which carries them) and the agent (which plans with them): plain data.
use serde::{Deserialize, Serialize};

mod queries;

/// A position or vector in metres, world frame, z up.
pub type Vec3 = [f64; 3];

/// The flyable box: ground at `min_m[2]`, ceiling at `max_m[2]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Arena {
    /// Lower corner (x, y, ground z), metres.
    pub min_m: Vec3,
    /// Upper corner (x, y, ceiling z), metres.
    pub max_m: Vec3,
}

/// A static obstacle.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
// Externally tagged (not `tag = "kind"`): bincode, which carries the map and checkpoints,
// cannot decode internally tagged enums.
#[serde(rename_all = "snake_case")]
pub enum Obstacle {
    /// A ball: every point within `radius_m` of `centre_m`.
    Sphere {
        /// Centre, metres.
        centre_m: Vec3,
        /// Radius, metres.
        radius_m: f64,
    },
    /// An axis-aligned box.
    Box {
        /// Centre, metres.
        centre_m: Vec3,
        /// Half extents along x, y, z, metres.
        half_extents_m: Vec3,
    },
    /// A vertical cylinder standing on `base_m` (its bottom centre).
    Cylinder {
        /// Centre of the bottom face, metres.
        base_m: Vec3,
        /// Radius, metres.
        radius_m: f64,
        /// Height, metres.
        height_m: f64,
    },
}

/// How a drone tracks its velocity command.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Dynamics {
    /// The velocity equals the command (after clamping) at once.
    Ideal,
    /// First-order lag toward the command with time constant `time_constant_s`, and an
    /// optional acceleration limit.
    FirstOrderLag {
        /// Time constant, seconds (> 0).
        time_constant_s: f64,
        /// Acceleration limit, m/s² (None = unlimited).
        accel_limit_mps2: Option<f64>,
    },
}

impl Dynamics {
    /// The model's name as written in scenario files.
    pub fn model_name(&self) -> &'static str {
        match self {
            Dynamics::Ideal => "ideal",
            Dynamics::FirstOrderLag { .. } => "first_order_lag",
        }
    }
}
