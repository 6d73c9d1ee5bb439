//! The planner's configuration and results (module docs of [`super`]).
use nalgebra::Vector3;
use swarm_protocol::model::{Arena, Dynamics};
use swarm_protocol::DroneMap;

/// The most bends a plan can carry (the scenario validation's cap of `policy.max_bends`).
pub const MAX_BENDS: usize = 4;

/// Planner parameters (from the drone's map; see [`PlannerConfig::from_map`]).
#[derive(Debug, Clone, PartialEq)]
pub struct PlannerConfig {
    /// Safety distance to obstacle surfaces, metres.
    pub r_min_m: f64,
    /// Extra clearance for tracking error, metres.
    pub tracking_margin_m: f64,
    /// Informed samples per shell on a cold plan.
    pub samples: u32,
    /// Informed samples per warm plan (besides the previous bend).
    pub warm_samples: u32,
    /// SQP iterations per candidate (cold).
    pub max_sqp_iterations: u32,
    /// Cruise speed of the predicted closed loop (α0), m/s.
    pub speed_mps: f64,
    /// Prediction step (the scenario's dt), seconds.
    pub dt_s: f64,
    /// The drone's dynamics model.
    pub dynamics: Dynamics,
    /// Scenario seed.
    pub seed: u64,
    /// This drone.
    pub drone: u32,
    /// Flyable box.
    pub arena: Arena,
    /// Most bends of a path (1 = the one-bend planner alone; see `kbend`).
    pub max_bends: usize,
}

impl PlannerConfig {
    /// The configuration of the drone `map` is for.
    pub fn from_map(map: &DroneMap) -> Self {
        PlannerConfig {
            r_min_m: map.r_min_m,
            tracking_margin_m: map.policy.tracking_margin_m,
            samples: map.policy.planner_samples.max(1),
            warm_samples: 4,
            max_sqp_iterations: 60,
            speed_mps: map.preferred_speed_mps,
            dt_s: map.dt_s,
            dynamics: Dynamics::from(map.dynamics),
            seed: map.seed,
            drone: map.drone,
            arena: Arena::from(&map.arena),
            max_bends: (map.policy.max_bends as usize).clamp(1, MAX_BENDS),
        }
    }
}

/// What the planner found.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PlanStatus {
    /// The goal is visible with clearance: `S = G`.
    Straight,
    /// A bent path: `S ≠ G` is its first bend (`Plan::bends` has them all).
    Bend,
    /// No verified path with at most `max_bends` bends exists (within the search); the
    /// bend is the start (hover).
    NoPath,
}

/// Work done by one call (for benchmarks and reports).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct PlanWork {
    /// Informed samples drawn.
    pub samples: u32,
    /// Segment clearance queries (each over the whole field).
    pub clearance_queries: u32,
    /// SQP iterations.
    pub sqp_iterations: u32,
    /// Closed-loop prediction steps simulated.
    pub closed_loop_steps: u32,
    /// Clearance rounds (1 unless the closed-loop check widened the clearance).
    pub rounds: u32,
    /// True when the warm path (previous bend) did not suffice and a cold search ran.
    pub cold: bool,
}

/// A plan.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Plan {
    /// The bend S (the goal when straight, the start when no path).
    pub bend_m: Vector3<f64>,
    /// `‖S − D‖ + ‖G − S‖` (0 when no path).
    pub length_m: f64,
    /// Outcome.
    pub status: PlanStatus,
    /// Certified lower bound of the predicted trajectory's obstacle clearance, metres
    /// (`+inf` without obstacles; 0 when no path).
    pub predicted_clearance_m: f64,
    /// Work counters.
    pub work: PlanWork,
    /// Every bend in flight order (`bends_m[0] == bend_m` when bent); the first
    /// `bend_count` are meaningful.
    pub bends_m: [Vector3<f64>; MAX_BENDS],
    /// Number of bends: 0 (straight, no path), 1 (one-bend) up to `max_bends`.
    pub bend_count: usize,
}

impl Plan {
    /// The bends in flight order.
    pub fn bends(&self) -> &[Vector3<f64>] {
        &self.bends_m[..self.bend_count]
    }
}

/// The bend array of a plan whose bends are `bends` (at most [`MAX_BENDS`]).
pub(super) fn bend_array(bends: &[Vector3<f64>]) -> [Vector3<f64>; MAX_BENDS] {
    let mut out = [Vector3::zeros(); MAX_BENDS];
    for (o, b) in out.iter_mut().zip(bends) {
        *o = *b;
    }
    out
}
