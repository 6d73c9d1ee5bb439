//! A drone's own iceoryx2 domain on the world's side: the [`Drone`] service variant, whose
//! shared memory lives in the drone's folder (see `protocol::DroneLayout`).
pub use swarm_protocol::folder;
pub mod lean_static;
pub mod variant;

pub use variant::Drone;

#[cfg(test)]
mod tests;
