//! `report.html`: a self-contained run report in one file (inline CSS, inline SVG plots
//! drawn with plotters, an inline script and its data for the flight player and the event
//! list; no font, no network reference).
//!
//! It reads the run folder: `recording.mcap` (trajectories, per-tick minima, timestamps,
//! events), `metrics.json`, `scenario.toml` and `run.json`. Every part is optional except
//! that at least the recording or the metrics must be there; what is missing is said in the
//! report instead of failing it.
mod collect;
mod flight;
mod html;
mod plots;
pub(crate) mod style;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use hdrhistogram::Histogram;
use serde_json::Value;
use swarm_runtime::metrics::timing::Stage;
use swarm_world::scenario::Scenario;

use swarm_runtime::record::{self, ReadStatus, RecordError, RecordedEvent, RECORDING_FILE};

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

/// Most events kept for the timeline and the event list (every event of any ordinary run;
/// the report says how many were left out beyond it).
pub const MAX_EVENTS: usize = 100_000;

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
    /// The player's frames and the drones' legs at each event.
    pub flight: flight::Flight,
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
    let (rec, rec_error) = if head.is_some() {
        match collect::collect_recording(&rec_path, expected_ticks, scenario.as_ref()) {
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
