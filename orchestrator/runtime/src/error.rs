//! Why a run fails: [`RunError`], shared by every part of the runtime (the start, the
//! supervisor, the world port, the agents), and [`ipc`], its iceoryx2 case.
use std::path::PathBuf;

use crate::cleanup;
use crate::sink::SinkError;
use swarm_world::protocol::codec;

/// Why a run failed.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// The run folder could not be written.
    #[error("cannot write the run folder {path}: {source}")]
    Folder {
        /// Folder.
        path: PathBuf,
        /// Cause.
        #[source]
        source: std::io::Error,
    },
    /// The run folder is refused (busy, unwritable).
    #[error(transparent)]
    Dir(#[from] crate::rundir::RunDirError),
    /// The per-user iceoryx2 runs root is refused (not ours, not 0700, a symlink).
    #[error(transparent)]
    Root(#[from] cleanup::RootError),
    /// A process could not be started.
    #[error("cannot start {role} ({exe}): {source}")]
    Spawn {
        role: String,
        /// Executable.
        exe: PathBuf,
        /// Cause.
        #[source]
        source: std::io::Error,
    },
    /// iceoryx2 failed in the orchestrator.
    #[error(transparent)]
    Ipc(#[from] swarm_world::IpcError),
    /// The run's services could not be opened.
    #[error("cannot open the run's services: {0}")]
    Services(#[source] Box<swarm_world::node::WorldError>),
    /// The world reported a failure.
    #[error("the world failed: {0} (see {1})")]
    World(String, String),
    /// The world exited before the run ended.
    #[error("the world exited ({status}) before the run ended (see {log})")]
    WorldExited {
        /// Exit status.
        status: String,
        /// The log of the world incarnation that exited.
        log: String,
    },
    /// Every agent exited before the run started (the first one is named).
    #[error("every agent exited before the run started; {role} {detail}")]
    AgentExited {
        role: String,
        /// Its command, exit status and the last lines of its log.
        detail: String,
    },
    /// Writing outputs failed.
    #[error(transparent)]
    Sink(#[from] SinkError),
    /// A policy could not be built (in-process).
    #[error(transparent)]
    Policy(#[from] swarm_agent::PolicyError),
    /// A report could not be decoded.
    #[error(transparent)]
    Codec(#[from] codec::CodecError),
    /// The agent sandbox cannot be what `--isolation` asks.
    #[error(transparent)]
    Sandbox(#[from] crate::sandbox::SandboxError),
}
