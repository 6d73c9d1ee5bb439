//! The only cross-process types of Silent Swarm, their service names and the protocol version.
//!
//! Everything that crosses a process boundary is defined here: the fixed-size `#[repr(C)]`
//! frames on the per-drone channels ([`SenseFrame`], [`Command`]), the per-tick [`TickReport`]
//! header and [`Control`] messages, the per-drone [`DroneMap`] (JSON, readable in any
//! language; layout in `docs/protocol.md`), and the bincode bodies of the report channel
//! ([`ReportBody`]), which go through [`codec`] only.
//!
//! A layout change is a protocol bump: change [`PROTOCOL_VERSION`] and every `type_name`.
#![warn(missing_docs)]

pub mod codec;
pub mod layout;
pub mod map;
pub mod report;
pub mod services;
mod status;
#[allow(unsafe_code)]
// derive(ZeroCopySend) expands to `unsafe impl`; contract: repr(C), no pointers.
mod wire;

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
