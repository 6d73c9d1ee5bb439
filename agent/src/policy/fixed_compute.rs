//! The fixed-time policies, which fly straight after a known time per tick:
//! - `fixed-compute` busy-spins `policy.fixed_compute_us` microseconds: a known compute load
//!   per tick, for benchmarks of the transport;
//! - `fixed-delay` sleeps that long instead: a slow planner that leaves the cores to the
//!   others, for tests and deadline experiments on a small machine (its tick lasts at least
//!   the delay, whatever the load).
//!
//! The only policies that read a clock, and only to wait: their decision does not depend on
//! it, so both fly as `straight` does, bit for bit.
use std::time::{Duration, Instant};

use super::{Decision, DroneContext, Observation, Policy, Straight};

/// The `fixed-compute` policy.
#[derive(Debug)]
pub struct FixedCompute {
    spin: Duration,
    straight: Straight,
}

impl FixedCompute {
    /// For one drone.
    pub fn new(context: DroneContext) -> Self {
        FixedCompute {
            spin: fixed_time(&context),
            straight: Straight::new(context),
        }
    }
}

/// The drone's `policy.fixed_compute_us`.
fn fixed_time(context: &DroneContext) -> Duration {
    Duration::from_micros(u64::from(context.map.policy.fixed_compute_us))
}

impl Policy for FixedCompute {
    fn name(&self) -> &'static str {
        "fixed-compute"
    }

    fn decide(&mut self, observation: &Observation<'_>) -> Decision {
        let start = Instant::now();
        while start.elapsed() < self.spin {
            std::hint::spin_loop();
        }
        self.straight.decide(observation)
    }
}

/// The `fixed-delay` policy.
#[derive(Debug)]
pub struct FixedDelay {
    delay: Duration,
    straight: Straight,
}

impl FixedDelay {
    /// For one drone.
    pub fn new(context: DroneContext) -> Self {
        FixedDelay {
            delay: fixed_time(&context),
            straight: Straight::new(context),
        }
    }
}

impl Policy for FixedDelay {
    fn name(&self) -> &'static str {
        "fixed-delay"
    }

    fn decide(&mut self, observation: &Observation<'_>) -> Decision {
        if !self.delay.is_zero() {
            std::thread::sleep(self.delay);
        }
        self.straight.decide(observation)
    }
}
