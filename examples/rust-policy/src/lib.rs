//! An example of a policy written outside Silent Swarm, and the binary `my-swarm` that flies
//! it: the full `swarm` CLI with `potential-field` registered next to the built-in policies
//! (see docs/agents.md, "Write your own agent in Rust").

pub mod potential_field;

pub use potential_field::PotentialField;
