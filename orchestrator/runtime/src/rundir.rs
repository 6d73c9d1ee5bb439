//! The run folder: `scenario.toml` (resolved), `run.json`, `metrics.json`, `ticks.csv`,
//! `recording.mcap`, `report.html`, `logs/`.
use std::io::Write;
use std::path::{Path, PathBuf};

use serde::Serialize;
use swarm_world::protocol::TickRecord;
use swarm_world::scenario::{self, Scenario};

use crate::metrics::Metrics;

/// A run's identity and folder.
#[derive(Debug, Clone)]
pub struct RunDir {
    /// Unique run id (iceoryx2 prefix).
    pub run_id: String,
    /// The folder.
    pub path: PathBuf,
    /// `run.lock`, exclusively locked while any clone of this lives (the whole run).
    _lock: std::sync::Arc<std::fs::File>,
}

/// The lock file of a run folder; holds the pid of the run that locked it.
pub const LOCK_FILE: &str = "run.lock";

/// The run folder cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum RunDirError {
    /// It could not be created or written.
    #[error("cannot write the run folder {path}: {source}")]
    Io {
        /// Folder.
        path: PathBuf,
        /// Cause.
        #[source]
        source: std::io::Error,
    },
    /// Another run holds its lock.
    #[error("run folder {path} is in use by another run (pid {pid}): wait for it to end or choose another --out")]
    InUse {
        /// Folder.
        path: PathBuf,
        /// The pid written by the run holding the lock ("unknown" if not yet written).
        pid: String,
    },
}

/// Locks `path/run.lock` (advisory `flock`, exclusive, non-blocking) and writes our pid.
fn lock(path: &Path) -> Result<std::fs::File, RunDirError> {
    let file_path = path.join(LOCK_FILE);
    let io = |source| RunDirError::Io {
        path: path.to_path_buf(),
        source,
    };
    let mut file = std::fs::OpenOptions::new()
        .read(true)
        .write(true)
        .create(true)
        .truncate(false)
        .open(&file_path)
        .map_err(io)?;
    match file.try_lock() {
        Ok(()) => {}
        Err(std::fs::TryLockError::WouldBlock) => {
            let pid = std::fs::read_to_string(&file_path).unwrap_or_default();
            let pid = pid.trim();
            return Err(RunDirError::InUse {
                path: path.to_path_buf(),
                pid: if pid.is_empty() { "unknown" } else { pid }.to_string(),
            });
        }
        Err(std::fs::TryLockError::Error(e)) => return Err(io(e)),
    }
    file.set_len(0).map_err(io)?;
    write!(file, "{}", std::process::id()).map_err(io)?;
    Ok(file)
}

/// A unique, short run id: Unix time and pid in hex and a per-process counter (two runs
/// never share one; short because it goes into every iceoryx2 socket path).
pub fn new_run_id() -> String {
    use std::sync::atomic::{AtomicU32, Ordering};
    static COUNTER: AtomicU32 = AtomicU32::new(0);
    let secs = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs());
    format!(
        "{secs:x}-{:x}-{}",
        std::process::id(),
        COUNTER.fetch_add(1, Ordering::Relaxed)
    )
}

/// UTC time as `YYYYMMDDTHHMMSS`, for folder names.
fn stamp() -> String {
    humantime::format_rfc3339_seconds(std::time::SystemTime::now())
        .to_string()
        .replace(['-', ':'], "")
        .trim_end_matches('Z')
        .to_string()
}

impl RunDir {
    /// Creates the folder (`out`, or `runs/<run id>-<scenario>`), locks it for this run
    /// (refused if another run holds it) and writes `scenario.toml`.
    pub fn create(out: Option<&Path>, scenario: &Scenario) -> Result<RunDir, RunDirError> {
        let run_id = new_run_id();
        let path = match out {
            Some(p) => p.to_path_buf(),
            None => PathBuf::from("runs").join(format!(
                "{}-{}-{run_id}",
                stamp(),
                sanitize(&scenario.name)
            )),
        };
        let io = |source| RunDirError::Io {
            path: path.clone(),
            source,
        };
        std::fs::create_dir_all(&path).map_err(io)?;
        // Before anything is written: a second run on the folder must change nothing.
        let lock = lock(&path)?;
        std::fs::create_dir_all(path.join("logs")).map_err(io)?;
        std::fs::write(path.join("scenario.toml"), scenario::to_toml(scenario)).map_err(io)?;
        Ok(RunDir {
            run_id,
            path,
            _lock: std::sync::Arc::new(lock),
        })
    }

    /// Path of a file in the folder.
    pub fn file(&self, name: &str) -> PathBuf {
        self.path.join(name)
    }

    /// Writes `value` as pretty JSON to `name`.
    pub fn write_json(&self, name: &str, value: &impl Serialize) -> std::io::Result<()> {
        let text = serde_json::to_string_pretty(value).map_err(std::io::Error::other)?;
        // Written aside and renamed: a reader (a test, `swarm bench`, a watcher of run.json)
        // sees the old file or the whole new one, never a half-written one.
        let part = self.file(&format!(".{name}.part"));
        std::fs::write(&part, text + "\n")?;
        std::fs::rename(&part, self.file(name))
    }
}

fn sanitize(name: &str) -> String {
    name.chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '-' || c == '_' {
                c
            } else {
                '_'
            }
        })
        .collect()
}

/// How a run flew (`run.json`'s `mode`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum RunMode {
    /// World and agents in separate processes over iceoryx2.
    MultiProcess,
    /// World and policies in one process, without IPC (the determinism oracle).
    InProcess,
}

/// `run.json`, written when the processes have started.
#[derive(Debug, Clone, Serialize)]
pub struct RunInfo {
    pub run_id: String,
    /// How it flew.
    pub mode: RunMode,
    /// Scenario name.
    pub scenario: String,
    /// What flew, user agents by name (`provenance.policy` of metrics.json).
    pub policy: String,
    pub drones: usize,
    pub seed: u64,
    pub orchestrator_pid: u32,
    /// The world's pid (multi-process).
    pub world_pid: Option<u32>,
    /// Each agent's pid, by drone (multi-process).
    pub agent_pids: Vec<u32>,
    /// The agent sandbox: its mode and each layer's state (multi-process).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub isolation: Option<crate::sandbox::IsolationReport>,
    /// Each user agent's code (as `provenance.agents` of metrics.json; the SDKs they
    /// announced are filled in when the run ends, and run.json is written again then).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub agents: Vec<crate::provenance::AgentCode>,
}

/// `ticks.csv`, one row per tick, written as the run goes (flushed per row batch).
pub struct TicksCsv {
    out: std::io::BufWriter<std::fs::File>,
}

impl TicksCsv {
    /// Creates the file with its header.
    pub fn create(path: &Path) -> std::io::Result<Self> {
        let mut out = std::io::BufWriter::new(std::fs::File::create(path)?);
        writeln!(
            out,
            "tick,makespan_us,slowest_drone,transport_out_max_us,compute_max_us,transport_back_max_us,world_step_us,misses,min_separation_m"
        )?;
        Ok(TicksCsv { out })
    }

    /// Appends one tick.
    pub fn row(&mut self, r: &TickRecord) -> std::io::Result<()> {
        let (mut out_max, mut compute_max, mut back_max, mut slowest, mut slowest_ns) =
            (0u64, 0u64, 0u64, -1i64, 0u64);
        let mut misses = 0;
        for (i, d) in r.drones.iter().enumerate() {
            if d.status == swarm_world::protocol::DRONE_FLYING && d.command.is_none() {
                misses += 1;
            }
            // A stage that was not measured counts as 0 here (the CSV has no empty cells).
            let st = crate::metrics::timing::stages_ns(&d.timestamps_ns);
            let (o, c, b) = (
                st.transport_out.unwrap_or_default(),
                st.compute.unwrap_or_default(),
                st.transport_back.unwrap_or_default(),
            );
            out_max = out_max.max(o);
            compute_max = compute_max.max(c);
            back_max = back_max.max(b);
            if o + c + b > slowest_ns {
                slowest_ns = o + c + b;
                slowest = i as i64;
            }
        }
        let us = |ns: u64| ns as f64 / 1000.0;
        writeln!(
            self.out,
            "{},{:.1},{},{:.1},{:.1},{:.1},{:.1},{},{}",
            r.tick,
            us(r.makespan_ns),
            slowest,
            us(out_max),
            us(compute_max),
            us(back_max),
            us(r.world_step_ns),
            misses,
            if r.min_separation_m.is_finite() {
                format!("{:.4}", r.min_separation_m)
            } else {
                String::new()
            }
        )
    }

    /// Flushes.
    pub fn finish(mut self) -> std::io::Result<()> {
        self.out.flush()
    }
}

/// Writes `metrics.json`.
pub fn write_metrics(dir: &RunDir, m: &Metrics) -> std::io::Result<()> {
    dir.write_json("metrics.json", m)
}
