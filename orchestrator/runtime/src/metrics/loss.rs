//! The separation-loss parts of the run metrics: the taxonomy of each loss (the legs at its
//! onset, `swarm_world::monitor::classify_loss`), the depth of each episode (pair-ticks and
//! minimum distance, `swarm_world::monitor::EpisodeTracker`) and the paper's conditions
//! checked again with "sees" at the planner's clearance `r_min + tracking_margin`.
//! Accumulated from [`TickRecord`]s and the scenario only, like every metric.
use std::collections::{BTreeMap, BTreeSet};

use serde::{Deserialize, Serialize};
use swarm_world::geometry::ObstacleField;
use swarm_world::monitor::{self, EpisodeTracker, Leg, LossClass, MonitorScratch};
use swarm_world::protocol::{TickRecord, DRONE_ARRIVED, DRONE_CRASHED, DRONE_FLYING, DRONE_LOST};
use swarm_world::scenario::Scenario;

/// A first leg (D, S) as arrays.
pub type LegArrays = ([f64; 3], [f64; 3]);

/// Losses per class (`loss_classes` in `metrics.json`); the classes sum to
/// `collisions_drone_drone`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
pub struct LossClasses {
    /// First legs crossing within `r_min` (the case Section VI covers).
    pub crossing: u64,
    /// Both first legs to the same bend.
    pub shared_bend: u64,
    /// First legs within `r_min` that do not cross.
    pub near_legs: u64,
    /// First legs farther apart than `r_min`.
    pub apart: u64,
    /// A drone of the pair had no leg in the window.
    pub no_legs: u64,
}

impl LossClasses {
    /// Counts one loss.
    pub fn add(&mut self, c: LossClass) {
        *self.slot(c) += 1;
    }

    /// The count of one class.
    pub fn get(&self, c: LossClass) -> u64 {
        match c {
            LossClass::Crossing => self.crossing,
            LossClass::SharedBend => self.shared_bend,
            LossClass::NearLegs => self.near_legs,
            LossClass::Apart => self.apart,
            LossClass::NoLegs => self.no_legs,
        }
    }

    fn slot(&mut self, c: LossClass) -> &mut u64 {
        match c {
            LossClass::Crossing => &mut self.crossing,
            LossClass::SharedBend => &mut self.shared_bend,
            LossClass::NearLegs => &mut self.near_legs,
            LossClass::Apart => &mut self.apart,
            LossClass::NoLegs => &mut self.no_legs,
        }
    }

    /// Sum over the classes.
    pub fn total(&self) -> u64 {
        LossClass::ALL.iter().map(|c| self.get(*c)).sum()
    }

    /// "25 losses: 0 crossing, 9 shared bend, 14 near legs, 2 apart" (no-legs only when any).
    pub fn sentence(&self) -> String {
        let total = self.total();
        let parts: Vec<String> = LossClass::ALL
            .iter()
            .filter(|c| **c != LossClass::NoLegs || self.no_legs > 0)
            .map(|c| format!("{} {}", self.get(*c), c.label()))
            .collect();
        let noun = if total == 1 { "loss" } else { "losses" };
        format!("{total} {noun}: {}", parts.join(", "))
    }
}

/// How deep the losses went (`loss_depth` in `metrics.json`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
pub struct LossDepth {
    /// Sum over the episodes of the ticks the pair was below `r_min`.
    pub pair_ticks: u64,
    /// Longest episode, ticks below `r_min`.
    pub max_episode_ticks: u64,
    /// Episodes whose minimum distance fell below 0.9 `r_min`.
    pub below_0_9_r_min: u64,
    /// Below 0.7 `r_min`.
    pub below_0_7_r_min: u64,
    /// Below 0.5 `r_min`.
    pub below_0_5_r_min: u64,
    /// The hysteresis that ends an episode, metres above `r_min`.
    pub hysteresis_m: f64,
}

/// The conditions with "sees" at the planner's clearance (`clearance_conditions`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
pub struct ClearanceConditions {
    /// The clearance, `r_min + tracking_margin`, metres.
    pub clearance_m: f64,
    /// Pair-ticks violating the conditions at that clearance.
    pub violations: u64,
    /// Distinct pairs that ever violated at that clearance.
    pub violation_pairs: u64,
    /// Separation losses whose pair violated at that clearance within the window.
    pub losses_with_violation: u64,
}

/// One loss as this accumulator sees it (merged into the loss record).
#[derive(Debug, Clone, Copy)]
pub struct LossNote {
    /// Index of the loss's episode.
    pub episode: usize,
    /// The class.
    pub class: LossClass,
    /// A violation at the clearance within the window.
    pub clearance_violation: bool,
}

/// Accumulates the loss metrics.
pub struct LossAccumulator {
    r_min_m: f64,
    window: u64,
    land_on_arrival: bool,
    tracker: EpisodeTracker,
    field: ObstacleField,
    scratch: MonitorScratch,
    clearance: ClearanceConditions,
    last_clearance_violation: BTreeMap<(u32, u32), u64>,
    clearance_pairs: BTreeSet<(u32, u32)>,
    classes: LossClasses,
}

impl LossAccumulator {
    /// For a run of `scenario`, window `window` ticks.
    pub fn new(scenario: &Scenario, window: u64) -> Self {
        LossAccumulator {
            r_min_m: scenario.r_min_m,
            window,
            land_on_arrival: scenario.goal.land_on_arrival,
            tracker: EpisodeTracker::new(scenario.r_min_m),
            field: ObstacleField::new(&scenario.obstacles),
            scratch: MonitorScratch::with_capacity(scenario.drones()),
            clearance: ClearanceConditions {
                clearance_m: scenario.r_min_m + scenario.policy.tracking_margin_m.max(0.0),
                ..ClearanceConditions::default()
            },
            last_clearance_violation: BTreeMap::new(),
            clearance_pairs: BTreeSet::new(),
            classes: LossClasses::default(),
        }
    }

    fn airborne(&self, status: u8) -> bool {
        status == DRONE_FLYING
            || status == DRONE_LOST
            || status == DRONE_CRASHED
            || (status == DRONE_ARRIVED && !self.land_on_arrival)
    }

    /// One tick, before its loss events: the open episodes see this tick's positions, the
    /// conditions are checked at the clearance on this tick's legs.
    pub fn absorb_tick(&mut self, r: &TickRecord, legs: &[Option<LegArrays>]) {
        let drones = &r.drones;
        let airborne: Vec<bool> = drones.iter().map(|d| self.airborne(d.status)).collect();
        self.tracker.observe(|a, b| {
            let (da, db) = (drones.get(a as usize)?, drones.get(b as usize)?);
            if !(airborne[a as usize] && airborne[b as usize]) {
                return None;
            }
            let (p, q) = (da.position_m, db.position_m);
            Some(((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2) + (p[2] - q[2]).powi(2)).sqrt())
        });
        let legs = legs.iter().enumerate().filter_map(|(i, l)| {
            let (from, bend) = (*l)?;
            Some(Leg {
                drone: i as u32,
                from_m: from.into(),
                bend_m: bend.into(),
            })
        });
        let out = monitor::check_seeing_at(
            &self.field,
            self.r_min_m,
            self.clearance.clearance_m,
            legs,
            &mut self.scratch,
        );
        for v in &out.violations {
            self.clearance.violations += 1;
            self.last_clearance_violation.insert((v.a, v.b), r.tick);
            self.clearance_pairs.insert((v.a, v.b));
        }
        self.clearance.violation_pairs = self.clearance_pairs.len() as u64;
    }

    /// One loss event of pair (a < b) at `tick`, classified from the legs `onset`.
    pub fn loss(
        &mut self,
        tick: u64,
        a: u32,
        b: u32,
        distance_m: f64,
        onset: Option<(LegArrays, LegArrays)>,
    ) -> LossNote {
        let class = onset.map_or(LossClass::NoLegs, |(la, lb)| {
            monitor::classify_loss_arrays(la, lb, self.r_min_m)
        });
        self.classes.add(class);
        let clearance_violation = self
            .last_clearance_violation
            .get(&(a, b))
            .is_some_and(|t| t + self.window >= tick);
        self.clearance.losses_with_violation += u64::from(clearance_violation);
        LossNote {
            episode: self.tracker.start(a, b, tick, distance_m),
            class,
            clearance_violation,
        }
    }

    /// The class counts so far.
    pub fn classes(&self) -> LossClasses {
        self.classes
    }

    /// The clearance check so far.
    pub fn clearance(&self) -> ClearanceConditions {
        self.clearance
    }

    /// The depth so far, and per episode (index → (ticks, min distance)).
    pub fn depth(&self) -> (LossDepth, Vec<(u64, f64)>) {
        let mut d = LossDepth {
            hysteresis_m: monitor::LOSS_HYSTERESIS_M,
            ..LossDepth::default()
        };
        let r = self.r_min_m;
        let per: Vec<(u64, f64)> = self
            .tracker
            .episodes()
            .iter()
            .map(|e| (e.pair_ticks, e.min_distance_m))
            .collect();
        for &(ticks, min_m) in &per {
            d.pair_ticks += ticks;
            d.max_episode_ticks = d.max_episode_ticks.max(ticks);
            d.below_0_9_r_min += u64::from(min_m < 0.9 * r);
            d.below_0_7_r_min += u64::from(min_m < 0.7 * r);
            d.below_0_5_r_min += u64::from(min_m < 0.5 * r);
        }
        (d, per)
    }
}

#[cfg(test)]
#[path = "loss_tests.rs"]
mod tests;
