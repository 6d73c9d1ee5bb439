//! The engine's memory beyond the ground truth: sensor fault bursts, checkpoints and the
//! re-admission of a drone whose agent is back.
use std::sync::Arc;

use super::Engine;
use crate::protocol::{Event, FaultKind};
use crate::scenario::Scenario;
use crate::sensing::SensorFault;
use crate::sim::SimState;

/// What a world checkpoint holds: the ground truth plus the engine's own memory (sensor
/// position history, sensor faults), so a resumed engine builds the same frames.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
struct EngineCheckpoint {
    state: Vec<u8>,
    history: Vec<Vec<[f64; 3]>>,
    sensor_faults: Vec<SensorFault>,
}

impl Engine {
    /// Applies sensor fault bursts to every frame built from now on.
    pub fn set_sensor_faults(&mut self, faults: Vec<SensorFault>) {
        self.sensor_faults = faults;
    }

    /// Sensor bursts beginning or ending at the current tick become events of this tick.
    pub(super) fn sensor_fault_events(&mut self) {
        let tick = self.state.tick;
        for f in &self.sensor_faults {
            let edge = if f.from_tick == tick {
                "begins"
            } else if f.to_tick == tick {
                "ends"
            } else {
                continue;
            };
            let fault = match f.kind {
                crate::sensing::SensorFaultKind::Noise(_) => FaultKind::Noise,
                crate::sensing::SensorFaultKind::Dropout(_) => FaultKind::Dropout,
                crate::sensing::SensorFaultKind::Delay(_) => FaultKind::Delay,
            };
            self.pending_events.push(Event::FaultInjected {
                fault,
                drone: crate::protocol::NO_DRONE,
                detail: format!("{} {edge}", f.spec()),
            });
        }
    }

    /// Encodes everything needed to resume at the current tick (call between ticks).
    pub fn to_checkpoint(&self) -> Result<Vec<u8>, crate::protocol::codec::CodecError> {
        crate::protocol::codec::encode(
            "engine checkpoint",
            &EngineCheckpoint {
                state: self.state.to_checkpoint()?,
                history: self.history.iter().cloned().collect(),
                sensor_faults: self.sensor_faults.clone(),
            },
        )
    }

    /// An engine resumed from [`Engine::to_checkpoint`] bytes.
    pub fn from_checkpoint(
        scenario: Arc<Scenario>,
        bytes: &[u8],
        record_frames: bool,
    ) -> Result<Self, crate::sim::CheckpointError> {
        let c: EngineCheckpoint = crate::protocol::codec::decode("engine checkpoint", bytes)?;
        let state = SimState::from_checkpoint(&c.state, &scenario)?;
        let mut e = Self::from_state(scenario, state, record_frames);
        e.history = c.history.into_iter().collect();
        e.sensor_faults = c.sensor_faults;
        Ok(e)
    }

    /// Drone `i`'s agent is back (restarted or continued): it flies under commands again.
    pub fn mark_restored(&mut self, i: usize, pid: u32) -> bool {
        let ok = self.state.mark_restored(i);
        if ok {
            self.pending_events.push(Event::AgentRestored {
                drone: i as u32,
                pid,
            });
        }
        ok
    }
}
