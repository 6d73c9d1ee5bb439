//! The safety-monitor and intention-consistency parts of the run metrics, accumulated from
//! [`TickRecord`]s only (so `swarm replay` recomputes them from a recording).
//!
//! **Monitor.** The world emits one `condition_violation` event per violating pair per tick
//! (`swarm_world::monitor`). A separation loss of pair (a, b) at tick t is counted *with a
//! violation* when that pair violated the conditions at any tick in `[t − W, t]`,
//! `W = round(LOSS_WINDOW_S / dt)`, and *without* otherwise. The window is there because a
//! loss is the end of an approach whose course was set earlier; at the loss tick itself the
//! two drones are within `r_min`, so their legs meet trivially.
//!
//! **Intention consistency.** The paper has drone k assume that every drone j flies at
//! `α0 · unit(S_k − d_j)` (toward k's own bend). For every ordered pair (k, j) of flying drones
//! with commands within sensing range at a tick, the angle between that assumed direction and
//! j's flown velocity, and `|‖v_j‖ − α0|`, are sampled. VR-ORCA's solved `α_j` for j ≠ k is not
//! in the command (only the own α is), so the assumed speed is `α0` for every policy.
use std::collections::{BTreeMap, BTreeSet, VecDeque};

use hdrhistogram::Histogram;
use serde::{Deserialize, Serialize};
use swarm_world::monitor::LossClass;
use swarm_world::protocol::{Event, TickRecord, DRONE_FLYING};
use swarm_world::scenario::Scenario;

use crate::metrics::kbend::{KBendAccumulator, PathBends, TightenedConditions};
use crate::metrics::loss::{ClearanceConditions, LossAccumulator, LossClasses, LossDepth};

/// The window before a separation loss searched for a condition violation, seconds.
pub const LOSS_WINDOW_S: f64 = 2.0;

/// One separation loss and the monitor state of its pair.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LossRecord {
    /// Tick of the loss.
    pub tick: u64,
    /// Lower id.
    pub a: u32,
    /// Higher id.
    pub b: u32,
    /// Centre distance at the loss, metres.
    pub distance_m: f64,
    /// The pair violated the conditions at the loss tick.
    pub violated_at_loss: bool,
    /// Last tick ≤ the loss tick at which the pair violated the conditions (any time before).
    pub last_violation_tick: Option<u64>,
    /// No violation of the pair within the window `[tick − W, tick]`.
    pub conditions_held: bool,
    /// Smallest distance between the pair's first legs over the window's ticks before the
    /// loss tick, metres (None when the window holds no earlier tick with both legs).
    pub min_legs_distance_m: Option<f64>,
    /// The loss's class, from the legs at the window's first tick with both legs
    /// (`swarm_world::monitor::classify_loss`).
    #[serde(default = "no_legs")]
    pub class: LossClass,
    /// Tick whose legs were classified (None: no legs, class `no_legs`).
    #[serde(default)]
    pub onset_tick: Option<u64>,
    /// Ticks of the episode with the pair below `r_min`.
    #[serde(default)]
    pub episode_ticks: u64,
    /// Smallest distance of the episode, metres.
    #[serde(default)]
    pub episode_min_distance_m: f64,
    /// The pair violated the conditions checked at the clearance within the window.
    #[serde(default)]
    pub clearance_violation: bool,
    /// The pair violated the tightened k-bend condition within the window.
    #[serde(default)]
    pub tightened_violation: bool,
}

fn no_legs() -> LossClass {
    LossClass::NoLegs
}

impl Default for LossRecord {
    fn default() -> Self {
        LossRecord {
            tick: 0,
            a: 0,
            b: 0,
            distance_m: 0.0,
            violated_at_loss: false,
            last_violation_tick: None,
            conditions_held: false,
            min_legs_distance_m: None,
            class: LossClass::NoLegs,
            onset_tick: None,
            episode_ticks: 0,
            episode_min_distance_m: 0.0,
            clearance_violation: false,
            tightened_violation: false,
        }
    }
}

/// How far the paper's assumption about the others' velocities was from what they flew.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
pub struct IntentionStats {
    /// (k, j) samples with j moving (angle defined).
    pub samples: u64,
    /// Samples where j was not moving (speed < 1 mm/s): speed error only.
    pub stationary_samples: u64,
    /// Mean angle between the assumed and the flown direction, degrees.
    pub angle_mean_deg: f64,
    /// 95th percentile of the angle, degrees.
    pub angle_p95_deg: f64,
    /// Largest angle, degrees.
    pub angle_max_deg: f64,
    /// Mean `|‖v_j‖ − α0|`, m/s.
    pub speed_error_mean_mps: f64,
    /// 95th percentile of the speed error, m/s.
    pub speed_error_p95_mps: f64,
    /// Largest speed error, m/s.
    pub speed_error_max_mps: f64,
}

/// The monitor's fields of `metrics.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
pub struct MonitorMetrics {
    /// Pair-ticks violating the conditions (sum over ticks of the violating pairs).
    pub condition_violations: u64,
    /// Ticks with at least one violating pair.
    pub condition_violation_ticks: u64,
    /// Distinct pairs that ever violated.
    pub condition_violation_pairs: u64,
    /// Most violating pairs at one tick.
    pub max_condition_violations_per_tick: u64,
    /// Separation losses whose pair violated the conditions within the window.
    pub separation_losses_with_violation: u64,
    /// Separation losses whose pair held the conditions throughout the window.
    pub separation_losses_without_violation: u64,
    /// The window W, ticks.
    pub monitor_window_ticks: u64,
    /// Every separation loss with its monitor state.
    pub loss_records: Vec<LossRecord>,
    /// Intention consistency (None when no pair was ever in range).
    pub intention: Option<IntentionStats>,
    /// Mean flown length of arrived drones over their planned path length at their first
    /// command (the polyline `D₀ → S1 → … → Sk → G` of every bend the command reported).
    pub planned_length_ratio: Option<f64>,
    /// Separation losses per class of their legs at onset (sum: `collisions_drone_drone`).
    #[serde(default)]
    pub loss_classes: LossClasses,
    /// Depth of the loss episodes.
    #[serde(default)]
    pub loss_depth: LossDepth,
    /// The conditions with "sees" at `r_min + tracking_margin`.
    #[serde(default)]
    pub clearance_conditions: ClearanceConditions,
    /// The tightened k-bend condition (next two bends visible).
    #[serde(default)]
    pub tightened_conditions: TightenedConditions,
    /// The bend counts the commands reported.
    #[serde(default)]
    pub path_bends: PathBends,
}

type Legs = Vec<Option<([f64; 3], [f64; 3])>>;

/// Accumulates [`MonitorMetrics`].
pub struct MonitorAccumulator {
    m: MonitorMetrics,
    window: u64,
    recent: VecDeque<(u64, Legs)>,
    last_violation: BTreeMap<(u32, u32), u64>,
    pairs: BTreeSet<(u32, u32)>,
    goal_m: [f64; 3],
    alpha0_mps: f64,
    range_m: f64,
    planned_m: Vec<Option<f64>>,
    angle_mdeg: Histogram<u64>,
    speed_mmps: Histogram<u64>,
    angle_sum: f64,
    angle_max: f64,
    speed_sum: f64,
    speed_max: f64,
    speed_samples: u64,
    losses: LossAccumulator,
    kbend: KBendAccumulator,
}

fn dist(a: &[f64; 3], b: &[f64; 3]) -> f64 {
    (0..3).map(|k| (a[k] - b[k]).powi(2)).sum::<f64>().sqrt()
}

fn sub(a: &[f64; 3], b: &[f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

fn dot(a: &[f64; 3], b: &[f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

fn norm(a: &[f64; 3]) -> f64 {
    dot(a, a).sqrt()
}

impl MonitorAccumulator {
    /// For a run of `scenario`.
    pub fn new(scenario: &Scenario) -> Self {
        let window = (LOSS_WINDOW_S / scenario.dt_s.max(1e-9)).round().max(0.0) as u64;
        let h = || {
            Histogram::new_with_bounds(1, 10_000_000, 3).expect("static histogram bounds are valid")
        };
        MonitorAccumulator {
            m: MonitorMetrics {
                monitor_window_ticks: window,
                ..MonitorMetrics::default()
            },
            window,
            recent: VecDeque::new(),
            last_violation: BTreeMap::new(),
            pairs: BTreeSet::new(),
            goal_m: scenario.goal.centre_m,
            alpha0_mps: scenario.preferred_speed_mps.min(scenario.v_max_mps),
            range_m: scenario.sensing_range_m,
            planned_m: vec![None; scenario.drones()],
            angle_mdeg: h(),
            speed_mmps: h(),
            angle_sum: 0.0,
            angle_max: 0.0,
            speed_sum: 0.0,
            speed_max: 0.0,
            speed_samples: 0,
            losses: LossAccumulator::new(scenario, window),
            kbend: KBendAccumulator::new(window),
        }
    }

    /// Takes one tick.
    pub fn absorb(&mut self, r: &TickRecord) {
        let legs: Legs = r
            .drones
            .iter()
            .map(|d| match (&d.command, d.status == DRONE_FLYING) {
                (Some(c), true) => Some((d.position_m, c.bend_m)),
                _ => None,
            })
            .collect();
        for (i, (d, slot)) in r.drones.iter().zip(self.planned_m.iter_mut()).enumerate() {
            let (Some(c), true, None) = (&d.command, legs[i].is_some(), *slot) else {
                continue;
            };
            // The whole planned polyline D → S1 → … → Sk → G.
            let mut at = d.position_m;
            let mut length_m = 0.0;
            for s in c.bends().chain(std::iter::once(self.goal_m)) {
                length_m += dist(&at, &s);
                at = s;
            }
            *slot = Some(length_m);
        }
        self.losses.absorb_tick(r, &legs);
        self.kbend.absorb_tick(r);
        let mut this_tick = 0u64;
        for e in &r.events {
            if let Event::ConditionViolation { a, b, .. } = e {
                this_tick += 1;
                self.last_violation.insert((*a, *b), r.tick);
                self.pairs.insert((*a, *b));
            }
        }
        let m = &mut self.m;
        m.condition_violations += this_tick;
        m.condition_violation_ticks += u64::from(this_tick > 0);
        m.max_condition_violations_per_tick = m.max_condition_violations_per_tick.max(this_tick);
        m.condition_violation_pairs = self.pairs.len() as u64;
        for e in &r.events {
            if let Event::SeparationLoss { a, b, distance_m } = e {
                let key = ((*a).min(*b), (*a).max(*b));
                let last = self.last_violation.get(&key).copied();
                let held = last.is_none_or(|t| t + self.window < r.tick);
                let min_legs = self
                    .recent
                    .iter()
                    .filter(|(t, _)| t + self.window >= r.tick)
                    .filter_map(|(_, legs)| {
                        let la = legs.get(key.0 as usize).copied().flatten()?;
                        let lb = legs.get(key.1 as usize).copied().flatten()?;
                        Some(swarm_world::monitor::segment_segment_distance_arrays(
                            la.0, la.1, lb.0, lb.1,
                        ))
                    })
                    .reduce(f64::min);
                let onset = self
                    .recent
                    .iter()
                    .filter(|(t, _)| t + self.window >= r.tick)
                    .map(|(t, legs)| (*t, legs))
                    .chain(std::iter::once((r.tick, &legs)))
                    .find_map(|(t, legs)| {
                        let la = legs.get(key.0 as usize).copied().flatten()?;
                        let lb = legs.get(key.1 as usize).copied().flatten()?;
                        Some((t, (la, lb)))
                    });
                let note = self
                    .losses
                    .loss(r.tick, key.0, key.1, *distance_m, onset.map(|o| o.1));
                let tightened_violation = self.kbend.loss(r.tick, key.0, key.1, note.class);
                let m = &mut self.m;
                if held {
                    m.separation_losses_without_violation += 1;
                } else {
                    m.separation_losses_with_violation += 1;
                }
                m.loss_records.push(LossRecord {
                    tick: r.tick,
                    a: key.0,
                    b: key.1,
                    distance_m: *distance_m,
                    violated_at_loss: last == Some(r.tick),
                    last_violation_tick: last,
                    conditions_held: held,
                    min_legs_distance_m: min_legs,
                    class: note.class,
                    onset_tick: onset.map(|o| o.0),
                    episode_ticks: 0,
                    episode_min_distance_m: *distance_m,
                    clearance_violation: note.clearance_violation,
                    tightened_violation,
                });
            }
        }
        self.intention(r, &legs);
        if self.window > 0 {
            while self.recent.len() as u64 >= self.window {
                self.recent.pop_front();
            }
            self.recent.push_back((r.tick, legs));
        }
    }

    fn intention(&mut self, r: &TickRecord, legs: &Legs) {
        let flying: Vec<usize> = (0..legs.len()).filter(|&i| legs[i].is_some()).collect();
        let range2 = self.range_m * self.range_m;
        for &k in &flying {
            let Some((dk, sk)) = legs[k] else { continue };
            for &j in &flying {
                if j == k {
                    continue;
                }
                let dj = r.drones[j].position_m;
                let rel2: f64 = (0..3).map(|c| (dj[c] - dk[c]).powi(2)).sum();
                if rel2 > range2 {
                    continue;
                }
                let vj = r.drones[j].velocity_mps;
                let speed = norm(&vj);
                let speed_err = (speed - self.alpha0_mps).abs();
                self.speed_sum += speed_err;
                self.speed_max = self.speed_max.max(speed_err);
                self.speed_samples += 1;
                let _ = self
                    .speed_mmps
                    .record(((speed_err * 1000.0).round() as u64).max(1));
                let assumed = sub(&sk, &dj);
                let an = norm(&assumed);
                if speed < 1e-3 || an < 1e-9 {
                    self.m
                        .intention
                        .get_or_insert_with(IntentionStats::default)
                        .stationary_samples += 1;
                    continue;
                }
                let cos = (dot(&assumed, &vj) / (an * speed)).clamp(-1.0, 1.0);
                let deg = cos.acos().to_degrees();
                self.angle_sum += deg;
                self.angle_max = self.angle_max.max(deg);
                let _ = self
                    .angle_mdeg
                    .record(((deg * 1000.0).round() as u64).max(1));
                self.m
                    .intention
                    .get_or_insert_with(IntentionStats::default)
                    .samples += 1;
            }
        }
    }

    /// The metrics so far; `flown_m` and `arrived` are per drone (from the main accumulator).
    pub fn finish(&self, flown_m: &[f64], arrived: &[bool]) -> MonitorMetrics {
        let mut m = self.m.clone();
        m.loss_classes = self.losses.classes();
        m.clearance_conditions = self.losses.clearance();
        m.tightened_conditions = self.kbend.tightened();
        m.path_bends = self.kbend.bends();
        let (depth, per_episode) = self.losses.depth();
        m.loss_depth = depth;
        // One episode per loss event, in the same order as the records.
        for (rec, (ticks, min_m)) in m.loss_records.iter_mut().zip(per_episode) {
            rec.episode_ticks = ticks;
            rec.episode_min_distance_m = min_m;
        }
        if let Some(s) = &mut m.intention {
            if s.samples > 0 {
                s.angle_mean_deg = self.angle_sum / s.samples as f64;
                s.angle_p95_deg = self.angle_mdeg.value_at_quantile(0.95) as f64 / 1000.0;
                s.angle_max_deg = self.angle_max;
            }
            if self.speed_samples > 0 {
                s.speed_error_mean_mps = self.speed_sum / self.speed_samples as f64;
                s.speed_error_p95_mps = self.speed_mmps.value_at_quantile(0.95) as f64 / 1000.0;
                s.speed_error_max_mps = self.speed_max;
            }
        }
        let ratios: Vec<f64> = (0..arrived.len().min(flown_m.len()))
            .filter(|&i| arrived[i])
            .filter_map(|i| {
                let l = self.planned_m.get(i).copied().flatten()?;
                (l > 1e-9).then(|| flown_m[i] / l)
            })
            .collect();
        if !ratios.is_empty() {
            m.planned_length_ratio = Some(ratios.iter().sum::<f64>() / ratios.len() as f64);
        }
        m
    }
}

#[cfg(test)]
#[path = "monitor_tests.rs"]
mod tests;
