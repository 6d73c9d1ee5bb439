//! Sensor faults: noise, dropout and delay bursts applied to built frames, with draws keyed by
//! (scenario seed, drone, tick, neighbour) so that every mode distorts the same bytes.
use crate::protocol::{Neighbour, SenseFrame, MAX_NEIGHBOURS};

/// What a sensor fault does while it is active.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SensorFaultKind {
    /// Gaussian noise of this standard deviation (metres) on every axis of every sensed
    /// relative position.
    Noise(f64),
    /// Each sensed neighbour is missed with this probability.
    Dropout(f64),
    /// Neighbours' positions are as of this many ticks ago (own position is current;
    /// which neighbours are in range is decided on the current truth).
    Delay(u64),
}

/// A sensor fault burst: `kind` applies to every drone's frames for ticks `from..to`.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SensorFault {
    /// The distortion.
    pub kind: SensorFaultKind,
    /// First tick (inclusive).
    pub from_tick: u64,
    /// End tick (exclusive; `u64::MAX` = to the end of the run).
    pub to_tick: u64,
}

impl SensorFault {
    /// True while the fault applies at `tick`.
    pub fn active(&self, tick: u64) -> bool {
        (self.from_tick..self.to_tick).contains(&tick)
    }

    /// The spec text this fault parses from.
    pub fn spec(&self) -> String {
        let head = match self.kind {
            SensorFaultKind::Noise(s) => format!("noise:{s}"),
            SensorFaultKind::Dropout(p) => format!("dropout:{p}"),
            SensorFaultKind::Delay(d) => format!("delay:{d}"),
        };
        if self.from_tick == 0 && self.to_tick == u64::MAX {
            head
        } else {
            format!("{head}@{}..{}", self.from_tick, self.to_tick)
        }
    }
}

/// The longest sensor delay, ticks (the world keeps this many past positions).
pub const MAX_SENSOR_DELAY_TICKS: u64 = 100;

/// The largest delay any of `faults` asks for (how much position history to keep).
pub fn max_delay(faults: &[SensorFault]) -> usize {
    faults
        .iter()
        .map(|f| match f.kind {
            SensorFaultKind::Delay(d) => d as usize,
            _ => 0,
        })
        .max()
        .unwrap_or(0)
}

/// A uniform draw in [0, 1) keyed by `start` and `keys`: a SplitMix64 hash chain, so no RNG
/// state is carried and every mode (and every process) draws the same numbers. Used for the
/// sensor faults here and the orchestrator's random kills.
pub fn keyed_uniform(start: u64, keys: &[u64]) -> f64 {
    let mut x = start;
    for &v in keys {
        x = splitmix(x ^ v.wrapping_mul(0x9E37_79B9_7F4A_7C15));
    }
    (x >> 11) as f64 / (1u64 << 53) as f64
}

fn uniform(seed: u64, purpose: u64, drone: usize, tick: u64, other: u32, k: u64) -> f64 {
    keyed_uniform(seed, &[purpose, drone as u64, tick, u64::from(other), k])
}

fn splitmix(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// Applies the sensor faults active at the frame's tick to a frame built by
/// [`fill_frame_with`]: delay (positions from `history`, `history[k]` being the positions
/// `k + 1` ticks ago), then dropout, then noise. Draws are keyed by (seed, drone, tick,
/// neighbour), so the world and the in-process twin distort identically.
pub fn distort_frame(
    faults: &[SensorFault],
    seed: u64,
    history: &std::collections::VecDeque<Vec<[f64; 3]>>,
    drone: usize,
    frame: &mut SenseFrame,
) {
    let tick = frame.tick;
    // An iterator, not a list: distorting a frame allocates nothing.
    let active = || faults.iter().filter(|f| f.active(tick));
    if active().next().is_none() {
        return;
    }
    let own = frame.own_position_m;
    let count = (frame.neighbour_count as usize).min(MAX_NEIGHBOURS);
    let mut kept = 0;
    for k in 0..count {
        let mut nb = frame.neighbours[k];
        let mut keep = true;
        for (fi, f) in active().enumerate() {
            let purpose = 0x5E45 + fi as u64;
            match f.kind {
                SensorFaultKind::Delay(d) if d > 0 => {
                    let back = (d as usize).min(history.len());
                    if back > 0 {
                        if let Some(p) = history[back - 1].get(nb.id as usize) {
                            nb.relative_position_m = [p[0] - own[0], p[1] - own[1], p[2] - own[2]];
                        }
                    }
                }
                SensorFaultKind::Dropout(p)
                    if uniform(seed, purpose, drone, tick, nb.id, 0) < p =>
                {
                    keep = false;
                }
                SensorFaultKind::Noise(sigma) if sigma > 0.0 => {
                    for axis in 0..3 {
                        // Box–Muller from two keyed uniforms.
                        let u1 = uniform(seed, purpose, drone, tick, nb.id, 1 + 2 * axis as u64)
                            .max(f64::MIN_POSITIVE);
                        let u2 = uniform(seed, purpose, drone, tick, nb.id, 2 + 2 * axis as u64);
                        let g = (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos();
                        nb.relative_position_m[axis] += sigma * g;
                    }
                }
                _ => {}
            }
        }
        if keep {
            frame.neighbours[kept] = nb;
            kept += 1;
        }
    }
    frame.neighbours[kept..count].fill(Neighbour::EMPTY);
    frame.neighbour_count = kept as u32;
}

#[cfg(test)]
mod tests {
    use std::sync::Arc;

    use super::*;
    use crate::engine::Engine;
    use crate::protocol::Command;

    #[test]
    fn sensor_fault_specs_parse_and_print_back() {
        for spec in ["noise:0.05@100..200", "dropout:0.5", "delay:3@0..9"] {
            let f = SensorFault::parse(spec).unwrap().unwrap();
            assert_eq!(f.spec(), spec);
        }
        assert_eq!(SensorFault::parse("kill:1@2"), Ok(None));
        for bad in [
            "noise:x",
            "dropout:2",
            "delay:1000",
            "noise:0.1@5..5",
            "noise:1@a..3",
        ] {
            assert!(SensorFault::parse(bad).is_err(), "{bad}");
        }
    }

    fn flown(faults: Vec<SensorFault>, checkpoint_at: Option<u64>) -> Vec<Vec<(u32, [f64; 3])>> {
        let scenario = Arc::new(crate::scenario::builtin_default());
        let mut e = Engine::new(scenario.clone(), true);
        e.set_sensor_faults(faults);
        let mut seen = Vec::new();
        for _ in 0..30 {
            if checkpoint_at == Some(e.tick()) {
                let bytes = e.to_checkpoint().unwrap();
                e = Engine::from_checkpoint(scenario.clone(), &bytes, true).unwrap();
            }
            e.build_frames();
            seen.push(
                e.frame(0)
                    .neighbours()
                    .iter()
                    .map(|n| (n.id, n.relative_position_m))
                    .collect(),
            );
            let cmds: Vec<Option<Command>> = (0..e.drones())
                .map(|i| {
                    let mut c = Command::zero(i as u32, e.tick());
                    c.velocity_mps = [1.0, 0.0, 0.0];
                    Some(c)
                })
                .collect();
            e.apply(&cmds, &[], &[], 0);
        }
        seen
    }

    #[test]
    fn faults_are_deterministic_and_survive_a_checkpoint() {
        let faults = vec![
            SensorFault::parse("noise:0.2@2..20").unwrap().unwrap(),
            SensorFault::parse("dropout:0.5@5..25").unwrap().unwrap(),
            SensorFault::parse("delay:4@10..30").unwrap().unwrap(),
        ];
        let clean = flown(Vec::new(), None);
        let a = flown(faults.clone(), None);
        let b = flown(faults.clone(), Some(15));
        assert_eq!(
            a, b,
            "same draws, and a resumed engine builds the same frames"
        );
        assert_eq!(a[..2], clean[..2], "no distortion before the bursts");
        assert_ne!(a, clean);
        let total = |v: &[Vec<(u32, [f64; 3])>]| v.iter().map(Vec::len).sum::<usize>();
        assert!(
            total(&a[5..25]) < total(&clean[5..25]),
            "dropout drops neighbours"
        );
    }
}
