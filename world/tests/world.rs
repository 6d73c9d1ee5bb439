//! The world's integration tests, a module per file
//! (one binary: one link instead of one per file). The counting allocator's tests stay
//! apart in `alloc.rs`: a global allocator is per binary.

#[path = "engine_input.rs"]
mod engine_input;
#[path = "geometry.rs"]
mod geometry;
#[path = "loss_episodes.rs"]
mod loss_episodes;
#[path = "policy_params.rs"]
mod policy_params;
#[path = "protocol_doc.rs"]
mod protocol_doc;
#[path = "quadrotor.rs"]
mod quadrotor;
#[path = "resume.rs"]
mod resume;
#[path = "scenario.rs"]
mod scenario;
#[path = "scenario_bounds.rs"]
mod scenario_bounds;
#[path = "sensing.rs"]
mod sensing;
#[path = "sim.rs"]
mod sim;
#[path = "solid.rs"]
mod solid;
#[path = "wire_layout.rs"]
mod wire_layout;
