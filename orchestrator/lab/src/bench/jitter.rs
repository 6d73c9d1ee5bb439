//! Host jitter probe: a thread that sleeps 1 ms at a time while a case flies and records how
//! late it wakes. On a VM the hypervisor can pause every vCPU for tens of milliseconds; such a
//! pause delays a realtime tick whatever the emulator does, and this probe sees it too.
//! Gaps are timed on CLOCK_MONOTONIC, the clock of the world's stamps, so a stall can be
//! matched with the ticks that missed their deadline (`classify`).
//!
//! A gap shows only a pause of the vCPU the probe runs on. The hypervisor can also take the
//! *other* vCPU, the world's say, for 15 ms while the probe wakes on time; such time shows in
//! the steal counter of `/proc/stat`, which the probe reads every [`STEAL_EVERY`] and keeps
//! each rise of, with when it happened.
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Duration;

use swarm_world::clock::monotonic_ns;

use super::classify::{Stall, StealRise};
use super::steal;

/// What the probe saw (written to the multi-process case's `probe.json`).
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize)]
pub struct Jitter {
    /// Wake-ups that came later than the threshold.
    pub stalls: u64,
    /// The longest gap between two wake-ups, ms.
    pub max_gap_ms: f64,
    /// Every gap longer than the recording threshold, in time order.
    pub windows: Vec<Stall>,
    /// Every rise of the hypervisor's steal counter between two reads, in time order
    /// (empty where `/proc/stat` cannot be read).
    pub steal_rises: Vec<StealRise>,
}

/// How long the probe sleeps per step.
const STEP: Duration = Duration::from_millis(1);

/// How often the probe reads the steal counter: its resolution is 10 ms of CPU time
/// (USER_HZ = 100), so reading more often would mostly find it unchanged.
pub const STEAL_EVERY: Duration = Duration::from_millis(10);

/// Counts gaps between wake-ups longer than `threshold` and records, with their times,
/// those longer than `record` until `stop` is set.
pub fn spawn_probe(
    threshold: Duration,
    record: Duration,
    stop: Arc<AtomicBool>,
) -> std::thread::JoinHandle<Jitter> {
    let (threshold_ns, record_ns) = (threshold.as_nanos() as u64, record.as_nanos() as u64);
    std::thread::spawn(move || {
        let mut j = Jitter::default();
        let mut prev = monotonic_ns();
        let mut steal_at = (prev, steal::now());
        while !stop.load(Ordering::Relaxed) {
            std::thread::sleep(STEP);
            let now = monotonic_ns();
            if now.saturating_sub(steal_at.0) >= STEAL_EVERY.as_nanos() as u64 {
                let read = steal::now();
                if let (Some(a), Some(b)) = (steal_at.1, read) {
                    if b.steal > a.steal {
                        j.steal_rises.push(StealRise {
                            start_ns: steal_at.0,
                            end_ns: now,
                            ticks: b.steal - a.steal,
                        });
                    }
                }
                steal_at = (now, read);
            }
            let gap_ns = now.saturating_sub(prev);
            j.max_gap_ms = j.max_gap_ms.max(gap_ns as f64 / 1e6);
            if gap_ns > threshold_ns {
                j.stalls += 1;
            }
            if gap_ns > record_ns {
                j.windows.push(Stall {
                    start_ns: prev,
                    end_ns: now,
                });
            }
            prev = now;
        }
        j
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn probe_counts_gaps_over_the_threshold() {
        // A threshold below the sleep step: every wake-up is "late", so the count is the
        // number of steps taken (the probe must have run), and the gap is at least a step.
        let stop = Arc::new(AtomicBool::new(false));
        let before = monotonic_ns();
        let probe = spawn_probe(Duration::from_micros(100), Duration::ZERO, stop.clone());
        std::thread::sleep(Duration::from_millis(30));
        stop.store(true, Ordering::Relaxed);
        let j = probe.join().unwrap();
        let after = monotonic_ns();
        assert!(j.stalls >= 1, "{j:?}");
        assert!(j.max_gap_ms >= 1.0, "{j:?}");
        // With a zero recording threshold every gap is a window: consecutive, ordered, on
        // the monotonic clock between the test's own two readings.
        assert_eq!(j.windows.len() as u64, j.stalls, "{j:?}");
        assert!(j.windows.windows(2).all(|w| w[0].end_ns == w[1].start_ns));
        assert!(j
            .windows
            .iter()
            .all(|w| before <= w.start_ns && w.start_ns < w.end_ns && w.end_ns <= after));
        // Steal rises (if the hypervisor stole any meanwhile) are real rises between two
        // reads at least STEAL_EVERY apart, in time order, inside the test's readings.
        assert!(j.steal_rises.iter().all(|r| r.ticks > 0
            && before <= r.start_ns
            && r.start_ns + STEAL_EVERY.as_nanos() as u64 <= r.end_ns
            && r.end_ns <= after));
        assert!(j
            .steal_rises
            .windows(2)
            .all(|w| w[0].end_ns <= w[1].start_ns));
    }
}
