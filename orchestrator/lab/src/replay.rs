//! `swarm replay RUN_DIR`: read `recording.mcap` back (only `/world/tick`), recompute the
//! metrics through the same [`MetricsAccumulator`] the live run used, recompute the digest, and
//! compare both with `metrics.json`.
//!
//! A complete recording of a finished run reproduces `metrics.json` exactly (every tick record
//! is in the file, JSON round-trips `f64` exactly, and the metrics are a function of the tick
//! records only). A cut recording is read up to its last complete chunk; the outcome says how
//! many ticks that was, and the comparison then reports the difference.
use std::path::{Path, PathBuf};

use serde::Serialize;
use swarm_world::digest::RunDigest;
use swarm_world::scenario::Scenario;

use swarm_runtime::metrics::{Metrics, MetricsAccumulator};
use swarm_runtime::record::{self, ReadStatus, RecordError, RECORDING_FILE};

/// File name of the metrics inside a run folder.
pub const METRICS_FILE: &str = "metrics.json";
/// File name of the resolved scenario inside a run folder.
pub const SCENARIO_FILE: &str = "scenario.toml";

/// What a replay found.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ReplayOutcome {
    /// Ticks read from the recording.
    pub ticks: u64,
    /// Metrics recomputed from the recording.
    pub recomputed: Metrics,
    /// Metrics of `metrics.json`.
    pub recorded: Metrics,
    /// Recomputed metrics and digest equal the recorded ones, and the recording is complete.
    pub matches: bool,
    /// One line per difference (`field: recorded X, recomputed Y`), and a line if the
    /// recording is incomplete.
    pub differences: Vec<String>,
    /// The digest recomputed from the recorded positions.
    pub digest: String,
    /// How far the recording was read.
    pub read: ReadStatus,
}

impl ReplayOutcome {
    /// A short human-readable verdict.
    pub fn summary(&self) -> String {
        let mut s = if self.matches {
            format!(
                "replay OK: {} ticks, metrics and digest {} match metrics.json",
                self.ticks, self.digest
            )
        } else {
            format!(
                "replay MISMATCH: {} ticks read, {} difference(s):",
                self.ticks,
                self.differences.len()
            )
        };
        for d in &self.differences {
            s.push_str("\n  ");
            s.push_str(d);
        }
        s
    }
}

/// Why a replay could not be done.
#[derive(Debug, thiserror::Error)]
pub enum ReplayError {
    /// The recording could not be read at all.
    #[error(transparent)]
    Recording(#[from] RecordError),
    /// `metrics.json` is missing or unreadable.
    #[error("{}: {detail}", path.display())]
    Metrics {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        detail: String,
    },
    /// No scenario: neither the recording's metadata nor `scenario.toml` gives one.
    #[error("{}: no scenario: {detail}", run_dir.display())]
    Scenario {
        /// The run folder.
        run_dir: PathBuf,
        /// What is wrong.
        detail: String,
    },
}

/// Reads `metrics.json` of a run folder.
pub fn read_metrics(run_dir: &Path) -> Result<Metrics, ReplayError> {
    let path = run_dir.join(METRICS_FILE);
    let bytes = std::fs::read(&path).map_err(|e| ReplayError::Metrics {
        path: path.clone(),
        detail: e.to_string(),
    })?;
    record::json::from_slice(&bytes).map_err(|e| ReplayError::Metrics {
        path,
        detail: format!("not the metrics of a run: {e}"),
    })
}

/// The run's scenario: the exact one stored in the recording's metadata, else `scenario.toml`.
pub fn run_scenario(run_dir: &Path, status: Option<&ReadStatus>) -> Result<Scenario, ReplayError> {
    if let Some(s) = status.and_then(ReadStatus::scenario) {
        return Ok(s);
    }
    let path = run_dir.join(SCENARIO_FILE);
    swarm_world::scenario::load(&path, &swarm_world::scenario::Overrides::default()).map_err(|e| {
        ReplayError::Scenario {
            run_dir: run_dir.to_owned(),
            detail: e.to_string(),
        }
    })
}

/// Replays the run in `run_dir` (see the module docs).
pub fn replay(run_dir: &Path) -> Result<ReplayOutcome, ReplayError> {
    let recorded = read_metrics(run_dir)?;
    let path = run_dir.join(RECORDING_FILE);
    // The metadata (with the scenario) is in front of the first chunk.
    let head = record::scan_metadata(&path)?;
    let scenario = run_scenario(run_dir, Some(&head))?;
    let mut acc = MetricsAccumulator::new(&scenario);
    let mut digest = RunDigest::new();
    let mut positions: Vec<[f64; 3]> = Vec::new();
    let read = record::read_ticks(&path, |t| {
        positions.clear();
        positions.extend(t.drones.iter().map(|d| d.position_m));
        digest.absorb_tick(t.tick, &positions);
        acc.absorb(&t);
        Ok(())
    })?;
    let mut recomputed = acc.finish();
    // Provenance names the process that wrote the file (its command line), not the flight.
    recomputed.provenance.clone_from(&recorded.provenance);
    // So does the sandbox: how the agents were confined, which no recording can show.
    recomputed.isolation.clone_from(&recorded.isolation);
    let digest = digest.hex();

    let mut differences = Vec::new();
    if !read.complete {
        differences.push(format!(
            "recording is incomplete: {} ticks read, stopped by: {}",
            read.ticks,
            read.stopped_by.as_deref().unwrap_or("end of file")
        ));
    }
    if digest != recorded.digest {
        differences.push(format!(
            "digest: recorded {}, recomputed from the recorded positions {}",
            show(&recorded.digest),
            digest
        ));
    }
    diff_json(
        "",
        &serde_json::to_value(&recorded).unwrap_or_default(),
        &serde_json::to_value(&recomputed).unwrap_or_default(),
        &mut differences,
    );
    const MAX_DIFFERENCES: usize = 60;
    if differences.len() > MAX_DIFFERENCES {
        let more = differences.len() - MAX_DIFFERENCES;
        differences.truncate(MAX_DIFFERENCES);
        differences.push(format!("... and {more} more"));
    }
    Ok(ReplayOutcome {
        ticks: read.ticks,
        matches: differences.is_empty() && recomputed == recorded,
        recomputed,
        recorded,
        differences,
        digest,
        read,
    })
}

fn show(s: &str) -> String {
    if s.is_empty() {
        "(none)".into()
    } else {
        s.into()
    }
}

/// Appends `path: recorded A, recomputed B` for every leaf where `a` and `b` differ.
fn diff_json(path: &str, a: &serde_json::Value, b: &serde_json::Value, out: &mut Vec<String>) {
    use serde_json::Value;
    if a == b {
        return;
    }
    let key = |k: &str| {
        if path.is_empty() {
            k.to_string()
        } else {
            format!("{path}.{k}")
        }
    };
    match (a, b) {
        (Value::Object(x), Value::Object(y)) => {
            let mut keys: Vec<&String> = x.keys().chain(y.keys()).collect();
            keys.sort();
            keys.dedup();
            for k in keys {
                let null = Value::Null;
                diff_json(
                    &key(k),
                    x.get(k).unwrap_or(&null),
                    y.get(k).unwrap_or(&null),
                    out,
                );
            }
        }
        (Value::Array(x), Value::Array(y)) if x.len() == y.len() => {
            for (i, (p, q)) in x.iter().zip(y).enumerate() {
                diff_json(&format!("{path}[{i}]"), p, q, out);
            }
        }
        _ => out.push(format!(
            "{}: recorded {}, recomputed {}",
            if path.is_empty() { "metrics" } else { path },
            a,
            b
        )),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use swarm_runtime::record::tests::{synthetic_scenario, synthetic_ticks, write_recording};
    use swarm_runtime::record::RecorderOptions;

    fn run_dir(ticks: u64) -> (tempfile::TempDir, Metrics) {
        let dir = tempfile::tempdir().unwrap();
        let sc = synthetic_scenario(5);
        let records = synthetic_ticks(&sc, ticks);
        write_recording(
            &dir.path().join(RECORDING_FILE),
            &sc,
            &records,
            RecorderOptions::default(),
        );
        let mut acc = MetricsAccumulator::new(&sc);
        for r in &records {
            acc.absorb(r);
        }
        let m = acc.finish();
        std::fs::write(
            dir.path().join(METRICS_FILE),
            serde_json::to_vec_pretty(&m).unwrap(),
        )
        .unwrap();
        (dir, m)
    }

    #[test]
    fn replay_of_a_complete_recording_matches() {
        let (dir, m) = run_dir(200);
        let out = replay(dir.path()).unwrap();
        assert!(out.matches, "{}", out.summary());
        assert_eq!(out.ticks, 200);
        assert_eq!(out.recomputed, m);
        assert_eq!(out.digest, m.digest);
        assert!(out.read.complete);
    }

    #[test]
    fn replay_reports_a_changed_metric() {
        let (dir, mut m) = run_dir(50);
        m.collisions_drone_drone += 3;
        m.digest = "00ff".into();
        std::fs::write(
            dir.path().join(METRICS_FILE),
            serde_json::to_vec(&m).unwrap(),
        )
        .unwrap();
        let out = replay(dir.path()).unwrap();
        assert!(!out.matches);
        assert!(
            out.differences
                .iter()
                .any(|d| d.starts_with("collisions_drone_drone: recorded 4, recomputed 1")),
            "{:?}",
            out.differences
        );
        assert!(out.differences.iter().any(|d| d.starts_with("digest:")));
    }

    #[test]
    fn replay_of_a_cut_recording_says_how_far_it_got() {
        let (dir, _) = run_dir(400);
        let path = dir.path().join(RECORDING_FILE);
        let bytes = std::fs::read(&path).unwrap();
        std::fs::write(&path, &bytes[..bytes.len() / 2]).unwrap();
        let out = replay(dir.path()).unwrap();
        assert!(!out.matches);
        assert!(out.ticks > 0 && out.ticks < 400);
        assert!(!out.read.complete);
        assert!(out.differences[0].starts_with("recording is incomplete"));
        assert_eq!(out.recomputed.ticks, out.ticks);
    }

    #[test]
    fn missing_metrics_is_an_error_naming_the_file() {
        let dir = tempfile::tempdir().unwrap();
        let err = replay(dir.path()).unwrap_err();
        assert!(err.to_string().contains("metrics.json"), "{err}");
    }
}
