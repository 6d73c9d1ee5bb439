//! The `swarm` binary's integration tests, a module per file (one binary: one link
//! instead of one per file).
#[path = "messages.rs"]
mod messages;
#[path = "slurm_array.rs"]
mod slurm_array;
#[path = "sweep_case.rs"]
mod sweep_case;
#[path = "sweep_cli.rs"]
mod sweep_cli;
