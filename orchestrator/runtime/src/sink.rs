//! Where tick records go, in both modes: metrics, `ticks.csv`, `recording.mcap`, progress.
use std::sync::Arc;

use swarm_world::protocol::{Event, TickRecord};
use swarm_world::scenario::Scenario;

use crate::metrics::{Metrics, MetricsAccumulator};
use crate::progress::Progress;
use crate::record::{RecordError, Recorder, RecorderOptions};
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
    recorder: Option<Recorder>,
    progress: Progress,
    arrived: usize,
    lost: usize,
    last_tick: Option<u64>,
    first_at: Option<std::time::Instant>,
    last_at: Option<std::time::Instant>,
}

/// When the first and the last tick record arrived (wall clock), for throughput figures.
#[derive(Debug, Clone, Copy, Default)]
pub struct SinkTiming {
    /// First tick record.
    pub first: Option<std::time::Instant>,
    /// Last tick record.
    pub last: Option<std::time::Instant>,
    /// Tick records taken.
    pub ticks: u64,
}

/// A sink could not write.
#[derive(Debug, thiserror::Error)]
pub enum SinkError {
    /// A file of the run folder.
    #[error("writing {what} in the run folder failed: {source}")]
    Io {
        /// Which file.
        what: &'static str,
        /// Cause.
        #[source]
        source: std::io::Error,
    },
    /// The recording.
    #[error(transparent)]
    Record(#[from] RecordError),
}

fn io(what: &'static str) -> impl FnOnce(std::io::Error) -> SinkError {
    move |source| SinkError::Io { what, source }
}

impl TickSink {
    /// A sink writing into `dir`.
    pub fn new(
        dir: &RunDir,
        scenario: &Arc<Scenario>,
        opts: SinkOptions,
    ) -> Result<Self, SinkError> {
        let csv = TicksCsv::create(&dir.file("ticks.csv")).map_err(io("ticks.csv"))?;
        let recorder = if opts.record {
            Some(Recorder::create_with_options(
                &dir.file("recording.mcap"),
                scenario,
                &dir.run_id,
                RecorderOptions::for_swarm(scenario.drones()),
            )?)
        } else {
            None
        };
        Ok(TickSink {
            metrics: MetricsAccumulator::new(scenario),
            csv,
            recorder,
            progress: Progress::new(scenario.max_ticks, scenario.drones(), opts.progress),
            arrived: 0,
            lost: 0,
            last_tick: None,
            first_at: None,
            last_at: None,
        })
    }

    /// Takes one tick. A tick at or before the last one taken (a world resumed from a
    /// checkpoint re-reports ticks) is ignored, so no tick is counted twice.
    pub fn tick(&mut self, r: &TickRecord) -> Result<(), SinkError> {
        if self.last_tick.is_some_and(|t| r.tick <= t) {
            return Ok(());
        }
        self.last_tick = Some(r.tick);
        let now = std::time::Instant::now();
        self.first_at.get_or_insert(now);
        self.last_at = Some(now);
        self.metrics.absorb(r);
        for e in &r.events {
            match e {
                Event::Arrived { .. } => self.arrived += 1,
                Event::AgentLost { .. } => self.lost += 1,
                _ => {}
            }
        }
        self.csv.row(r).map_err(io("ticks.csv"))?;
        if let Some(rec) = &mut self.recorder {
            rec.write_tick(r)?;
        }
        self.progress.update(r.tick + 1, self.arrived, self.lost);
        Ok(())
    }

    /// Records an orchestrator-side event (a fault, a restart) at `tick`.
    pub fn event(
        &mut self,
        tick: u64,
        sim_time_s: f64,
        kind: &str,
        payload: &serde_json::Value,
    ) -> Result<(), SinkError> {
        if let Some(rec) = &mut self.recorder {
            rec.write_event(tick, sim_time_s, kind, payload)?;
        }
        Ok(())
    }

    /// Wall-clock arrival of the first and last tick.
    pub fn timing(&self) -> SinkTiming {
        SinkTiming {
            first: self.first_at,
            last: self.last_at,
            ticks: self.last_tick.map_or(0, |t| t + 1),
        }
    }

    /// Flushes everything; the run's metrics.
    pub fn finish(self) -> Result<Metrics, SinkError> {
        self.progress.finish();
        self.csv.finish().map_err(io("ticks.csv"))?;
        if let Some(rec) = self.recorder {
            rec.finish()?;
        }
        Ok(self.metrics.finish())
    }
}
