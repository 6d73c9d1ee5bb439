//! Silent Swarm's protocol crate: what an agent shares with the world, and nothing of the
//! world process itself. An agent (built-in, a user's Rust crate on `swarm-agent`) links
//! this crate and `swarm-geometry`, never `swarm-world`; it is also the surface the agent
//! sandbox has to allow (docs/isolation.md).
//!
//! Everything that crosses a process boundary is defined here: the fixed-size `#[repr(C)]`
//! frames on the per-drone channels ([`SenseFrame`], [`Command`]), the per-tick [`TickReport`]
//! header and [`Control`] messages, the per-drone [`DroneMap`] (JSON, readable in any
//! language; layout in `docs/protocol.md`), and the bincode bodies of the report channel
//! ([`ReportBody`]), which go through [`codec`] only.
//!
//! Besides: the shapes and models a map carries ([`model`]), the tick board's both sides
//! ([`board`]), the session token and parent-death handling ([`session`]), the drone
//! folders ([`folder`]), the monotonic clock ([`clock`]) and the errors of iceoryx2 calls
//! ([`IpcError`]).
//!
//! A layout change is a protocol bump: change [`PROTOCOL_VERSION`] and every `type_name`.
#![warn(missing_docs)]

pub mod board;
pub mod clock;
pub mod codec;
pub mod folder;
#[allow(unsafe_code)]
mod futex;
pub mod ipc_error;
pub mod layout;
pub mod map;
pub mod model;
pub mod report;
pub mod services;
pub mod session;
mod status;
#[allow(unsafe_code)]
// derive(ZeroCopySend) expands to `unsafe impl`; contract: repr(C), no pointers.
mod wire;

pub use ipc_error::{IpcContext, IpcError};
pub use map::*;
pub use report::*;
pub use services::*;
pub use status::status_name;
pub use wire::*;

/// Version of the wire protocol; part of every service name and every `type_name`.
pub const PROTOCOL_VERSION: u32 = 4;

/// Capacity of [`SenseFrame::neighbours`]: at most this many neighbours per frame, nearest first.
pub const MAX_NEIGHBOURS: usize = 255;

/// The largest swarm the protocol holds (drone ids are `0..MAX_DRONES`).
pub const MAX_DRONES: usize = 4096;

/// How long an agent waits for its drone's channels to appear, seconds (the Rust agent;
/// the Python SDK's `attach_timeout_s` default is the same).
pub const ATTACH_TIMEOUT_S: f64 = 30.0;

/// An agent that gets no frame for this long exits: its world is gone, seconds (the Python
/// SDK's `idle_timeout_s` default is the same).
pub const IDLE_TIMEOUT_S: f64 = 120.0;
