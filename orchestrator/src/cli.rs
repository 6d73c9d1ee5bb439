//! Command-line interface of `swarm`: every role is a subcommand of the one binary.
use std::path::PathBuf;

use clap::{Args, Parser, Subcommand};

/// Silent Swarm: a multi-process emulator for drone swarms that fly without communicating.
#[derive(Debug, Parser)]
#[command(name = "swarm", version, about)]
pub struct Cli {
    /// What to do.
    #[command(subcommand)]
    pub command: Cmd,
}

/// Subcommands.
#[derive(Debug, Subcommand)]
pub enum Cmd {
    /// Fly a scenario (the built-in default when none is given) and write a run folder.
    Run(RunArgs),
    /// Check a scenario file and print what it resolves to.
    Validate {
        /// Scenario file.
        file: PathBuf,
        /// Override the number of drones.
        #[arg(long)]
        agents: Option<usize>,
    },
    /// Write `report.html` for a run folder (done at the end of every `swarm run`).
    Report {
        /// Run folder.
        run_dir: PathBuf,
    },
    /// Read a run's recording back, recompute its metrics and digest, and compare them with
    /// its metrics.json (exit 1 on a mismatch).
    Replay {
        /// Run folder.
        run_dir: PathBuf,
    },
    /// The world process (spawned by `swarm run`).
    World {
        /// Run id.
        #[arg(long)]
        run: String,
        /// Run folder holding the resolved scenario.toml.
        #[arg(long)]
        run_dir: PathBuf,
        /// Record each drone's sensed neighbours in the tick records.
        #[arg(long)]
        record_frames: bool,
        /// How long to wait for every agent to attach, seconds.
        #[arg(long, default_value_t = 30.0)]
        connect_timeout_s: f64,
    },
    /// One drone's agent process (spawned by `swarm run`).
    Agent {
        /// Run id.
        #[arg(long)]
        run: String,
        /// Drone id.
        #[arg(long)]
        id: u32,
    },
}

/// Arguments of `swarm run`.
#[derive(Debug, Args, Clone)]
pub struct RunArgs {
    /// Scenario file (default: the built-in default scenario, scenarios/default.toml).
    pub scenario: Option<PathBuf>,
    /// Number of drones (overrides the scenario's count).
    #[arg(long)]
    pub agents: Option<usize>,
    /// Policy: straight, orca-alpha, vr-orca, orca-tracked, orca-zero, fixed-compute.
    #[arg(long)]
    pub policy: Option<String>,
    /// Seed (overrides the scenario's).
    #[arg(long)]
    pub seed: Option<u64>,
    /// Stop after this many ticks at the latest (overrides the scenario's).
    #[arg(long)]
    pub max_ticks: Option<u64>,
    /// Busy compute per drone per tick of the `fixed-compute` policy, microseconds.
    #[arg(long)]
    pub fixed_compute_us: Option<u32>,
    /// Run world and policies in this process, without IPC (the determinism oracle).
    #[arg(long)]
    pub in_process: bool,
    /// Run folder (default runs/<run id>-<scenario>).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Print nothing but errors.
    #[arg(long)]
    pub quiet: bool,
    /// Print the summary as JSON on stdout.
    #[arg(long)]
    pub json: bool,
    /// Write no recording.mcap (and no report plots from it).
    #[arg(long)]
    pub no_record: bool,
    /// Write no report.html.
    #[arg(long)]
    pub no_report: bool,
    /// Do not record the drones' sensed neighbours (smaller records for large swarms).
    #[arg(long)]
    pub no_frames: bool,
}
