//! Silent Swarm's world: scenarios ([`scenario`]), the pure ground-truth step ([`sim`]) and
//! sensing ([`sensing`]), the engine and monitor, and the iceoryx2 node loop that runs them
//! as `swarm world` ([`node`]). The wire contract is the `swarm-protocol` crate and the
//! obstacle geometry `swarm-geometry`, re-exported here as [`protocol`] and [`geometry`]
//! (with the protocol's [`session`], [`clock`] and [`IpcError`]) for the world's own code
//! and the orchestrator.
//!
//! Only `node` (and the protocol's clock) touch iceoryx2, files or clocks; everything else
//! is pure and is shared with the orchestrator's in-process mode.

#[cfg(feature = "test-support")]
pub mod alloc_count;
pub mod digest;
pub mod drone;
pub mod engine;
pub mod monitor;
pub mod node;
pub mod resume;
pub mod scenario;
pub mod sensing;
pub mod sim;

pub use swarm_geometry as geometry;
pub use swarm_protocol as protocol;
pub use swarm_protocol::{clock, ipc_error, session, IpcContext, IpcError};
