//! The k-bend parts of the run metrics: how many bends the commands reported, and the
//! tightened condition of `swarm_world::monitor::kbend` (a drone sees the other's next *two*
//! bends) counted like the Section VI one, with the separation losses split by whether the
//! tightened condition held in the window before them and by loss class. Accumulated from
//! [`TickRecord`]s only, like every metric (`swarm replay` recomputes them).
//!
//! The world emits `condition_violation` for the Section VI violations and
//! `tightened_violation` for the pairs that hold Section VI but not the tightened condition,
//! so a pair violates the tightened condition at a tick exactly when it has either event.
use std::collections::{BTreeMap, BTreeSet};

use serde::{Deserialize, Serialize};
use swarm_world::monitor::LossClass;
use swarm_world::protocol::{Event, TickRecord, DRONE_FLYING, MAX_LATER_BENDS};

use crate::metrics::loss::LossClasses;

/// Bend counts of the applied commands of flying drones (`path_bends` in `metrics.json`).
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize, Default)]
pub struct PathBends {
    /// Commands per reported `bend_count` (index 0 … 4; 0 = straight, no path or not
    /// reported).
    pub commands_by_bend_count: Vec<u64>,
    /// The largest `bend_count` any command reported.
    pub max_bend_count: u32,
}

/// The tightened condition (`tightened_conditions` in `metrics.json`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
pub struct TightenedConditions {
    /// Pair-ticks violating the tightened condition (the Section VI violations included).
    pub violations: u64,
    /// Of those, the pair-ticks that hold Section VI: a second bend not seen.
    pub beyond_section_vi: u64,
    /// Distinct pairs that ever violated the tightened condition.
    pub violation_pairs: u64,
    /// Separation losses whose pair violated the tightened condition within the window.
    pub losses_with_violation: u64,
    /// Separation losses whose pair held the tightened condition throughout the window.
    pub losses_without_violation: u64,
    /// The losses with a tightened violation in the window, per class.
    pub losses_violated_by_class: LossClasses,
    /// The losses without one, per class.
    pub losses_held_by_class: LossClasses,
}

/// Accumulates [`PathBends`] and [`TightenedConditions`].
pub struct KBendAccumulator {
    window: u64,
    bends: PathBends,
    tightened: TightenedConditions,
    last_violation: BTreeMap<(u32, u32), u64>,
    pairs: BTreeSet<(u32, u32)>,
}

impl KBendAccumulator {
    /// Losses look `window` ticks back for a violation (the monitor's window).
    pub fn new(window: u64) -> Self {
        KBendAccumulator {
            window,
            bends: PathBends {
                commands_by_bend_count: vec![0; MAX_LATER_BENDS + 2],
                max_bend_count: 0,
            },
            tightened: TightenedConditions::default(),
            last_violation: BTreeMap::new(),
            pairs: BTreeSet::new(),
        }
    }

    /// One tick, before its losses: the commands' bend counts and the violation events.
    pub fn absorb_tick(&mut self, r: &TickRecord) {
        for d in r.drones.iter().filter(|d| d.status == DRONE_FLYING) {
            let Some(c) = &d.command else { continue };
            let k = (c.bend_count as usize).min(self.bends.commands_by_bend_count.len() - 1);
            self.bends.commands_by_bend_count[k] += 1;
            self.bends.max_bend_count = self.bends.max_bend_count.max(c.bend_count);
        }
        for e in &r.events {
            let (a, b, beyond) = match e {
                Event::ConditionViolation { a, b, .. } => (*a, *b, false),
                Event::TightenedViolation { a, b, .. } => (*a, *b, true),
                _ => continue,
            };
            self.tightened.violations += 1;
            self.tightened.beyond_section_vi += u64::from(beyond);
            self.last_violation.insert((a, b), r.tick);
            self.pairs.insert((a, b));
        }
        self.tightened.violation_pairs = self.pairs.len() as u64;
    }

    /// One separation loss of pair (a < b) at `tick` of class `class`: true when the pair
    /// violated the tightened condition within the window.
    pub fn loss(&mut self, tick: u64, a: u32, b: u32, class: LossClass) -> bool {
        let violated = self
            .last_violation
            .get(&(a, b))
            .is_some_and(|t| t + self.window >= tick);
        let t = &mut self.tightened;
        if violated {
            t.losses_with_violation += 1;
            t.losses_violated_by_class.add(class);
        } else {
            t.losses_without_violation += 1;
            t.losses_held_by_class.add(class);
        }
        violated
    }

    /// The bend counts so far.
    pub fn bends(&self) -> PathBends {
        self.bends.clone()
    }

    /// The tightened condition so far.
    pub fn tightened(&self) -> TightenedConditions {
        self.tightened
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use swarm_world::protocol::{CommandRecord, DroneRecord};

    fn record(tick: u64, bend_counts: &[u32], events: Vec<Event>) -> TickRecord {
        TickRecord {
            tick,
            sim_time_s: 0.0,
            drones: bend_counts
                .iter()
                .map(|&k| DroneRecord {
                    position_m: [0.0; 3],
                    velocity_mps: [0.0; 3],
                    status: DRONE_FLYING,
                    command: Some(CommandRecord {
                        velocity_mps: [0.0; 3],
                        bend_m: [1.0; 3],
                        status: 0,
                        alpha_mps: 0.0,
                        slack: 0.0,
                        later_bends_m: [[2.0; 3]; 3],
                        bend_count: k,
                    }),
                    sensed: 0,
                    neighbours: Vec::new(),
                    timestamps_ns: [0; 4],
                })
                .collect(),
            events,
            world_step_ns: 0,
            makespan_ns: 0,
            min_separation_m: f64::INFINITY,
            min_obstacle_clearance_m: f64::INFINITY,
        }
    }

    fn violation(a: u32, b: u32, tightened_only: bool) -> Event {
        if tightened_only {
            Event::TightenedViolation {
                a,
                b,
                a_sees_b: false,
                b_sees_a: true,
                legs_distance_m: 0.1,
            }
        } else {
            Event::ConditionViolation {
                a,
                b,
                a_sees_b: false,
                b_sees_a: true,
                legs_distance_m: 0.1,
            }
        }
    }

    #[test]
    fn both_kinds_of_violation_count_and_losses_split_by_the_window() {
        let mut k = KBendAccumulator::new(10);
        k.absorb_tick(&record(0, &[2, 1, 0], vec![violation(0, 1, true)]));
        k.absorb_tick(&record(1, &[2, 2, 0], vec![violation(0, 1, false)]));
        k.absorb_tick(&record(2, &[3, 1, 0], vec![violation(1, 2, true)]));
        // Pair (0, 1) violated at tick 1: a loss at tick 11 is within the window, at 12 not.
        assert!(k.loss(11, 0, 1, LossClass::Crossing));
        assert!(!k.loss(12, 0, 1, LossClass::SharedBend));
        assert!(!k.loss(5, 0, 2, LossClass::Crossing));
        let t = k.tightened();
        assert_eq!(
            (t.violations, t.beyond_section_vi, t.violation_pairs),
            (3, 2, 2)
        );
        assert_eq!(
            (t.losses_with_violation, t.losses_without_violation),
            (1, 2)
        );
        assert_eq!(t.losses_violated_by_class.crossing, 1);
        assert_eq!(
            (
                t.losses_held_by_class.crossing,
                t.losses_held_by_class.shared_bend
            ),
            (1, 1)
        );
        let b = k.bends();
        assert_eq!(b.commands_by_bend_count, vec![3, 2, 3, 1, 0]);
        assert_eq!(b.max_bend_count, 3);
    }
}
