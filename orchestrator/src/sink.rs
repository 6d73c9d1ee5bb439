//! Where tick records go, in both modes: metrics, `ticks.csv`, the recording, progress.
use std::sync::Arc;

use swarm_world::protocol::TickRecord;
use swarm_world::scenario::Scenario;

use crate::metrics::{Metrics, MetricsAccumulator};
use crate::rundir::{RunDir, TicksCsv};

/// What a run writes besides metrics.
#[derive(Debug, Clone, Copy)]
pub struct SinkOptions {
    /// Write `recording.mcap`.
    pub record: bool,
    /// Show a progress bar (only on a terminal).
    pub progress: bool,
}

/// Consumes every tick record of a run.
pub struct TickSink {
    metrics: MetricsAccumulator,
    csv: TicksCsv,
    arrived: u64,
    lost: u64,
}

/// A sink could not write.
#[derive(Debug, thiserror::Error)]
#[error("writing {what} in the run folder failed: {source}")]
pub struct SinkError {
    what: &'static str,
    #[source]
    source: std::io::Error,
}

impl TickSink {
    /// A sink writing into `dir`.
    pub fn new(
        dir: &RunDir,
        scenario: &Arc<Scenario>,
        _opts: SinkOptions,
    ) -> Result<Self, SinkError> {
        let csv = TicksCsv::create(&dir.file("ticks.csv")).map_err(|source| SinkError {
            what: "ticks.csv",
            source,
        })?;
        Ok(TickSink {
            metrics: MetricsAccumulator::new(scenario),
            csv,
            arrived: 0,
            lost: 0,
        })
    }

    /// Takes one tick.
    pub fn tick(&mut self, r: &TickRecord) -> Result<(), SinkError> {
        self.metrics.absorb(r);
        for e in &r.events {
            match e {
                swarm_world::protocol::Event::Arrived { .. } => self.arrived += 1,
                swarm_world::protocol::Event::AgentLost { .. } => self.lost += 1,
                _ => {}
            }
        }
        self.csv.row(r).map_err(|source| SinkError {
            what: "ticks.csv",
            source,
        })
    }

    /// Flushes everything; the run's metrics.
    pub fn finish(self) -> Result<Metrics, SinkError> {
        self.csv.finish().map_err(|source| SinkError {
            what: "ticks.csv",
            source,
        })?;
        Ok(self.metrics.finish())
    }
}
