//! The report's one streaming pass over the recording: trajectories, per-tick minima,
//! latency, events, incidents and the flight player's data.
use std::collections::BTreeMap;
use std::path::Path;

use hdrhistogram::Histogram;
use swarm_runtime::metrics::timing::Stage;
use swarm_runtime::record::{self, RecordError, RecordedEvent, TOPIC_EVENTS, TOPIC_TICK};
use swarm_world::protocol::report::{
    Event, TickRecord, DRONE_ARRIVED, DRONE_CRASHED, DRONE_LOST, DRONE_REMOVED,
};
use swarm_world::scenario::Scenario;

use super::flight::Flight;
use super::{Incident, RecData, TickPoint, MAX_EVENTS};

/// Most trajectory points kept per view (all drones together): keeps the SVG small.
const MAX_TRAJECTORY_POINTS: u64 = 120_000;
/// Most points per time series.
const MAX_SERIES_POINTS: u64 = 2_000;

fn histogram() -> Histogram<u64> {
    Histogram::new_with_bounds(1, 3_600_000_000_000, 3).expect("static histogram bounds")
}

/// Accumulates one bucket of ticks into a [`TickPoint`].
struct Bucket {
    stride: u64,
    n: u64,
    point: Option<TickPoint>,
}

impl Bucket {
    fn add(&mut self, p: TickPoint, out: &mut Vec<TickPoint>) {
        let min = |a: Option<f64>, b: Option<f64>| match (a, b) {
            (Some(x), Some(y)) => Some(x.min(y)),
            (x, None) => x,
            (None, y) => y,
        };
        self.point = Some(match self.point {
            None => p,
            Some(q) => TickPoint {
                t_s: q.t_s,
                min_separation_m: min(q.min_separation_m, p.min_separation_m),
                min_clearance_m: min(q.min_clearance_m, p.min_clearance_m),
                arrived: p.arrived,
                lost: p.lost,
            },
        });
        self.n += 1;
        if self.n >= self.stride {
            self.flush(out);
        }
    }

    fn flush(&mut self, out: &mut Vec<TickPoint>) {
        if let Some(p) = self.point.take() {
            out.push(p);
        }
        self.n = 0;
    }
}

fn finite(v: f64) -> Option<f64> {
    v.is_finite().then_some(v)
}

/// Reads what the report needs from the recording, in one streaming pass.
pub(super) fn collect_recording(
    path: &Path,
    expected_ticks: u64,
    scenario: Option<&Scenario>,
) -> Result<RecData, RecordError> {
    let dt_s = scenario.map_or(0.0, |s| s.dt_s);
    let goal_m = scenario.map_or([0.0; 3], |s| s.goal.centre_m);
    let mut d = RecData {
        dt_s,
        flight: Flight::new(expected_ticks, goal_m),
        ..RecData::default()
    };
    for s in Stage::ALL {
        d.latency.insert(s, histogram());
    }
    let mut traj_stride = 1u64;
    let mut bucket = Bucket {
        stride: expected_ticks.div_ceil(MAX_SERIES_POINTS).max(1),
        n: 0,
        point: None,
    };
    let mut last_pos: Vec<[f64; 3]> = Vec::new();
    let mut kept_last: Vec<bool> = Vec::new();
    let mut arrived_ids: Vec<bool> = Vec::new();
    let mut series = Vec::new();
    let mut on_tick = |t: TickRecord, d: &mut RecData| {
        let n = t.drones.len();
        if d.traj.len() < n {
            if d.traj.is_empty() {
                traj_stride = (expected_ticks.max(1) * n as u64)
                    .div_ceil(MAX_TRAJECTORY_POINTS)
                    .max(1);
            }
            d.traj.resize(n, Vec::new());
            d.final_status.resize(n, 0);
            last_pos.resize(n, [0.0; 3]);
            kept_last.resize(n, false);
            arrived_ids.resize(n, false);
            d.drones = n;
        }
        let keep = t.tick.is_multiple_of(traj_stride);
        let mut lost = 0;
        for (i, dr) in t.drones.iter().enumerate() {
            let changed = dr.status != d.final_status[i];
            if keep || changed || d.traj[i].is_empty() {
                // A removed or crashed drone's position no longer moves; stop its trace there.
                let still = |s| s == DRONE_REMOVED || s == DRONE_CRASHED;
                if !(still(dr.status) && still(d.final_status[i])) {
                    d.traj[i].push(dr.position_m);
                }
                kept_last[i] = true;
            } else {
                kept_last[i] = false;
            }
            last_pos[i] = dr.position_m;
            d.final_status[i] = dr.status;
            if matches!(dr.status, DRONE_LOST | DRONE_REMOVED) {
                lost += 1;
            }
            let stages = record::stages_ns(&dr.timestamps_ns);
            for stage in Stage::ALL {
                if let (Some(v), Some(h)) = (stages.get(stage), d.latency.get_mut(&stage)) {
                    let _ = h.record(v.max(1));
                }
            }
        }
        if t.world_step_ns > 0 {
            let _ = d
                .latency
                .get_mut(&Stage::WorldStep)
                .map(|h| h.record(t.world_step_ns));
        }
        if t.makespan_ns > 0 {
            let _ = d
                .latency
                .get_mut(&Stage::Tick)
                .map(|h| h.record(t.makespan_ns));
        }
        for e in &t.events {
            match e {
                // Arrival is detected by the step that ends the tick, before the status
                // shows it: count arrivals by their events, as the metrics do.
                Event::Arrived { drone } => {
                    let i = *drone as usize;
                    if i < arrived_ids.len() && !arrived_ids[i] {
                        arrived_ids[i] = true;
                        d.final_status[i] = DRONE_ARRIVED;
                    }
                }

                // The crash too: its trace ends where the drone stopped.
                Event::Crashed {
                    drone, position_m, ..
                } => {
                    let i = *drone as usize;
                    if i < d.final_status.len() {
                        d.final_status[i] = DRONE_CRASHED;
                        d.traj[i].push(*position_m);
                        last_pos[i] = *position_m;
                        kept_last[i] = true;
                    }
                }
                Event::SeparationLoss { a, b, .. } => {
                    let (pa, pb) = (t.drones.get(*a as usize), t.drones.get(*b as usize));
                    if let (Some(pa), Some(pb)) = (pa, pb) {
                        let m = |k: usize| 0.5 * (pa.position_m[k] + pb.position_m[k]);
                        d.incidents.push(Incident {
                            at_m: [m(0), m(1), m(2)],
                            obstacle: false,
                        });
                    }
                }
                Event::ObstacleContact { drone, .. } => {
                    if let Some(p) = t.drones.get(*drone as usize) {
                        d.incidents.push(Incident {
                            at_m: p.position_m,
                            obstacle: true,
                        });
                    }
                }
                _ => {}
            }
        }
        d.t_end_s = d.t_end_s.max(t.sim_time_s + dt_s);
        bucket.add(
            TickPoint {
                t_s: t.sim_time_s + dt_s,
                min_separation_m: finite(t.min_separation_m),
                min_clearance_m: finite(t.min_obstacle_clearance_m),
                arrived: arrived_ids.iter().filter(|a| **a).count(),
                lost,
            },
            &mut series,
        );
        d.flight.tick(t);
    };
    let mut events = Vec::new();
    let mut events_total = 0u64;
    let mut event_counts: BTreeMap<String, u64> = BTreeMap::new();
    let status = record::scan_recording(path, |msg| {
        if msg.topic == TOPIC_TICK {
            let t: TickRecord =
                record::json::from_slice(msg.data).map_err(|source| RecordError::Json {
                    path: path.to_owned(),
                    topic: TOPIC_TICK.into(),
                    source,
                })?;
            on_tick(t, &mut d);
        } else if msg.topic == TOPIC_EVENTS {
            let e: RecordedEvent =
                record::json::from_slice(msg.data).map_err(|source| RecordError::Json {
                    path: path.to_owned(),
                    topic: TOPIC_EVENTS.into(),
                    source,
                })?;
            events_total += 1;
            *event_counts.entry(e.kind.clone()).or_insert(0) += 1;
            if events.len() < MAX_EVENTS {
                d.flight.event(events.len(), &e);
                events.push(e);
            }
        }
        Ok(())
    })?;
    bucket.flush(&mut series);
    d.flight.finish();
    for i in 0..d.traj.len() {
        if !kept_last[i] && d.final_status[i] != DRONE_REMOVED {
            d.traj[i].push(last_pos[i]);
        }
    }
    d.series = series;
    d.status = status;
    d.events = events;
    d.events_total = events_total;
    d.event_counts = event_counts;
    Ok(d)
}
