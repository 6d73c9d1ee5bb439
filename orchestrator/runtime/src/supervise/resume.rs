//! What a restarted world resumes from: the last checkpoint, caught up with the tick records
//! received since (`swarm_world::resume`), so the new world starts at the tick after the last
//! one written and no tick is flown twice (docs/faults.md, *Checkpoints and world restart*).
use std::sync::Arc;

use swarm_world::protocol::TickRecord;
use swarm_world::resume::catch_up;
use swarm_world::scenario::Scenario;

use crate::error::RunError;

/// The last checkpoint and the records of the ticks flown since.
#[derive(Debug, Default)]
pub(crate) struct ResumePoint {
    checkpoint: Option<(u64, Vec<u8>)>,
    since: Vec<TickRecord>,
}

/// A caught-up checkpoint.
pub(crate) struct Resumed {
    /// Checkpoint bytes at `tick`.
    pub bytes: Vec<u8>,
    /// The tick the restarted world flies first.
    pub tick: u64,
    /// Each drone's status at `tick`.
    pub status: Vec<u8>,
}

impl ResumePoint {
    /// A checkpoint of the state before `tick`: the records before it are no longer needed.
    pub fn checkpoint(&mut self, tick: u64, bytes: Vec<u8>) {
        self.checkpoint = Some((tick, bytes));
        self.since.clear();
    }

    /// A tick record written to the outputs.
    pub fn record(&mut self, r: &TickRecord) {
        if self.checkpoint.is_none() {
            return;
        }
        let mut r = r.clone();
        // Sensed neighbours are output only; the replay needs commands, statuses, events.
        for d in &mut r.drones {
            d.neighbours = Vec::new();
        }
        self.since.push(r);
    }

    /// The checkpoint caught up with every record since; it becomes the new checkpoint (a
    /// restarted world sends none at its first tick). None without a checkpoint.
    pub fn resume(
        &mut self,
        scenario: &Arc<Scenario>,
        log: &str,
    ) -> Result<Option<Resumed>, RunError> {
        let Some((from, bytes)) = &self.checkpoint else {
            return Ok(None);
        };
        let (bytes, tick, status) =
            catch_up(scenario.clone(), bytes, &self.since).map_err(|e| RunError::WorldExited {
                status: format!("killed; its checkpoint of tick {from} cannot be resumed: {e}"),
                log: log.to_string(),
            })?;
        self.checkpoint(tick, bytes.clone());
        Ok(Some(Resumed {
            bytes,
            tick,
            status,
        }))
    }
}
