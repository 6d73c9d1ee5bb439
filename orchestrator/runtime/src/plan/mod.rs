//! The run plan: everything a `swarm run` will do beyond flying, decided from its
//! arguments and the scenario file before any process starts (every refusal is exit 2).
//! Pure data and parsing: the fault grammar ([`faults`]), who runs each drone's agent
//! ([`agents`], [`agent_spec`]), the remote drones ([`remote`]), and [`from_args`], which
//! builds the [`Supervision`] the supervisor executes. Nothing here spawns or waits.
use std::path::Path;

pub mod agent_spec;
pub mod agents;
mod error;
pub mod faults;
pub mod names;
pub mod remote;

pub use agent_spec::{
    launchers, parse_cli_spec, parse_range, scenario_agent_specs, scenario_agent_specs_str,
    AgentCmdError, AgentCmdSpec,
};
pub use agents::{substitute, AgentLauncher, AgentPlan, UserAgent};
pub use error::{FaultError, FaultFileError, FaultProblem, PlanError};
pub use faults::{
    grammar, kill_draw, parse_all, scenario_fault_specs, scenario_fault_specs_str, Fault,
};
pub use remote::{RemoteError, RemotePlan};

use crate::sandbox::{Isolation, SandboxOptions};

/// What a run does beyond flying: the fault plan, realtime mode, fixture agents. The
/// default is a plain lockstep run.
#[derive(Debug, Clone, Default)]
pub struct Supervision {
    /// The fault plan (process faults are executed by the orchestrator, sensor faults by
    /// the world's engine).
    pub faults: Vec<Fault>,
    /// Realtime mode at this rate (Hz); None = lockstep.
    pub realtime_hz: Option<f64>,
    /// Who runs each drone's agent (default: the built-in `swarm agent` for every drone).
    pub agents: AgentPlan,
    /// Drones whose agents attach from another host (their launchers are local links).
    pub remote: Option<RemotePlan>,
    /// The agent sandbox (docs/isolation.md).
    pub sandbox: SandboxOptions,
}

/// How a multi-process run paces its ticks (the CLI's `--mode`).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub enum TickMode {
    /// Wait for every live agent's command (deterministic).
    #[default]
    Lockstep,
    /// Tick at a rate; a late command misses its tick.
    Realtime,
}

/// The `swarm run` options the supervision plan is made from: the CLI's `RunArgs` fields of
/// the same names, passed as values so the runtime does not depend on the CLI.
#[derive(Debug, Clone, Default)]
pub struct SupervisionArgs {
    pub scenario: Option<std::path::PathBuf>,
    pub faults: Vec<String>,
    pub mode: TickMode,
    pub hz: Option<f64>,
    pub in_process: bool,
    pub agent_exe: Vec<String>,
    /// `--agent-cmd [RANGE=]CMD` (repeatable), over the scenario's `[[agents]]`.
    pub agent_cmd: Vec<String>,
    pub isolation: Isolation,
    /// `--sandbox-expose PATH` (repeatable).
    pub sandbox_expose: Vec<std::path::PathBuf>,
}

/// The plan of a `swarm run`, from its arguments and the scenario file's `[[faults]]`,
/// `[[agents]]` and `[sandbox]` (the file is read once); every refusal (exit 2) comes
/// before any process.
pub fn from_args(
    args: &SupervisionArgs,
    scenario: &swarm_world::scenario::Scenario,
) -> Result<Supervision, PlanError> {
    let n = scenario.drones();
    let file = match &args.scenario {
        Some(path) => Some((path.as_path(), read_scenario(path)?)),
        None => None,
    };
    let file = file.as_ref().map(|(p, t)| (*p, t.as_str()));
    let faults = fault_plan(args, file, n)?;
    let realtime_hz = tick_rate(args)?;
    if args.in_process {
        if realtime_hz.is_some() {
            return Err(PlanError::RealtimeInProcess);
        }
        if let Some(f) = faults.iter().find(|f| f.is_process()) {
            return Err(PlanError::ProcessFaultInProcess { fault: f.clone() });
        }
    }
    let agents = agents_of(args, file, n)?;
    let mut sandbox = SandboxOptions {
        mode: args.isolation,
        limits: Default::default(),
        expose: args.sandbox_expose.clone(),
    };
    if let Some((path, text)) = file {
        sandbox = crate::sandbox::with_scenario(sandbox, text, path)?;
    }
    Ok(Supervision {
        faults,
        realtime_hz,
        agents,
        remote: None,
        sandbox,
    })
}

fn read_scenario(path: &Path) -> Result<String, FaultFileError> {
    std::fs::read_to_string(path).map_err(|error| FaultFileError::Read {
        path: path.to_path_buf(),
        error,
    })
}

/// The scenario's `[[faults]]`, then every `--fault`.
fn fault_plan(
    args: &SupervisionArgs,
    file: Option<(&Path, &str)>,
    n: usize,
) -> Result<Vec<Fault>, PlanError> {
    let mut faults = Vec::new();
    if let Some((path, text)) = file {
        let specs = scenario_fault_specs_str(text).map_err(|error| FaultFileError::Syntax {
            path: path.to_path_buf(),
            error,
        })?;
        for (spec, line) in specs {
            let f = Fault::parse(&spec, n).map_err(|error| PlanError::ScenarioFault {
                path: path.to_path_buf(),
                line,
                error,
            })?;
            faults.push(f);
        }
    }
    for spec in &args.faults {
        faults.push(Fault::parse(spec, n).map_err(PlanError::CliFault)?);
    }
    Ok(faults)
}

/// `--mode` and `--hz`: the realtime rate, or None in lockstep.
fn tick_rate(args: &SupervisionArgs) -> Result<Option<f64>, PlanError> {
    match (args.mode, args.hz) {
        (TickMode::Lockstep, None) => Ok(None),
        (TickMode::Lockstep, Some(_)) => Err(PlanError::HzWithoutRealtime),
        (TickMode::Realtime, Some(hz)) if hz.is_finite() && hz > 0.0 && hz <= 10_000.0 => {
            Ok(Some(hz))
        }
        (TickMode::Realtime, Some(hz)) => Err(PlanError::BadHz { hz }),
        (TickMode::Realtime, None) => Err(PlanError::RealtimeNeedsHz),
    }
}

/// Who runs each drone: `[[agents]]`, `--agent-cmd`, then the test-only `--agent-exe`.
fn agents_of(
    args: &SupervisionArgs,
    file: Option<(&Path, &str)>,
    n: usize,
) -> Result<AgentPlan, PlanError> {
    let from_file = match file {
        Some((path, text)) => scenario_agent_specs_str(text, path, n)?,
        None => Vec::new(),
    };
    let mut agents = plan_of(&from_file, &args.agent_cmd, n)?;
    if args.in_process {
        if let Some(first) = args.agent_cmd.first() {
            let at = format!("--agent-cmd {first:?}");
            return Err(AgentCmdError::InProcess { at }.into());
        }
        if agents.has_commands() {
            let path = file.map_or(Path::new(""), |(p, _)| p);
            let at = format!("{}: [[agents]]", path.display());
            return Err(AgentCmdError::InProcess { at }.into());
        }
    }
    for a in &args.agent_exe {
        let spec = || a.clone();
        let (d, p) = a
            .split_once('=')
            .ok_or_else(|| PlanError::AgentExeSyntax { spec: spec() })?;
        let d: u32 = d
            .parse()
            .map_err(|_| PlanError::AgentExeDrone { spec: spec() })?;
        if d as usize >= n {
            return Err(PlanError::AgentExeNoSuchDrone {
                spec: spec(),
                drones: n,
            });
        }
        let exe = AgentLauncher::Exe(std::path::PathBuf::from(p));
        agents.launchers.insert(d, exe);
    }
    Ok(agents)
}

/// The agent plan of a run of `drones` drones: the scenario file's `[[agents]]`, overridden
/// by `--agent-cmd` specs for the drones they name (`swarm bench` passes no file).
pub fn agent_plan(
    scenario: Option<&Path>,
    agent_cmd: &[String],
    drones: usize,
) -> Result<AgentPlan, AgentCmdError> {
    let from_file = match scenario {
        Some(path) => scenario_agent_specs(path, drones)?,
        None => Vec::new(),
    };
    plan_of(&from_file, agent_cmd, drones)
}

fn plan_of(
    from_file: &[AgentCmdSpec],
    agent_cmd: &[String],
    drones: usize,
) -> Result<AgentPlan, AgentCmdError> {
    let cli = agent_cmd
        .iter()
        .map(|s| parse_cli_spec(s, drones))
        .collect::<Result<Vec<_>, _>>()?;
    Ok(AgentPlan {
        launchers: launchers(from_file, &cli)?,
        ..AgentPlan::default()
    })
}
