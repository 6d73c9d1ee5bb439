//! Removing a run's iceoryx2 files once none of its processes lives, and the leftovers of
//! runs whose orchestrator died (never of live ones).
use std::path::{Path, PathBuf};

use swarm_world::protocol::{run_prefix, run_root};

use crate::spawn::process_alive;

/// File in a run's iceoryx2 root naming the orchestrator pid that owns the run.
const OWNER_FILE: &str = "owner.pid";

/// Where all runs keep their iceoryx2 root paths.
pub fn runs_root() -> PathBuf {
    run_root("x")
        .parent()
        .map(Path::to_path_buf)
        .unwrap_or_else(|| PathBuf::from("/tmp/ssw"))
}

/// Marks the run as owned by this process.
pub fn claim(run_id: &str) -> std::io::Result<()> {
    let root = run_root(run_id);
    std::fs::create_dir_all(&root)?;
    std::fs::write(root.join(OWNER_FILE), std::process::id().to_string())
}

/// The run's files in `/dev/shm` and its root path.
pub fn leftovers(run_id: &str) -> Vec<PathBuf> {
    let prefix = run_prefix(run_id);
    let mut found = Vec::new();
    if let Ok(dir) = std::fs::read_dir("/dev/shm") {
        for e in dir.flatten() {
            if e.file_name().to_string_lossy().starts_with(&prefix) {
                found.push(e.path());
            }
        }
    }
    let root = run_root(run_id);
    if root.exists() {
        found.push(root);
    }
    found
}

/// Removes every file of the run. Call only when none of its processes is alive.
pub fn remove_run_files(run_id: &str) {
    for p in leftovers(run_id) {
        let _ = if p.is_dir() {
            std::fs::remove_dir_all(&p)
        } else {
            std::fs::remove_file(&p)
        };
    }
}

/// Removes the files of runs whose orchestrator is dead; returns their ids.
pub fn remove_stale_runs() -> Vec<String> {
    let mut removed = Vec::new();
    let Ok(dir) = std::fs::read_dir(runs_root()) else {
        return removed;
    };
    for e in dir.flatten() {
        let id = e.file_name().to_string_lossy().to_string();
        let owner = std::fs::read_to_string(e.path().join(OWNER_FILE))
            .ok()
            .and_then(|s| s.trim().parse::<u32>().ok());
        if let Some(pid) = owner {
            if !process_alive(pid) {
                remove_run_files(&id);
                removed.push(id);
            }
        }
    }
    removed
}
