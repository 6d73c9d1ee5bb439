//! `swarm sweep SWEEP.toml`: a grid of runs (family × parameter value × policy × drones ×
//! seed), in-process in parallel over the cores by default, or one multi-process run at a
//! time with `--processes`. Writes into the output folder:
//!
//! * `results.csv`: one row per run, every scalar metric (resumable: a rerun skips the cases
//!   whose key is already in it);
//! * `losses.csv`: every separation loss with its monitor state;
//! * `summary.md`: one table per family, a row per (value, policy);
//! * `<family>-<metric>.svg`: success rate, collisions, minimum separation, makespan, path
//!   length over the straight line and over the planned one-bend length, compute per drone,
//!   against the parameter, one line per policy.
//!
//! The sweep file:
//!
//! ```toml
//! name = "forest"
//! policies = ["straight", "orca-alpha"]
//! seeds = 10                      # or a list: [1, 2, 3]
//! agents = [16]                   # optional; default: the scenario's count
//! max_ticks = 600                 # optional override
//! [[families]]
//! name = "forest"
//! scenario = "scenarios/default.toml"
//! param = "forest.density"        # optional dotted key of the scenario file
//! values = [1.0, 2.5, 4.0]
//! ```
//!
//! One concern per file: [`grid`] (the sweep file and its case keys), [`csv`] (results.csv),
//! [`runner`] (flying the cases), [`summary`] (the tables) and [`plots`] (the figures);
//! [`validate`] checks every case before any flies.
use std::path::{Path, PathBuf};

use swarm_world::scenario;

mod csv;
mod grid;
mod plots;
mod runner;
mod summary;
#[cfg(test)]
mod tests;
pub mod validate;

pub use csv::{metric_columns, read_results, Row};
pub use grid::{plan, Case, DottedKeyError, FamilySpec};
pub use plots::plot_svg;
pub use runner::{fly_case, sweep, SweepOutcome};
pub use summary::{group, success, summary_markdown, Group};

/// Arguments of `swarm sweep`.
#[derive(Debug, clap::Args, Clone)]
pub struct SweepArgs {
    /// The sweep file.
    pub file: PathBuf,
    /// Output folder (default: `sweeps/out/<name>`).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Run each case multi-process (world + one process per drone), one case at a time.
    #[arg(long)]
    pub processes: bool,
    /// Parallel in-process cases (default: the number of cores).
    #[arg(long)]
    pub jobs: Option<usize>,
    /// Print nothing but errors.
    #[arg(long)]
    pub quiet: bool,
}

/// A sweep failure.
#[derive(Debug, thiserror::Error)]
pub enum SweepError {
    /// The sweep file is bad.
    #[error("{path}: {message}")]
    File {
        /// File.
        path: String,
        /// What.
        message: String,
    },
    /// A scenario of the sweep does not load.
    #[error("case {case}: {source}")]
    Scenario {
        /// Case key.
        case: String,
        /// Cause.
        #[source]
        source: scenario::ScenarioError,
    },
    /// I/O.
    #[error("{path}: {source}")]
    Io {
        /// Path.
        path: String,
        /// Cause.
        #[source]
        source: std::io::Error,
    },
    /// A run failed.
    #[error("case {case}: {message}")]
    Run {
        /// Case key.
        case: String,
        /// What.
        message: String,
    },
}

pub(crate) fn io(path: &Path) -> impl FnOnce(std::io::Error) -> SweepError + '_ {
    move |source| SweepError::Io {
        path: path.display().to_string(),
        source,
    }
}
