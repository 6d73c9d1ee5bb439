//! Separation-loss episodes with hysteresis and depth. A pair that dips below `r_min` and
//! hovers around it is one loss, not many: an episode ends only when the pair is back above
//! `r_min + LOSS_HYSTERESIS_M`. The world counts losses that way (one `separation_loss`
//! event per episode); this tracker adds the depth of each episode from the positions.
use std::collections::BTreeMap;

/// How far above `r_min` a pair must get before a new loss of it counts, metres.
pub const LOSS_HYSTERESIS_M: f64 = 0.05;

/// One separation-loss episode of a pair.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Episode {
    /// Lower id.
    pub a: u32,
    /// Higher id.
    pub b: u32,
    /// Tick of the loss event that opened it.
    pub start_tick: u64,
    /// Ticks with the pair below `r_min` (the opening tick included).
    pub pair_ticks: u64,
    /// Smallest distance seen in the episode, metres.
    pub min_distance_m: f64,
    /// Still open (the pair has not been back above `r_min` + hysteresis).
    pub open: bool,
}

/// Tracks the episodes of a run. Pure: fed the loss events and the pair distances.
#[derive(Debug, Clone, Default)]
pub struct EpisodeTracker {
    r_min_m: f64,
    episodes: Vec<Episode>,
    open: BTreeMap<(u32, u32), usize>,
}

impl EpisodeTracker {
    /// For a run with this `r_min`.
    pub fn new(r_min_m: f64) -> Self {
        EpisodeTracker {
            r_min_m,
            ..EpisodeTracker::default()
        }
    }

    /// A loss event of pair (a, b) at `tick` with distance `distance_m` opens an episode
    /// (one episode per event, so the episodes are the world's losses); returns its index.
    pub fn start(&mut self, a: u32, b: u32, tick: u64, distance_m: f64) -> usize {
        let key = (a.min(b), a.max(b));
        if let Some(k) = self.open.remove(&key) {
            self.episodes[k].open = false;
        }
        let k = self.episodes.len();
        self.episodes.push(Episode {
            a: key.0,
            b: key.1,
            start_tick: tick,
            pair_ticks: 1,
            min_distance_m: if distance_m.is_finite() {
                distance_m
            } else {
                f64::INFINITY
            },
            open: true,
        });
        self.open.insert(key, k);
        k
    }

    /// The pairs of the open episodes, (lower, higher) id, in order.
    pub fn open_pairs(&self) -> impl Iterator<Item = (u32, u32)> + '_ {
        self.open.keys().copied()
    }

    /// One later tick: `distance_m(a, b)` is the pair's distance at that tick (None when one
    /// of them is no longer in the air, which ends the episode).
    pub fn observe(&mut self, mut distance_m: impl FnMut(u32, u32) -> Option<f64>) {
        let (r_min, episodes) = (self.r_min_m, &mut self.episodes);
        self.open.retain(|&(a, b), k| {
            let e = &mut episodes[*k];
            match distance_m(a, b).filter(|d| d.is_finite()) {
                Some(d) => {
                    e.min_distance_m = e.min_distance_m.min(d);
                    e.pair_ticks += u64::from(d < r_min);
                    e.open = d <= r_min + LOSS_HYSTERESIS_M;
                }
                None => e.open = false,
            }
            e.open
        });
    }

    /// Every episode so far, in the order they opened.
    pub fn episodes(&self) -> &[Episode] {
        &self.episodes
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_episode_ends_only_above_the_hysteresis() {
        let mut t = EpisodeTracker::new(0.5);
        t.start(3, 1, 10, 0.49);
        // Back above r_min but within the hysteresis: still the same episode.
        for d in [0.45, 0.52, 0.54, 0.48, 0.3] {
            t.observe(|_, _| Some(d));
        }
        assert_eq!(t.open_pairs().collect::<Vec<_>>(), vec![(1, 3)]);
        t.observe(|_, _| Some(0.56));
        assert_eq!(t.open_pairs().count(), 0);
        let e = t.episodes()[0];
        assert_eq!((e.a, e.b, e.start_tick), (1, 3, 10));
        // The opening tick, 0.45, 0.48, 0.3: four ticks below r_min.
        assert_eq!(e.pair_ticks, 4);
        assert_eq!(e.min_distance_m, 0.3);
        assert!(!e.open);
        // A later dip is a second episode.
        t.start(1, 3, 40, 0.4);
        assert_eq!(t.episodes().len(), 2);
    }

    #[test]
    fn landing_ends_an_episode() {
        let mut t = EpisodeTracker::new(0.5);
        t.start(0, 1, 0, 0.4);
        t.start(2, 5, 0, 0.2);
        t.observe(|a, _| (a == 0).then_some(0.45));
        assert_eq!(t.open_pairs().collect::<Vec<_>>(), vec![(0, 1)]);
        assert_eq!(t.episodes()[1].pair_ticks, 1);
        assert!(!t.episodes()[1].open);
    }
}
