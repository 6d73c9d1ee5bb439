//! Scenarios: the TOML file format, its validation into a resolved [`Scenario`], and seeded
//! generators.
mod types;
pub use types::*;
