//! Silent Swarm's agent: one drone's brain. The pure core ([`planner`], [`orca`], [`lp`],
//! [`policy`]) takes its inputs and time as values; only `node` touches iceoryx2.

pub mod answered;
pub mod lp;
pub mod node;
pub mod orca;
pub mod planner;
pub mod policy;

/// The vector types of [`Observation`] and [`Decision`], for policies written in other crates.
pub use nalgebra;
/// What an agent shares with the world (the map, the `STATUS_*` bits of a decision), for
/// policies written in other crates; the agent links it, never the world process.
pub use swarm_protocol as protocol;

pub use policy::{
    make_policy, Decision, DroneContext, Observation, Policy, PolicyError, PolicyName,
    PolicyRegistry, SensedNeighbour, NO_LATER_BENDS,
};
