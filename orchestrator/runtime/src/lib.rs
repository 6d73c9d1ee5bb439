//! Silent Swarm's runtime: spawns the world and one agent process per drone, supervises them
//! (faults, restarts, the report gate), profiles each tick, records the run (MCAP writer and
//! reader) and writes its metrics; `inprocess` is the twin that flies the same run in one
//! process. No CLI here: the `swarm` binary (swarm-cli) and the lab tools (swarm-lab) call it.

pub mod agents;
pub mod cleanup;
pub mod error;
pub mod gate;
pub mod inprocess;
pub mod lean;
pub mod metrics;
pub mod plan;
pub mod progress;
pub mod provenance;
pub mod record;
pub mod run;
pub mod rundir;
pub mod sandbox;
pub mod sink;
pub mod spawn;
pub mod summary;
pub mod supervise;
pub mod token_file;
mod world_port;
