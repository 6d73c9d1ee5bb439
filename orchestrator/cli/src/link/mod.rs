//! Silent Swarm across hosts: iceoryx2's link over Zenoh (`iceoryx2-link`, a prototype by
//! its authors) carrying ONLY the remote drones' own channels. Built only with the `zenoh`
//! feature (about 460 more crates). See docs/remote.md.
//!
//! - [`world_side`]: `swarm link --listen`, spawned by `swarm run --remote-drones` as the
//!   "agent" of ONE remote drone on the world's host.
//! - [`agents_side`]: `swarm agents`, on the agents' host: the other half of every remote
//!   drone's link, plus the agents themselves (each with its token on stdin).
//! - [`filter`]: which services cross (pure).

pub mod agents_side;
mod drone_links;
mod error;
pub mod filter;
mod map_keeper;
mod runner;
pub mod world_side;
mod zconfig;

pub use error::LinkError;
