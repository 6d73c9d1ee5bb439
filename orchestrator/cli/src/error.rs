//! The `swarm` command's errors and their exit codes (0 ok, 1 replay mismatch, 2 bad
//! input, 3 run failure; the README's "Exit codes").
use swarm_runtime::run::RunError;
use swarm_world::scenario;

/// An error of a subcommand, with its exit code.
#[derive(Debug, thiserror::Error)]
pub enum CommandError {
    /// Bad user input (scenario, arguments): exit 2.
    #[error(transparent)]
    Input(#[from] scenario::ScenarioError),
    /// The run failed: exit 3.
    #[error(transparent)]
    Run(#[from] RunError),
    /// The world process failed: exit 3.
    #[error(transparent)]
    World(#[from] swarm_world::node::WorldError),
    /// The agent process failed: exit 3.
    #[error(transparent)]
    Agent(#[from] swarm_agent::node::AgentError),
    /// A refused fault plan, tick mode or fixture agent: exit 2.
    #[error(transparent)]
    Plan(#[from] swarm_runtime::plan::PlanError),
    /// Bad command-line arguments (a malformed bench policy, a sweep file): exit 2.
    #[error("{0}")]
    BadArgs(String),
    /// Agents were lost without an injected fault (outcome `agents_lost`): exit 4.
    #[error("outcome agents_lost: {} agent(s) lost without an injected fault ({}); the run's figures are not results (fix the agent, or pass --allow-lost-agents to keep such runs)", failures.len(), failures.join("; "))]
    AgentsLost {
        /// One line per lost agent.
        failures: Vec<String>,
    },
    /// Replay found a difference: exit 1.
    #[error("{0}")]
    Mismatch(String),
    /// Anything else: exit 3.
    #[error(transparent)]
    Other(#[from] anyhow::Error),
}

impl CommandError {
    /// The process exit code.
    pub fn exit_code(&self) -> u8 {
        match self {
            CommandError::Input(_) => 2,
            CommandError::BadArgs(_) | CommandError::Plan(_) => 2,
            CommandError::Run(RunError::Dir(swarm_runtime::rundir::RunDirError::InUse {
                ..
            })) => 2,
            // `--isolation strict` on a machine that lacks a layer: the request, not the run.
            CommandError::Run(RunError::Sandbox(
                swarm_runtime::sandbox::SandboxError::Missing { .. },
            )) => 2,
            CommandError::Mismatch(_) => 1,
            CommandError::AgentsLost { .. } => 4,
            _ => 3,
        }
    }
}
