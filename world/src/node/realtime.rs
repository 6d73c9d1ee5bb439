//! Realtime mode: the world ticks at a fixed rate on an absolute schedule (tick k starts at
//! `t0 + k / hz`, whatever the previous ticks cost) and waits for commands only until the
//! tick's deadline, the start of the next tick.
use std::time::{Duration, Instant};

/// The tick schedule of a realtime run.
#[derive(Debug)]
pub struct Schedule {
    t0: Instant,
    period: Duration,
    first_tick: u64,
    last_answer: Vec<Instant>,
}

impl Schedule {
    /// A schedule at `hz` whose first tick is `first_tick` (non-zero for a resumed world),
    /// starting now.
    pub fn new(hz: f64, first_tick: u64, drones: usize) -> Self {
        let now = Instant::now();
        Schedule {
            t0: now,
            period: Duration::from_secs_f64(1.0 / hz),
            first_tick,
            last_answer: vec![now; drones],
        }
    }

    fn start(&self, tick: u64) -> Instant {
        let k = tick.saturating_sub(self.first_tick);
        self.t0 + self.period.mul_f64(k as f64)
    }

    /// Sleeps until tick `tick` is due (returns at once when the world is behind).
    pub fn sleep_until_start(&self, tick: u64) {
        let due = self.start(tick);
        let now = Instant::now();
        if due > now {
            std::thread::sleep(due - now);
        }
    }

    /// The instant by which tick `tick`'s commands must be in.
    pub fn deadline(&self, tick: u64) -> Instant {
        self.start(tick + 1)
    }

    /// Drone `i` was heard from (a command in time or late).
    pub fn answered(&mut self, i: usize) {
        self.last_answer[i] = Instant::now();
    }

    /// How long drone `i` has been silent.
    pub fn silent_for(&self, i: usize) -> Duration {
        self.last_answer[i].elapsed()
    }
}
