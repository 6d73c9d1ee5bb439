//! Sorts a realtime run's deadline misses into *host* misses (the machine, not the
//! emulator, lost the time: the tick's window overlaps a stall the host jitter probe saw, or
//! the hypervisor provably stole at least [`STEAL_HOST_MS`] of vCPU time around it) and
//! *emulator* misses (everything else, including a miss whose time is unknown). Pure: it
//! takes the windows, the stalls and the steal rises as values.
use swarm_runtime::metrics::MissTick;

/// Slack on each side of a tick's window, ns: the probe sleeps 1 ms per step, so a stall
/// it reports can start up to a step before or end up to a step after the real one; a
/// second millisecond covers the clock reads around the world's stamps.
pub const TOLERANCE_NS: u64 = 2_000_000;

/// A stall the probe saw, on CLOCK_MONOTONIC, ns.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
pub struct Stall {
    /// The wake-up before the gap.
    pub start_ns: u64,
    /// The late wake-up.
    pub end_ns: u64,
}

/// The steal counter of `/proc/stat` rose by `ticks` (of 10 ms) between two reads of the
/// probe, on CLOCK_MONOTONIC, ns.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
pub struct StealRise {
    /// The read before.
    pub start_ns: u64,
    /// The read that saw the rise.
    pub end_ns: u64,
    /// How many clock ticks (USER_HZ, 10 ms each) of stolen CPU time were added.
    pub ticks: u64,
}

/// Stolen vCPU time that makes a miss the host's: one full tick period of one of the two
/// vCPUs at 100 Hz, half of one at 50 Hz.
pub const STEAL_HOST_MS: u64 = 10;

/// The counter is cumulative and counts in 10 ms steps, so one step between two reads may
/// stand for any amount of steal up to 10 ms; k steps prove at least (k − 1) × 10 ms.
/// Two steps in the reads around a window therefore prove [`STEAL_HOST_MS`] stolen there.
const STEAL_HOST_TICKS: u64 = STEAL_HOST_MS / 10 + 1;

/// What one miss tick was.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
pub enum MissClass {
    /// A probe stall overlaps its window.
    #[serde(rename = "host")]
    Host,
    /// No stall, but proven steal around it.
    #[serde(rename = "host (steal)")]
    HostSteal,
    /// Neither.
    #[serde(rename = "emulator")]
    Emulator,
}

/// Deadline misses by cause.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct MissClasses {
    /// Misses in a tick whose window overlaps a probe stall or proven steal.
    pub host: u64,
    /// Of `host`, those that only the steal counter explains (no probe stall overlaps).
    pub host_steal: u64,
    /// The others.
    pub emulator: u64,
    /// The first ticks with emulator misses (at most [`MAX_LISTED`]), to look at.
    pub emulator_ticks: Vec<u64>,
    /// The class of each miss tick, in the order they were given.
    pub per_tick: Vec<MissClass>,
}

/// How many emulator-miss ticks [`MissClasses::emulator_ticks`] keeps.
pub const MAX_LISTED: usize = 32;

/// Classifies each miss tick: its window runs from the tick's scheduled start (the earlier
/// of its first frame out and one period before the instant the world gave up waiting) to
/// that instant (the deadline, or a little after it when the world woke late), widened by
/// [`TOLERANCE_NS`] on both sides; the host's when a stall overlaps it, or when the steal
/// rises of the reads that overlap it add up to the two counter steps that prove
/// [`STEAL_HOST_MS`] stolen. `stalls` and `rises` need not be sorted.
pub fn classify(
    misses: &[MissTick],
    stalls: &[Stall],
    rises: &[StealRise],
    period_ns: u64,
) -> MissClasses {
    let mut c = MissClasses::default();
    for t in misses {
        let known = t.gave_up_ns > 0;
        let mut start = t.gave_up_ns.saturating_sub(period_ns);
        if t.first_send_ns > 0 {
            start = start.min(t.first_send_ns);
        }
        let from = start.saturating_sub(TOLERANCE_NS);
        let to = t.gave_up_ns.saturating_add(TOLERANCE_NS);
        let stalled = known && stalls.iter().any(|s| s.start_ns <= to && s.end_ns >= from);
        let stolen: u64 = rises
            .iter()
            .filter(|r| known && r.start_ns <= to && r.end_ns >= from)
            .map(|r| r.ticks)
            .sum();
        let class = if stalled {
            MissClass::Host
        } else if stolen >= STEAL_HOST_TICKS {
            MissClass::HostSteal
        } else {
            MissClass::Emulator
        };
        match class {
            MissClass::Host => c.host += t.misses,
            MissClass::HostSteal => {
                c.host += t.misses;
                c.host_steal += t.misses;
            }
            MissClass::Emulator => {
                c.emulator += t.misses;
                if c.emulator_ticks.len() < MAX_LISTED {
                    c.emulator_ticks.push(t.tick);
                }
            }
        }
        c.per_tick.push(class);
    }
    c
}

#[cfg(test)]
mod tests {
    use super::*;

    const MS: u64 = 1_000_000;
    const PERIOD: u64 = 20 * MS;

    fn miss(tick: u64, misses: u64, gave_up_ms: u64) -> MissTick {
        MissTick {
            tick,
            misses,
            // The world started sending at the scheduled start.
            first_send_ns: (gave_up_ms * MS).saturating_sub(PERIOD),
            gave_up_ns: gave_up_ms * MS,
        }
    }

    fn stall(a_ms: u64, b_ms: u64) -> Stall {
        Stall {
            start_ns: a_ms * MS,
            end_ns: b_ms * MS,
        }
    }

    #[test]
    fn a_miss_inside_a_stall_is_the_hosts_and_one_far_from_any_is_the_emulators() {
        // Tick 5's window is [980, 1000] ms; the stall [985, 1010] overlaps it.
        // Tick 9's window is [1980, 2000] ms: no stall near it.
        let c = classify(
            &[miss(5, 3, 1000), miss(9, 2, 2000)],
            &[stall(985, 1010)],
            &[],
            PERIOD,
        );
        assert_eq!(c.host, 3);
        assert_eq!(c.emulator, 2);
        assert_eq!(c.emulator_ticks, vec![9]);
        assert_eq!(c.per_tick, vec![MissClass::Host, MissClass::Emulator]);
    }

    #[test]
    fn the_tolerance_is_two_milliseconds_on_each_side() {
        // Window [980, 1000] ms widened to [978, 1002] ms.
        let ticks = [miss(1, 1, 1000)];
        let host = |s: Stall| classify(&ticks, &[s], &[], PERIOD).host;
        assert_eq!(host(stall(1001, 1030)), 1, "starts 1 ms after the deadline");
        assert_eq!(host(stall(1003, 1030)), 0, "starts 3 ms after the deadline");
        assert_eq!(host(stall(950, 979)), 1, "ends 1 ms before the window");
        assert_eq!(host(stall(950, 977)), 0, "ends 3 ms before the window");
        assert_eq!(host(stall(900, 1100)), 1, "covers the window");
    }

    #[test]
    fn a_world_that_gave_up_late_keeps_the_window_from_its_first_frame() {
        // Frames out at 980 ms, the world woke 3 ms after the 1000 ms deadline: the window
        // is [980, 1003] ms widened to [978, 1005] ms, not [983, 1003].
        let t = MissTick {
            tick: 1,
            misses: 1,
            first_send_ns: 980 * MS,
            gave_up_ns: 1003 * MS,
        };
        assert_eq!(classify(&[t], &[stall(960, 979)], &[], PERIOD).host, 1);
        assert_eq!(classify(&[t], &[stall(960, 977)], &[], PERIOD).host, 0);
        assert_eq!(classify(&[t], &[stall(1005, 1020)], &[], PERIOD).host, 1);
        assert_eq!(classify(&[t], &[stall(1006, 1020)], &[], PERIOD).host, 0);
    }

    fn rise(a_ms: u64, b_ms: u64, ticks: u64) -> StealRise {
        StealRise {
            start_ns: a_ms * MS,
            end_ns: b_ms * MS,
            ticks,
        }
    }

    #[test]
    fn proven_steal_around_the_window_makes_a_miss_the_hosts() {
        // Window [980, 1000] ms widened to [978, 1002] ms; no probe stall anywhere.
        let ticks = [miss(1, 2, 1000)];
        let classes = |r: &[StealRise]| classify(&ticks, &[], r, PERIOD);
        // One step may be a sliver of steal: not proof.
        assert_eq!(classes(&[rise(990, 1000, 1)]).emulator, 2);
        // Two steps in one read, or spread over two reads that overlap the window: ≥ 10 ms.
        let c = classes(&[rise(990, 1000, 2)]);
        assert_eq!((c.host, c.host_steal, c.emulator), (2, 2, 0));
        assert_eq!(c.per_tick, vec![MissClass::HostSteal]);
        assert_eq!(classes(&[rise(970, 980, 1), rise(1000, 1010, 1)]).host, 2);
        // Steps in reads outside the widened window do not count.
        assert_eq!(
            classes(&[rise(960, 977, 3), rise(1003, 1013, 3)]).emulator,
            2
        );
        // A miss both stalled and stolen is the host's, counted once, not as steal.
        let c = classify(&ticks, &[stall(985, 995)], &[rise(990, 1000, 2)], PERIOD);
        assert_eq!((c.host, c.host_steal, c.emulator), (2, 0, 0));
    }

    #[test]
    fn a_miss_without_a_time_is_the_emulators_and_the_list_is_bounded() {
        let c = classify(&[miss(2, 4, 0)], &[stall(0, 5_000)], &[], PERIOD);
        assert_eq!((c.host, c.emulator), (0, 4));
        let many: Vec<MissTick> = (0..100).map(|k| miss(k, 1, 1000 + 100 * k)).collect();
        let c = classify(&many, &[], &[], PERIOD);
        assert_eq!(c.emulator, 100);
        assert_eq!(c.emulator_ticks.len(), MAX_LISTED);
        assert_eq!(c.emulator_ticks[0], 0);
    }
}
