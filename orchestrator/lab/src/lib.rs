//! Silent Swarm's lab tools, built on the runtime: `sweep` (a grid of runs), `bench` (latency
//! and jitter tables), `report` (the self-contained HTML page; the only user of plotters) and
//! `replay` (metrics recomputed from a recording).

pub mod bench;
pub mod flatten;
mod font;
pub mod replay;
pub mod report;
pub mod sweep;
