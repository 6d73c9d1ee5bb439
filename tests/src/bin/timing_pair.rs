//! `timing-pair`: the `swarm` CLI with one more policy, `timing-channel`, which measures the
//! lockstep timing channel between two agents (docs/isolation.md, "Timing"). Drone 0's
//! agent sends a known pseudo-random bit per tick by answering late (`delay_us`, from
//! `[policy.params]`, default 2000) for a 1 and at once for a 0; drone 1's agent times the
//! gap between its frames and decodes each gap above the median as a 1 (the frame of tick
//! t + 1 comes after every answer of tick t). The other drones hover. When its agent ends,
//! drone 1 prints to its log:
//! `timing-channel: bits N errors E ber X rate_bps R capacity_bps C`, where R is bits per
//! second of wall time and C = R (1 - H(ber)), the capacity of a binary symmetric channel
//! with that error rate.
//!
//! Run: `timing-pair run SCENARIO --agents 4 --policy timing-channel --max-ticks 600`
//! (add `--realtime-hz HZ` for realtime mode).
use std::process::ExitCode;
use std::time::Instant;

use swarm_agent::nalgebra::Vector3;
use swarm_agent::{Decision, DroneContext, Observation, Policy, PolicyError, NO_LATER_BENDS};

/// The policy's name.
const NAME: &str = "timing-channel";

/// The bit the sender sends at `tick` (a fixed hash: both sides know the message).
fn bit(tick: u64) -> bool {
    let mut x = tick.wrapping_mul(0x9E37_79B9_7F4A_7C15);
    x ^= x >> 31;
    x = x.wrapping_mul(0xBF58_476D_1CE4_E5B9);
    (x >> 29) & 1 == 1
}

struct TimingChannel {
    drone: u32,
    delay: std::time::Duration,
    started: Instant,
    last: Option<(u64, Instant)>,
    /// (tick whose bit the gap carries, gap in µs).
    gaps: Vec<(u64, f64)>,
}

impl TimingChannel {
    fn new(context: DroneContext) -> Result<Self, PolicyError> {
        let delay_us = context.param_f64("delay_us")?.unwrap_or(2000.0);
        if !(delay_us.is_finite() && delay_us >= 0.0) {
            return Err(PolicyError::Param {
                key: "delay_us".into(),
                expected: "a finite number >= 0",
                found: delay_us.to_string(),
            });
        }
        Ok(TimingChannel {
            drone: context.drone,
            delay: std::time::Duration::from_micros(delay_us as u64),
            started: Instant::now(),
            last: None,
            gaps: Vec::new(),
        })
    }
}

fn entropy(p: f64) -> f64 {
    if p <= 0.0 || p >= 1.0 {
        return 0.0;
    }
    -(p * p.log2() + (1.0 - p) * (1.0 - p).log2())
}

impl Drop for TimingChannel {
    fn drop(&mut self) {
        if self.drone != 1 || self.gaps.len() < 10 {
            return;
        }
        let mut sorted: Vec<f64> = self.gaps.iter().map(|g| g.1).collect();
        sorted.sort_by(f64::total_cmp);
        let median = sorted[sorted.len() / 2];
        let errors = self
            .gaps
            .iter()
            .filter(|&&(t, gap)| (gap > median) != bit(t))
            .count();
        let n = self.gaps.len();
        let ber = errors as f64 / n as f64;
        let seconds = self.started.elapsed().as_secs_f64().max(1e-9);
        let rate = n as f64 / seconds;
        eprintln!(
            "timing-channel: bits {n} errors {errors} ber {ber:.3} rate_bps {rate:.1} capacity_bps {:.1}",
            rate * (1.0 - entropy(ber.min(0.5)))
        );
    }
}

impl Policy for TimingChannel {
    fn name(&self) -> &'static str {
        NAME
    }

    fn decide(&mut self, obs: &Observation<'_>) -> Decision {
        let now = Instant::now();
        match self.drone {
            0 if bit(obs.tick) => std::thread::sleep(self.delay),
            1 => {
                if let Some((tick, at)) = self.last {
                    if obs.tick == tick + 1 {
                        let gap = now.duration_since(at).as_secs_f64() * 1e6;
                        self.gaps.push((tick, gap));
                    }
                }
                self.last = Some((obs.tick, now));
            }
            _ => {}
        }
        Decision {
            velocity_mps: Vector3::zeros(),
            bend_m: obs.own_position_m,
            status: 0,
            alpha_mps: 0.0,
            slack: 0.0,
            later_bends_m: NO_LATER_BENDS,
            bend_count: 0,
        }
    }
}

fn main() -> ExitCode {
    let registry = swarm_agent::PolicyRegistry::builtin()
        .with(NAME, |context| Ok(Box::new(TimingChannel::new(context)?)));
    match registry {
        Ok(registry) => swarm_cli::main_with(registry),
        Err(e) => {
            eprintln!("timing-pair: {e}");
            ExitCode::from(3)
        }
    }
}
