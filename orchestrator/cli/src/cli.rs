//! Command-line interface of `swarm`: every role is a subcommand of the one binary.
use std::path::PathBuf;

use clap::{Args, Parser, Subcommand, ValueEnum};

/// Silent Swarm: a multi-process emulator for drone swarms that fly without communicating.
#[derive(Debug, Parser)]
#[command(name = "swarm", version, about)]
pub struct Cli {
    /// What to do.
    #[command(subcommand)]
    pub command: Cmd,
}

/// Subcommands.
// Parsed once per process: the size of the `run` variant costs nothing.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Subcommand)]
pub enum Cmd {
    /// Fly a scenario (the built-in default when none is given) and write a run folder.
    Run(RunArgs),
    /// Run a grid of scenarios × policies × seeds (in-process in parallel by default) into
    /// results.csv, summary.md and SVG plots; a rerun skips the finished cases. `--shard K/N`
    /// flies one slice; `swarm sweep merge OUT DIR...` joins the slices.
    Sweep(swarm_lab::sweep::SweepCli),
    /// Check a scenario file and print what it resolves to, or a sweep file and every case
    /// of it.
    Validate {
        /// Scenario file, or sweep file (it has `policies`, `seeds`, `[user_agents.*]` or
        /// `[[families]]`: every case's scenario is checked).
        file: PathBuf,
        /// Override the number of drones (scenario files).
        #[arg(long)]
        agents: Option<usize>,
    },
    /// The scale benchmark: multi-process against the all-core in-process twin, per N.
    Bench(BenchArgs),
    /// Remove the iceoryx2 files of runs whose orchestrator died (never of live runs).
    Clean,
    /// Describe the wire protocol (for agents written in other languages).
    Protocol {
        /// Print, as JSON, each wire type's size, alignment, iceoryx2 type name and every
        /// field's offset, size and type, plus the protocol's constants.
        #[arg(long, required = true)]
        layout: bool,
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
    /// The world process (spawned by `swarm run`; its arguments come on stdin).
    World,
    /// One half of remote drones' links over Zenoh (`--listen`: the world's half, spawned by
    /// `swarm run --remote-drones`; `--connect`: the agents' half without agents). Only the
    /// named drones' own channels cross. See docs/remote.md.
    #[cfg(feature = "zenoh")]
    Link {
        /// Run id.
        #[arg(long)]
        run: String,
        /// The drones whose channels cross (`3`, `8-15`).
        #[arg(long)]
        drones: String,
        /// Listen on this endpoint (`tcp/HOST:PORT`): the world's host.
        #[arg(long, conflicts_with = "connect", required_unless_present = "connect")]
        listen: Option<String>,
        /// Connect to these endpoints (`tcp/HOST:PORT`, comma-separated): the agents' host.
        #[arg(long, value_delimiter = ',')]
        connect: Vec<String>,
        /// Longest sleep between two looks at this host's side, microseconds.
        #[arg(long, default_value_t = 200)]
        poll_us: u64,
    },
    /// On the agents' host: start the remote drones' agents and link them to the world's host
    /// (the command `swarm run --remote-drones` prints). See docs/remote.md.
    #[cfg(feature = "zenoh")]
    Agents {
        /// Run id (as printed).
        #[arg(long)]
        run: String,
        /// The remote drones (as printed: `8-15`).
        #[arg(long)]
        range: String,
        /// The world's host and first link port, `HOST:PORT` (as printed).
        #[arg(long)]
        link: String,
        /// The token file the run wrote (`remote-tokens.txt` in its run folder), copied here.
        #[arg(long)]
        tokens: PathBuf,
        /// Folder for the agents' logs (default `swarm-agents-<run id>`).
        #[arg(long)]
        log_dir: Option<PathBuf>,
        /// Longest sleep between two looks at this host's side, microseconds.
        #[arg(long, default_value_t = 200)]
        poll_us: u64,
    },
    /// The agent sandbox's launcher (spawned by `swarm run` for every agent): applies the
    /// layers of `--spec` and execs the command after `--`; `--probe` only tries them and
    /// prints each layer's state (docs/isolation.md).
    #[command(hide = true)]
    Sandbox {
        /// The sandbox, as JSON (`swarm_sandbox::SandboxSpec`).
        #[arg(long)]
        spec: String,
        /// Try every layer and print their states as JSON instead of running a command.
        #[arg(long)]
        probe: bool,
        /// The agent's command line.
        #[arg(last = true)]
        command: Vec<std::ffi::OsString>,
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

impl Cmd {
    /// A process `swarm run` spawns (it logs at info into its log file).
    pub fn is_child_role(&self) -> bool {
        #[cfg(feature = "zenoh")]
        if matches!(self, Cmd::Link { .. }) {
            return true;
        }
        matches!(self, Cmd::World | Cmd::Agent { .. })
    }
}

/// Arguments of `swarm run`.
#[derive(Debug, Args, Clone)]
pub struct RunArgs {
    /// Scenario file (default: the built-in default scenario, scenarios/default.toml).
    pub scenario: Option<PathBuf>,
    /// Number of drones (overrides the scenario's count).
    #[arg(long)]
    pub agents: Option<usize>,
    /// Policy: a name of the binary's registry (`swarm run --help` lists them).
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
    /// Exit 0 even when an agent was lost for a reason the fault plan did not inject
    /// (otherwise exit 4, outcome `agents_lost`).
    #[arg(long)]
    pub allow_lost_agents: bool,
    /// Do not record the drones' sensed neighbours (smaller records for large swarms).
    #[arg(long)]
    pub no_frames: bool,
    // Help from the grammar itself (one definition).
    #[arg(long = "fault", value_name = "SPEC", help = fault_help())]
    pub faults: Vec<String>,
    /// Tick mode: `lockstep` (default: wait for every live agent) or `realtime` (tick at --hz).
    #[arg(long, value_enum, default_value_t = TickMode::Lockstep)]
    pub mode: TickMode,
    /// Tick rate of `--mode realtime`, Hz.
    #[arg(long)]
    pub hz: Option<f64>,
    /// Run CMD (through `/bin/sh -c`) as the agent of every drone, or of the drones in RANGE
    /// (`3`, `0-7`, `0-3,8-11`); repeatable, the other drones keep the built-in agent.
    /// `{run}`, `{id}` and `{swarm}` (this executable) are substituted; SWARM_RUN,
    /// SWARM_DRONE, SWARM_EXE are set. Overrides the scenario's [[agents]] for the drones it
    /// names. See docs/scenario-format.md.
    #[arg(long = "agent-cmd", value_name = "[RANGE=]CMD")]
    pub agent_cmd: Vec<String>,
    /// The agent sandbox: `best` (default: every layer this machine allows, the others
    /// recorded as refused), `strict` (exit 2 if any layer cannot be applied) or `off`
    /// (agents unconfined, for gdb and strace; warned). See docs/isolation.md.
    #[arg(long, env = swarm_runtime::sandbox::ISOLATION_ENV, default_value = "best", value_parser = parse_isolation)]
    pub isolation: swarm_runtime::sandbox::Isolation,
    /// A host path (file or folder) every sandboxed agent may read, at the same place
    /// (repeatable; also `[sandbox] expose`): e.g. a Python package the policy imports from
    /// outside its venv. An agent sees only the system folders, its executable and the
    /// files its command names.
    #[arg(long = "sandbox-expose", value_name = "PATH")]
    pub sandbox_expose: Vec<PathBuf>,
    /// Fly the drones in RANGE (`8-15`) with agents on another host: this host runs one link
    /// per drone (listening on `--link-listen`, one port per drone), writes their tokens to
    /// `remote-tokens.txt` in the run folder and prints the command to run there. See
    /// docs/remote.md.
    #[cfg(feature = "zenoh")]
    #[arg(long, value_name = "RANGE")]
    pub remote_drones: Option<String>,
    /// Where the remote drones' links listen: `HOST:PORT`, an address of this host the other
    /// host reaches (the k-th remote drone uses PORT+k).
    #[cfg(feature = "zenoh")]
    #[arg(long, default_value = "127.0.0.1:17450", requires = "remote_drones")]
    pub link_listen: String,
    /// How long the run waits for the remote agents to attach, seconds.
    #[cfg(feature = "zenoh")]
    #[arg(long, default_value_t = swarm_runtime::plan::remote::DEFAULT_WAIT_S)]
    pub remote_wait_s: f64,
    /// Tests only: run PATH as drone DRONE's agent (`PATH agent --run ID --id DRONE`).
    #[arg(long = "agent-exe", value_name = "DRONE=PATH", hide = true)]
    pub agent_exe: Vec<String>,
    /// Re-fly the case KEY (`family|value|policy|agents|seed`: the `case` column of
    /// results.csv) of the sweep folder given by --sweep, with its recording and report.
    #[arg(
        long,
        value_name = "KEY",
        requires = "sweep",
        conflicts_with_all = ["scenario", "agents", "policy", "seed", "max_ticks", "fixed_compute_us"]
    )]
    pub case: Option<String>,
    /// The sweep output folder (its sweep.json names the sweep file) of --case.
    #[arg(long, value_name = "DIR", requires = "case")]
    pub sweep: Option<PathBuf>,
}

/// How `swarm run` paces its ticks (`--mode`); clap refuses any other word, listing these.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum TickMode {
    /// Wait for every live agent's command (deterministic).
    Lockstep,
    /// Tick at `--hz`; a late command misses its tick.
    Realtime,
}

fn parse_isolation(text: &str) -> Result<swarm_runtime::sandbox::Isolation, String> {
    text.parse()
        .map_err(|e: swarm_runtime::sandbox::IsolationParseError| e.to_string())
}

/// `--fault`'s help: the grammar the parser quotes in its refusals.
fn fault_help() -> String {
    format!(
        "Inject a fault (repeatable; added to the scenario's [[faults]]): {}. See docs/faults.md",
        swarm_runtime::plan::grammar().replace(" | ", ", ")
    )
}

/// Arguments of `swarm bench`.
#[derive(Debug, Args, Clone)]
pub struct BenchArgs {
    /// Agent counts, comma-separated.
    #[arg(long, value_delimiter = ',', default_value = "1,4,16,64,256,1024")]
    pub agents: Vec<usize>,
    /// Ticks per case.
    #[arg(long, default_value_t = 200)]
    pub ticks: u64,
    /// Policies, comma-separated; `fixed-compute:US` spins US microseconds.
    #[arg(
        long,
        value_delimiter = ',',
        default_value = "fixed-compute:0,fixed-compute:50,orca-alpha"
    )]
    pub policies: Vec<String>,
    /// Wake-up yield windows to compare, µs, comma-separated (0 = pure event wait).
    #[arg(long, value_delimiter = ',', default_value = "0")]
    pub wake_yield_us: Vec<u32>,
    /// Fly the multi-process runs in realtime mode at this rate (Hz) and count deadline
    /// misses; the in-process twin stays lockstep (equal digests = no miss changed a thing).
    #[arg(long)]
    pub realtime_hz: Option<f64>,
    /// Output folder (default runs/bench-<time>).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Fly the multi-process runs with this agent command, as `swarm run --agent-cmd`
    /// (repeatable; the in-process twin keeps the built-in policy).
    #[arg(long = "agent-cmd", value_name = "[RANGE=]CMD")]
    pub agent_cmd: Vec<String>,
}
