//! Catching a checkpoint up to the last recorded tick, so a restarted world resumes exactly
//! where the dead one stopped instead of flying the ticks since the checkpoint again.
//!
//! Why: agents that died (or stalled, or were restarted) after the checkpoint cannot answer
//! those ticks again, so a replay by the new world would fly them differently. The tick
//! records the orchestrator already holds are the ground truth of those ticks: every applied
//! command and every loss and re-admission. Re-applying them to the checkpointed engine
//! reproduces the dead world's state bit for bit (the step is pure); the positions of each
//! record are checked on the way.
use std::sync::Arc;

use crate::engine::{Engine, Stamps};
use crate::protocol::{codec::CodecError, Command, Event, TickRecord};
use crate::scenario::Scenario;
use crate::sim::CheckpointError;

/// A checkpoint could not be caught up with the records after it.
#[derive(Debug, thiserror::Error)]
pub enum CatchUpError {
    /// The checkpoint did not decode or is of another scenario.
    #[error(transparent)]
    Checkpoint(#[from] CheckpointError),
    /// The caught-up engine could not be encoded.
    #[error(transparent)]
    Codec(#[from] CodecError),
    /// The records do not continue the checkpoint (a gap, or another run's records).
    #[error("tick record {found} does not follow the checkpoint's tick {expected}")]
    Gap {
        /// The tick the engine is at.
        expected: u64,
        /// The record's tick.
        found: u64,
    },
    /// Re-applying a record did not reproduce it: the replay is not faithful.
    #[error("replaying tick {tick} diverges from its record at drone {drone} ({what})")]
    Diverged {
        tick: u64,
        /// The first drone that differs.
        drone: usize,
        /// Position or status.
        what: &'static str,
    },
}

/// The engine of `checkpoint` advanced through `records` (consecutive ticks from the
/// checkpoint's tick on; earlier ones are skipped), as checkpoint bytes at the tick after the
/// last record, plus each drone's status there.
pub fn catch_up(
    scenario: Arc<Scenario>,
    checkpoint: &[u8],
    records: &[TickRecord],
) -> Result<(Vec<u8>, u64, Vec<u8>), CatchUpError> {
    let mut engine = Engine::from_checkpoint(scenario, checkpoint, false)?;
    let from = engine.tick();
    for r in records.iter().filter(|r| r.tick >= from) {
        replay_tick(&mut engine, r)?;
    }
    let status = engine.state().status.clone();
    Ok((engine.to_checkpoint()?, engine.tick(), status))
}

/// Re-applies one recorded tick: its losses and re-admissions (in the order they happened),
/// the frames (they feed the sensor-delay history and the burst events), the commands.
pub fn replay_tick(engine: &mut Engine, r: &TickRecord) -> Result<(), CatchUpError> {
    let tick = engine.tick();
    if r.tick != tick || r.drones.len() != engine.drones() {
        return Err(CatchUpError::Gap {
            expected: tick,
            found: r.tick,
        });
    }
    for e in &r.events {
        match e {
            Event::AgentLost { drone, reason } => engine.mark_lost(*drone as usize, reason),
            Event::AgentRestored { drone, pid } => {
                engine.mark_restored(*drone as usize, *pid);
            }
            _ => {}
        }
    }
    let state = engine.state();
    for (i, d) in r.drones.iter().enumerate() {
        let p = state.positions_m[i];
        let same = [p.x, p.y, p.z]
            .iter()
            .zip(d.position_m)
            .all(|(a, b)| a.to_bits() == b.to_bits());
        let what = if !same {
            "position"
        } else if state.status[i] != d.status {
            "status"
        } else {
            continue;
        };
        return Err(CatchUpError::Diverged {
            tick,
            drone: i,
            what,
        });
    }
    engine.build_frames();
    let commands: Vec<Option<Command>> = r
        .drones
        .iter()
        .enumerate()
        .map(|(i, d)| {
            d.command.map(|c| Command {
                tick,
                velocity_mps: c.velocity_mps,
                bend_m: c.bend_m,
                status: c.status,
                alpha_mps: c.alpha_mps,
                slack: c.slack,
                later_bends_m: c.later_bends_m,
                bend_count: c.bend_count,
                ..Command::zero(i as u32, tick)
            })
        })
        .collect();
    let stamps = vec![Stamps::default(); engine.drones()];
    engine.apply(&commands, &stamps, &[], 0);
    Ok(())
}
