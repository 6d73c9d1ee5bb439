//! Silent Swarm's world: the wire contract ([`protocol`]), scenarios ([`scenario`]), obstacle
//! geometry ([`geometry`]), the pure ground-truth step ([`sim`]) and sensing ([`sensing`]),
//! and the iceoryx2 node loop that runs them as `swarm world` ([`node`]).
//!
//! Only `node` (and `clock`) touch iceoryx2, files or clocks; everything else is pure and is
//! shared with the orchestrator's in-process mode.

#[cfg(feature = "test-support")]
pub mod alloc_count;
pub mod clock;
pub mod digest;
pub mod drone;
pub mod engine;
pub mod futex;
pub mod geometry;
pub mod ipc_error;
pub mod monitor;
pub mod node;
pub mod protocol;
pub mod resume;
pub mod scenario;
pub mod sensing;
pub mod session;
pub mod sim;

pub use ipc_error::IpcError;
