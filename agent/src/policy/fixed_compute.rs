//! `fixed-compute`: busy-spins `policy.fixed_compute_us` microseconds, then flies straight.
//! For benchmarks of the transport (a known compute load per tick). The only policy that reads
//! a clock, and only to spin: its decision does not depend on it.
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
            spin: Duration::from_micros(u64::from(context.map.policy.fixed_compute_us)),
            straight: Straight::new(context),
        }
    }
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
