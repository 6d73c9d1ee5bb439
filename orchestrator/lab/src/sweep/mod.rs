//! `swarm sweep SWEEP.toml`: a grid of runs (family × parameter value × policy × drones ×
//! seed), in-process in parallel over the cores by default, or one multi-process run at a
//! time with `--processes`. Writes into the output folder:
//!
//! * `results.csv`: one row per run, every scalar metric (resumable: a rerun skips the cases
//!   whose key is already in it);
//! * `losses.csv`: every separation loss with its monitor state;
//! * `summary.md`: one table per family, a row per (value, policy);
//! * `<family>-<metric>.svg`: success rate, collisions, minimum separation, makespan, path
//!   length over the straight line and over the planned path (every reported bend), compute per drone,
//!   against the parameter, one line per policy.
//!
//! The sweep file (every key: docs/sweep-format.md; [`file`]):
//!
//! ```toml
//! name = "forest"
//! policies = ["straight", "orca-alpha", "mine"]
//! seeds = 10                      # or a list: [1, 2, 3]
//! agents = [16]                   # optional; default: the scenario's count
//! max_ticks = 600                 # optional override
//! [user_agents.mine]              # a user agent, listed in `policies` by its name
//! cmd = ".venv/bin/python my.py --run {run} --id {id}"
//! [[families]]
//! name = "forest"
//! scenario = "scenarios/default.toml"
//! param = "forest.density"        # optional dotted key of the scenario file
//! values = [1.0, 2.5, 4.0]
//! ```
//!
//! `--shard K/N` flies one slice of the grid into its own folder and `swarm sweep merge OUT
//! DIR...` joins the folders (see [`shard`] and [`merge`]); every folder has a `sweep.json`.
//! [`check_file`] is `swarm validate` of a sweep file.
//!
//! One concern per file: [`grid`] (the sweep file and its case keys), [`csv`] (results.csv),
//! [`runner`] (flying the cases), [`shard`] (slices and the manifest), [`merge`],
//! [`summary`] (the tables), [`plots`] (which figures) and [`figure`] (drawing one);
//! [`validate`] checks every case
//! before any flies.
use std::path::{Path, PathBuf};

use swarm_world::scenario;

mod csv;
mod figure;
mod file;
mod grid;
mod merge;
mod plots;
#[cfg(all(test, feature = "png"))]
mod png_tests;
mod runner;
mod shard;
mod stats;
mod summary;
#[cfg(test)]
mod tests;
pub mod validate;

pub use csv::{metric_columns, read_results, Row};
pub use figure::{plot_svg, Figure, Point, Reference};
pub use file::is_sweep;
pub use grid::{plan, Case, DottedKeyError, FamilySpec};
pub use merge::{merge, MergeOutcome};
pub use plots::axis_label;
pub use runner::{case_in_folder, fly_case, sweep, SweepOutcome};
pub use shard::{default_out, CaseLabel, Manifest, ShardSpec};
pub use stats::{wilson, Estimate};
pub use summary::{group, success, summary_markdown, Group};
pub use validate::{check_file, SweepCheck};

/// What `swarm sweep` flies.
#[derive(Debug, Clone)]
pub struct SweepArgs {
    /// The sweep file.
    pub file: PathBuf,
    /// Output folder (default: `sweeps/out/<name>`, `sweeps/out/<name>-shards/shard-K-of-N`
    /// for a shard).
    pub out: Option<PathBuf>,
    /// Run each case multi-process (world + one process per drone), one case at a time.
    pub processes: bool,
    /// Parallel in-process cases (default: the number of cores).
    pub jobs: Option<usize>,
    /// Print nothing but errors.
    pub quiet: bool,
    /// Only this slice of the grid.
    pub shard: Option<ShardSpec>,
    /// Keep cases whose outcome is `agents_lost` as results (otherwise they fail).
    pub allow_lost_agents: bool,
}

/// The command line of `swarm sweep`: a sweep file, or `merge`.
#[derive(Debug, clap::Args, Clone)]
#[command(args_conflicts_with_subcommands = true)]
pub struct SweepCli {
    /// Merge shard folders instead of flying.
    #[command(subcommand)]
    pub action: Option<SweepAction>,
    /// The sweep file.
    pub file: Option<PathBuf>,
    /// Output folder (default: `sweeps/out/<name>`; with --shard
    /// `sweeps/out/<name>-shards/shard-K-of-N`, beside it).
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
    /// Fly only the K-th of N balanced slices of the grid (1 <= K <= N), e.g. `--shard 2/4`;
    /// join the folders with `swarm sweep merge`.
    #[arg(long, value_name = "K/N")]
    pub shard: Option<ShardSpec>,
    /// Keep cases whose outcome is `agents_lost` (an agent lost without an injected fault)
    /// as results instead of failing them.
    #[arg(long)]
    pub allow_lost_agents: bool,
}

/// `swarm sweep merge`.
#[derive(Debug, clap::Subcommand, Clone)]
pub enum SweepAction {
    /// Merge the folders of `swarm sweep --shard` runs of one sweep file into OUT
    /// (results.csv, losses.csv, summary.md, plots); missing and duplicate cases are reported.
    Merge {
        /// Output folder.
        out: PathBuf,
        /// Shard folders.
        #[arg(required = true)]
        dirs: Vec<PathBuf>,
    },
}

impl SweepCli {
    /// The sweep to fly (None for `merge`); an error when no sweep file is given.
    pub fn args(&self) -> Result<SweepArgs, SweepError> {
        let file = self.file.clone().ok_or_else(|| SweepError::File {
            path: "swarm sweep".into(),
            message: "needs a sweep file (`swarm sweep FILE`) or `swarm sweep merge OUT DIR...`"
                .into(),
        })?;
        Ok(SweepArgs {
            file,
            out: self.out.clone(),
            processes: self.processes,
            jobs: self.jobs,
            quiet: self.quiet,
            shard: self.shard,
            allow_lost_agents: self.allow_lost_agents,
        })
    }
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
