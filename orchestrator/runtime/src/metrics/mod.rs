//! Run metrics, computed from the stream of [`TickRecord`]s only, so that the live run, the
//! in-process twin and `swarm replay` (from the recording) compute them the same way.
pub mod applies;
pub mod defs;
pub mod kbend;
pub mod loss;
pub mod monitor;
pub mod outcome;
pub mod timing;
mod types;

use timing::Stage;
pub use types::*;

use std::collections::BTreeMap;

use hdrhistogram::Histogram;
use swarm_world::digest::RunDigest;
use swarm_world::protocol::{
    Collider, Event, Rejection, TickRecord, DRONE_FLYING, STATUS_INFEASIBLE, STATUS_NO_PATH,
    STATUS_SLACK, STATUS_SOLVER_FAILED,
};
use swarm_world::scenario::Scenario;

/// Accumulates [`Metrics`] over tick records.
pub struct MetricsAccumulator {
    m: Metrics,
    digest: RunDigest,
    starts_m: Vec<[f64; 3]>,
    goal_m: [f64; 3],
    last_position_m: Vec<[f64; 3]>,
    path_m: Vec<f64>,
    arrived: Vec<bool>,
    stages: BTreeMap<Stage, Histogram<u64>>,
    per_drone_compute: Vec<Histogram<u64>>,
    per_drone_round_trip: Vec<Histogram<u64>>,
    positions: Vec<[f64; 3]>,
    dt_s: f64,
    monitor: crate::metrics::monitor::MonitorAccumulator,
    outcome: outcome::OutcomeAccumulator,
}

fn histogram() -> Histogram<u64> {
    Histogram::new_with_bounds(1, 3_600_000_000_000, 3).expect("static histogram bounds are valid")
}

fn percentiles(h: &Histogram<u64>) -> Percentiles {
    let us = |ns: u64| ns as f64 / 1000.0;
    Percentiles {
        count: h.len(),
        p50: us(h.value_at_quantile(0.5)),
        p90: us(h.value_at_quantile(0.9)),
        p99: us(h.value_at_quantile(0.99)),
        p999: us(h.value_at_quantile(0.999)),
        max: us(h.max()),
    }
}

impl MetricsAccumulator {
    /// An accumulator for a run of `scenario`.
    pub fn new(scenario: &Scenario) -> Self {
        let n = scenario.drones();
        MetricsAccumulator {
            m: Metrics {
                drones: n,
                r_min_m: Some(scenario.r_min_m),
                provenance: Some(crate::provenance::Provenance::of(scenario)),
                ..Metrics::default()
            },
            digest: RunDigest::new(),
            starts_m: scenario.starts_m.clone(),
            goal_m: scenario.goal.centre_m,
            last_position_m: scenario.starts_m.clone(),
            path_m: vec![0.0; n],
            arrived: vec![false; n],
            stages: Stage::RUN.iter().map(|s| (*s, histogram())).collect(),
            per_drone_compute: (0..n).map(|_| histogram()).collect(),
            per_drone_round_trip: (0..n).map(|_| histogram()).collect(),
            positions: Vec::with_capacity(n),
            dt_s: scenario.dt_s,
            monitor: crate::metrics::monitor::MonitorAccumulator::new(scenario),
            outcome: outcome::OutcomeAccumulator::new(n),
        }
    }

    /// Takes one tick.
    pub fn absorb(&mut self, r: &TickRecord) {
        let dt_s = self.dt_s;
        let m = &mut self.m;
        m.ticks = m.ticks.max(r.tick + 1);
        self.positions.clear();
        self.positions.extend(r.drones.iter().map(|d| d.position_m));
        self.digest.absorb_tick(r.tick, &self.positions);
        if r.min_separation_m.is_finite() {
            m.min_separation_m = Some(
                m.min_separation_m
                    .map_or(r.min_separation_m, |v| v.min(r.min_separation_m)),
            );
        }
        if r.min_obstacle_clearance_m.is_finite() {
            m.min_obstacle_clearance_m = Some(
                m.min_obstacle_clearance_m
                    .map_or(r.min_obstacle_clearance_m, |v| {
                        v.min(r.min_obstacle_clearance_m)
                    }),
            );
        }
        let misses_before = m.deadline_misses;
        for e in &r.events {
            match e {
                Event::SeparationLoss { .. } => m.collisions_drone_drone += 1,
                Event::ObstacleContact { .. } => m.collisions_drone_obstacle += 1,
                Event::ArenaContact { .. } => m.collisions_drone_arena += 1,
                Event::Arrived { drone } => {
                    if let Some(a) = self.arrived.get_mut(*drone as usize) {
                        *a = true;
                    }
                    m.arrived += 1;
                    // Arrival is detected by the step that ends this tick.
                    m.makespan_s = Some(r.sim_time_s + dt_s);
                }
                Event::AgentLost { drone, reason } => {
                    m.lost_agents += 1;
                    m.faults.push(FaultEntry {
                        tick: r.tick,
                        event: FaultLogEvent::AgentLost,
                        kind: FaultEntryKind::Event(FaultLogEvent::AgentLost),
                        drone: Some(*drone),
                        detail: reason.clone(),
                    });
                }
                Event::FaultInjected {
                    fault,
                    drone,
                    detail,
                } => m.faults.push(FaultEntry {
                    tick: r.tick,
                    event: FaultLogEvent::FaultInjected,
                    kind: FaultEntryKind::Fault(*fault),
                    drone: (*drone != swarm_world::protocol::NO_DRONE).then_some(*drone),
                    detail: detail.clone(),
                }),
                Event::AgentRestored { drone, pid } => {
                    m.restarts += 1;
                    m.faults.push(FaultEntry {
                        tick: r.tick,
                        event: FaultLogEvent::AgentRestored,
                        kind: FaultEntryKind::Event(FaultLogEvent::AgentRestored),
                        drone: Some(*drone),
                        detail: format!("agent process {pid} verified; flying again"),
                    });
                }
                Event::WorldResumed { checkpoint_tick } => {
                    m.world_restarts += 1;
                    m.faults.push(FaultEntry {
                        tick: r.tick,
                        event: FaultLogEvent::WorldResumed,
                        kind: FaultEntryKind::Event(FaultLogEvent::WorldResumed),
                        drone: None,
                        detail: format!(
                            "world restarted from the checkpoint of tick {checkpoint_tick}"
                        ),
                    });
                }
                Event::DeadlineMiss { drone } => {
                    *m.deadline_misses_by_drone.entry(*drone).or_insert(0) += 1;
                    // A miss answered with a zero command has a command in the record.
                    if r.drones
                        .get(*drone as usize)
                        .is_some_and(|d| d.command.is_some())
                    {
                        m.deadline_misses += 1;
                    }
                }
                Event::CommandRejected { drone, reason } => {
                    m.rejected_commands += 1;
                    if *reason == Rejection::Stale {
                        m.stale_commands += 1;
                    }
                    *m.rejected_by_drone.entry(*drone).or_insert(0) += 1;
                }
                Event::IntruderRefused { drone, detail } => {
                    m.intruders += 1;
                    m.faults.push(FaultEntry {
                        tick: r.tick,
                        event: FaultLogEvent::IntruderRefused,
                        kind: FaultEntryKind::Event(FaultLogEvent::IntruderRefused),
                        drone: (*drone != swarm_world::protocol::NO_DRONE).then_some(*drone),
                        detail: detail.clone(),
                    });
                }
                Event::Crashed {
                    drone,
                    hit,
                    position_m,
                } => {
                    m.crashed += 1;
                    match hit {
                        Collider::Obstacle(_) => m.crashed_into_obstacle += 1,
                        Collider::Drone(_) => m.crashed_into_drone += 1,
                    }
                    m.crashes.push(CrashEntry {
                        tick: r.tick,
                        drone: *drone,
                        hit: *hit,
                        position_m: *position_m,
                    });
                }
                Event::ConditionViolation { .. } | Event::TightenedViolation { .. } => {}
            }
        }
        for (i, d) in r.drones.iter().enumerate() {
            if let Some(last) = self.last_position_m.get_mut(i) {
                let step: f64 = (0..3)
                    .map(|k| (d.position_m[k] - last[k]).powi(2))
                    .sum::<f64>()
                    .sqrt();
                self.path_m[i] += step;
                *last = d.position_m;
            }
            if d.status == DRONE_FLYING && d.command.is_none() {
                m.deadline_misses += 1;
            }
            if let Some(c) = &d.command {
                m.infeasible_commands += u64::from(c.status & STATUS_INFEASIBLE != 0);
                m.slack_commands += u64::from(c.status & STATUS_SLACK != 0);
                m.solver_failures += u64::from(c.status & STATUS_SOLVER_FAILED != 0);
                m.no_path_commands += u64::from(c.status & STATUS_NO_PATH != 0);
            }
            let rec = |h: &mut Histogram<u64>, v: u64| {
                let _ = h.record(v.max(1));
            };
            let stages = timing::stages_ns(&d.timestamps_ns);
            for s in Stage::RUN {
                if let (Some(h), Some(v)) = (self.stages.get_mut(&s), stages.get(s)) {
                    rec(h, v);
                }
            }
            if let Some(c) = stages.compute {
                rec(&mut self.per_drone_compute[i], c);
            }
            if let Some(rt) = stages.round_trip {
                rec(&mut self.per_drone_round_trip[i], rt);
            }
        }
        if r.world_step_ns > 0 {
            let _ = self
                .stages
                .get_mut(&Stage::WorldStep)
                .expect("a run stage")
                .record(r.world_step_ns);
        }
        if r.makespan_ns > 0 {
            let _ = self
                .stages
                .get_mut(&Stage::Tick)
                .expect("a run stage")
                .record(r.makespan_ns);
        }
        let misses = m.deadline_misses - misses_before;
        if misses > 0 {
            // The world stamps each frame as it leaves and the tick's span from the first
            // frame out to the end of its wait (`makespan_ns`).
            let first_send_ns = r
                .drones
                .iter()
                .map(|d| d.timestamps_ns[0])
                .filter(|&t| t > 0)
                .min();
            m.miss_ticks.push(MissTick {
                tick: r.tick,
                misses,
                first_send_ns: first_send_ns.unwrap_or(0),
                gave_up_ns: first_send_ns.map_or(0, |t| t + r.makespan_ns),
            });
        }
        self.monitor.absorb(r);
        self.outcome.record(r);
    }

    /// The metrics so far.
    pub fn finish(&self) -> Metrics {
        let mut m = self.m.clone();
        m.digest = self.digest.hex();
        m.monitor = self.monitor.finish(&self.path_m, &self.arrived);
        (m.outcome, m.agents_failed) = self.outcome.finish();
        let ratios: Vec<f64> = (0..self.arrived.len())
            .filter(|&i| self.arrived[i])
            .filter_map(|i| {
                let s = self.starts_m[i];
                let g = self.goal_m;
                let straight = (0..3).map(|k| (g[k] - s[k]).powi(2)).sum::<f64>().sqrt();
                (straight > 1e-9).then(|| self.path_m[i] / straight)
            })
            .collect();
        if !ratios.is_empty() {
            m.path_length_ratio = Some(ratios.iter().sum::<f64>() / ratios.len() as f64);
        }
        m.latency_us = self
            .stages
            .iter()
            .filter(|(_, h)| !h.is_empty())
            .map(|(k, h)| (k.name().to_string(), percentiles(h)))
            .collect();
        m.latency_per_drone_us = (0..self.per_drone_compute.len())
            .filter(|&i| !self.per_drone_compute[i].is_empty())
            .map(|i| DroneLatency {
                drone: i as u32,
                compute_p50_us: percentiles(&self.per_drone_compute[i]).p50,
                compute_p99_us: percentiles(&self.per_drone_compute[i]).p99,
                round_trip_p99_us: if self.per_drone_round_trip[i].is_empty() {
                    0.0
                } else {
                    percentiles(&self.per_drone_round_trip[i]).p99
                },
            })
            .collect();
        m
    }
}
