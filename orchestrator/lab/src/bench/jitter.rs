//! Host jitter probe: a thread that sleeps 1 ms at a time while a case flies and records how
//! late it wakes. On a VM the hypervisor can pause every vCPU for tens of milliseconds; such a
//! pause delays a realtime tick whatever the emulator does, and this probe sees it too.
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

/// What the probe saw.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Jitter {
    /// Wake-ups that came later than the threshold.
    pub stalls: u64,
    /// The longest gap between two wake-ups, ms.
    pub max_gap_ms: f64,
}

/// How long the probe sleeps per step.
const STEP: Duration = Duration::from_millis(1);

/// Counts gaps between wake-ups longer than `threshold` until `stop` is set.
pub fn spawn_probe(threshold: Duration, stop: Arc<AtomicBool>) -> std::thread::JoinHandle<Jitter> {
    std::thread::spawn(move || {
        let mut j = Jitter::default();
        let mut prev = Instant::now();
        while !stop.load(Ordering::Relaxed) {
            std::thread::sleep(STEP);
            let now = Instant::now();
            let gap = now - prev;
            prev = now;
            j.max_gap_ms = j.max_gap_ms.max(gap.as_secs_f64() * 1e3);
            if gap > threshold {
                j.stalls += 1;
            }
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
        let probe = spawn_probe(Duration::from_micros(100), stop.clone());
        std::thread::sleep(Duration::from_millis(30));
        stop.store(true, Ordering::Relaxed);
        let j = probe.join().unwrap();
        assert!(j.stalls >= 1, "{j:?}");
        assert!(j.max_gap_ms >= 1.0, "{j:?}");
    }
}
