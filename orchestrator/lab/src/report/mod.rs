//! `report.html`: a self-contained run report (inline CSS, inline SVG plots drawn with
//! plotters; no script, no font, no network reference).
//!
//! It reads the run folder: `recording.mcap` (trajectories, per-tick minima, timestamps,
//! events), `metrics.json`, `scenario.toml` and `run.json`. Every part is optional except
//! that at least the recording or the metrics must be there; what is missing is said in the
//! report instead of failing it.
mod html;
mod plots;
pub(crate) mod style;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use hdrhistogram::Histogram;
use serde_json::Value;
use swarm_runtime::metrics::timing::Stage;
use swarm_world::protocol::report::{Event, TickRecord, DRONE_ARRIVED, DRONE_LOST, DRONE_REMOVED};
use swarm_world::scenario::Scenario;

use swarm_runtime::record::{
    self, ReadStatus, RecordError, RecordedEvent, RECORDING_FILE, TOPIC_EVENTS, TOPIC_TICK,
};

/// File name of the report inside a run folder.
pub const REPORT_FILE: &str = "report.html";

/// Why the report could not be written.
#[derive(Debug, thiserror::Error)]
pub enum ReportError {
    /// The run folder has neither a readable recording nor metrics.
    #[error("{}: nothing to report: {detail}", run_dir.display())]
    NothingToReport {
        /// The run folder.
        run_dir: PathBuf,
        /// What was tried.
        detail: String,
    },
    /// The recording is damaged in a way the reader does not tolerate.
    #[error(transparent)]
    Recording(#[from] RecordError),
    /// The report could not be written.
    #[error("{}: {source}", path.display())]
    Write {
        /// The file.
        path: PathBuf,
        /// The error.
        #[source]
        source: std::io::Error,
    },
}

/// Most trajectory points kept per view (all drones together): keeps the SVG small.
const MAX_TRAJECTORY_POINTS: u64 = 120_000;
/// Most points per time series.
const MAX_SERIES_POINTS: u64 = 2_000;
/// Most events kept for the timeline and the table.
const MAX_EVENTS: usize = 5_000;

/// One (bucketed) point of the per-tick series.
#[derive(Debug, Clone, Copy)]
pub(crate) struct TickPoint {
    pub t_s: f64,
    /// Smallest drone–drone separation in the bucket (None: fewer than two airborne).
    pub min_separation_m: Option<f64>,
    /// Smallest drone–obstacle clearance in the bucket (None: no obstacles).
    pub min_clearance_m: Option<f64>,
    pub arrived: usize,
    pub lost: usize,
}

/// A place where something went wrong, for the trajectory views.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Incident {
    pub at_m: [f64; 3],
    pub obstacle: bool,
}

/// What the report takes from the recording.
#[derive(Debug, Default)]
pub(crate) struct RecData {
    pub status: ReadStatus,
    pub drones: usize,
    pub dt_s: f64,
    pub traj: Vec<Vec<[f64; 3]>>,
    pub final_status: Vec<u8>,
    pub series: Vec<TickPoint>,
    pub t_end_s: f64,
    /// Latency per stage, ns.
    pub latency: BTreeMap<Stage, Histogram<u64>>,
    pub events: Vec<RecordedEvent>,
    pub events_total: u64,
    pub event_counts: BTreeMap<String, u64>,
    pub incidents: Vec<Incident>,
}

/// Everything the report shows.
pub(crate) struct RunData {
    pub run_dir: PathBuf,
    pub run_id: String,
    pub scenario: Option<Scenario>,
    pub scenario_text: Option<String>,
    pub metrics: Option<Value>,
    pub run_json: Option<Value>,
    pub rec: Option<RecData>,
    pub rec_error: Option<String>,
    pub notes: Vec<String>,
}

fn read_json(path: &Path) -> Result<Option<Value>, String> {
    match std::fs::read(path) {
        Ok(bytes) => serde_json::from_slice(&bytes)
            .map(Some)
            .map_err(|e| format!("{}: {e}", path.display())),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(None),
        Err(e) => Err(format!("{}: {e}", path.display())),
    }
}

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
fn collect_recording(path: &Path, expected_ticks: u64, dt_s: f64) -> Result<RecData, RecordError> {
    let mut d = RecData {
        dt_s,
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
                // A removed drone's position no longer moves; stop its trace there.
                if dr.status != DRONE_REMOVED || d.final_status[i] != DRONE_REMOVED {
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
                events.push(e);
            }
        }
        Ok(())
    })?;
    bucket.flush(&mut series);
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

/// Gathers everything the report shows from `run_dir`.
pub(crate) fn gather(run_dir: &Path) -> Result<RunData, ReportError> {
    let mut notes = Vec::new();
    let metrics = read_json(&run_dir.join(crate::replay::METRICS_FILE)).unwrap_or_else(|e| {
        notes.push(format!("metrics.json is unreadable: {e}"));
        None
    });
    let run_json = read_json(&run_dir.join("run.json")).unwrap_or_else(|e| {
        notes.push(format!("run.json is unreadable: {e}"));
        None
    });
    let scenario_text = std::fs::read_to_string(run_dir.join(crate::replay::SCENARIO_FILE)).ok();
    let rec_path = run_dir.join(RECORDING_FILE);
    let head = if rec_path.exists() {
        match record::scan_metadata(&rec_path) {
            Ok(h) => Some(h),
            Err(e) => {
                notes.push(e.to_string());
                None
            }
        }
    } else {
        None
    };
    let scenario = head
        .as_ref()
        .and_then(ReadStatus::scenario)
        .or_else(|| crate::replay::run_scenario(run_dir, None).ok());
    let expected_ticks = metrics
        .as_ref()
        .and_then(|m| m.get("ticks"))
        .and_then(Value::as_u64)
        .or(scenario.as_ref().map(|s| s.max_ticks))
        .unwrap_or(1000);
    let dt_s = scenario.as_ref().map_or(0.0, |s| s.dt_s);
    let (rec, rec_error) = if head.is_some() {
        match collect_recording(&rec_path, expected_ticks, dt_s) {
            Ok(r) => (Some(r), None),
            Err(e) => (None, Some(e.to_string())),
        }
    } else if rec_path.exists() {
        (
            None,
            Some(format!(
                "{} is not a readable recording",
                rec_path.display()
            )),
        )
    } else {
        (None, Some(format!("{} is missing", rec_path.display())))
    };
    if rec.is_none() && metrics.is_none() {
        return Err(ReportError::NothingToReport {
            run_dir: run_dir.to_owned(),
            detail: rec_error.unwrap_or_default(),
        });
    }
    let run_id = run_json
        .as_ref()
        .and_then(|r| r.get("run_id").or_else(|| r.get("id")))
        .and_then(Value::as_str)
        .map(str::to_owned)
        .or_else(|| head.as_ref().and_then(|h| h.run_id().map(str::to_owned)))
        .or_else(|| {
            run_dir
                .file_name()
                .map(|n| n.to_string_lossy().into_owned())
        })
        .unwrap_or_else(|| "unknown".into());
    Ok(RunData {
        run_dir: run_dir.to_owned(),
        run_id,
        scenario,
        scenario_text,
        metrics,
        run_json,
        rec,
        rec_error,
        notes,
    })
}

/// Renders the report of `run_dir` as one HTML document.
pub fn render_report(run_dir: &Path) -> Result<String, ReportError> {
    let data = gather(run_dir)?;
    Ok(html::page(&data))
}

/// Writes `run_dir/report.html` and returns its path.
pub fn write_report(run_dir: &Path) -> Result<PathBuf, ReportError> {
    let page = render_report(run_dir)?;
    let path = run_dir.join(REPORT_FILE);
    std::fs::write(&path, page).map_err(|source| ReportError::Write {
        path: path.clone(),
        source,
    })?;
    Ok(path)
}

#[cfg(test)]
mod tests;
