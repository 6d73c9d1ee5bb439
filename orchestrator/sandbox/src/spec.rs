//! What a sandbox is made of: the isolation mode, the layers, the filesystem view and the
//! resource limits, as the orchestrator hands them to the launcher (JSON in argv).
use std::collections::BTreeSet;
use std::path::PathBuf;

use serde::{Deserialize, Serialize};

/// Environment variable that sets the default of `--isolation` (CI runs `strict`).
pub const ISOLATION_ENV: &str = "SWARM_ISOLATION";

/// How hard the orchestrator insists on the sandbox.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Isolation {
    /// Every layer or no run: exit 2 naming the missing feature.
    Strict,
    /// Every layer this kernel and user allow; the others are recorded as refused.
    #[default]
    Best,
    /// No sandbox (for gdb and strace); warned at every run.
    Off,
}

/// A bad `--isolation` / `SWARM_ISOLATION` value.
#[derive(Debug, thiserror::Error)]
#[error("unknown isolation `{0}`: use strict, best or off")]
pub struct IsolationParseError(pub String);

impl std::str::FromStr for Isolation {
    type Err = IsolationParseError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "strict" => Ok(Isolation::Strict),
            "best" => Ok(Isolation::Best),
            "off" => Ok(Isolation::Off),
            other => Err(IsolationParseError(other.to_string())),
        }
    }
}

impl std::fmt::Display for Isolation {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Isolation::Strict => "strict",
            Isolation::Best => "best",
            Isolation::Off => "off",
        })
    }
}

impl Isolation {
    /// `SWARM_ISOLATION` if set and valid, else the default (`best`).
    pub fn from_env() -> Result<Self, IsolationParseError> {
        match std::env::var(ISOLATION_ENV) {
            Ok(v) if !v.is_empty() => v.parse(),
            _ => Ok(Isolation::default()),
        }
    }
}

/// One confinement layer, in the order the launcher applies them.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Layer {
    /// Every descriptor but stdio (and the token on stdin) closed before exec.
    CloseFds,
    /// A user namespace: the agent holds no capability outside it, none at all after exec.
    UserNamespace,
    /// A network namespace with only a loopback that is down.
    NetworkNamespace,
    /// An IPC namespace: its own SysV queues, semaphores and shm, and POSIX mqueues.
    IpcNamespace,
    /// A pid namespace: the agent sees only its own processes, and they all die with it.
    PidNamespace,
    /// A mount namespace with a view of only what the agent needs (private /tmp, no home,
    /// no run folder, no scenario files).
    MountNamespace,
    /// Process, memory and file-size limits.
    Rlimits,
    /// Landlock: read-only filesystem but for the agent's own places, no TCP, and the
    /// signal and abstract-unix-socket scopes.
    Landlock,
    /// A seccomp filter: no ptrace, no process_vm_*, no socket family but AF_UNIX, no new
    /// namespaces, no keyrings, no io_uring, no bpf.
    Seccomp,
}

impl Layer {
    /// Every layer, in application order.
    pub const ALL: [Layer; 9] = [
        Layer::CloseFds,
        Layer::UserNamespace,
        Layer::NetworkNamespace,
        Layer::IpcNamespace,
        Layer::PidNamespace,
        Layer::MountNamespace,
        Layer::Rlimits,
        Layer::Landlock,
        Layer::Seccomp,
    ];

    /// The name used in run.json, metrics.json and messages.
    pub fn key(self) -> &'static str {
        match self {
            Layer::CloseFds => "close_fds",
            Layer::UserNamespace => "user_namespace",
            Layer::NetworkNamespace => "network_namespace",
            Layer::IpcNamespace => "ipc_namespace",
            Layer::PidNamespace => "pid_namespace",
            Layer::MountNamespace => "mount_namespace",
            Layer::Rlimits => "rlimits",
            Layer::Landlock => "landlock",
            Layer::Seccomp => "seccomp",
        }
    }
}

/// A path of the host the agent sees, read-only unless `writable`: at the same place, or
/// the host's `source` shown at `path` (the drone folder as `/dev/shm`).
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Bind {
    /// Absolute path in the agent's view (a directory or a file).
    pub path: PathBuf,
    /// Writable (only the drone's iceoryx2 folder is).
    pub writable: bool,
    /// The host path shown at `path`, when it is another one (only in a view of its own:
    /// without a mount namespace the agent sees `path` itself).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub source: Option<PathBuf>,
}

impl Bind {
    /// The host path to show.
    pub fn host(&self) -> &std::path::Path {
        self.source.as_deref().unwrap_or(&self.path)
    }
}

/// Resource limits of one agent (every process it starts shares the process limit).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Limits {
    /// `RLIMIT_NPROC`: processes and threads of the agent (in its own user namespace).
    pub max_processes: u64,
    /// `RLIMIT_AS`: address space of each process, MiB.
    pub max_memory_mb: u64,
    /// `RLIMIT_FSIZE`: largest file a process may write, MiB (its log included).
    pub max_file_size_mb: u64,
}

impl Default for Limits {
    fn default() -> Self {
        // Generous for a Python agent with numpy (its address space is ~1 GiB of mostly
        // reserved memory), tight enough that a fork bomb or a runaway allocation stays
        // the agent's own problem.
        Limits {
            max_processes: 256,
            max_memory_mb: 8192,
            max_file_size_mb: 1024,
        }
    }
}

/// Everything the launcher needs to confine one agent.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct SandboxSpec {
    /// The drone (for messages).
    pub drone: u32,
    /// The layers to apply; failing to apply one is fatal (the probe found them working).
    pub layers: BTreeSet<Layer>,
    /// What the agent sees of the host, besides its own /proc, /dev and private /tmp.
    pub binds: Vec<Bind>,
    /// Working directory of the agent (created empty in the view when not bound).
    pub cwd: PathBuf,
    /// Resource limits.
    pub limits: Limits,
}

impl SandboxSpec {
    /// True when `layer` is to be applied.
    pub fn has(&self, layer: Layer) -> bool {
        self.layers.contains(&layer)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn isolation_modes_parse_and_print_back() {
        for m in [Isolation::Strict, Isolation::Best, Isolation::Off] {
            assert_eq!(m.to_string().parse::<Isolation>().unwrap(), m);
        }
        let e = "loose".parse::<Isolation>().unwrap_err();
        assert_eq!(
            e.to_string(),
            "unknown isolation `loose`: use strict, best or off"
        );
    }

    #[test]
    fn a_spec_round_trips_through_json() {
        let spec = SandboxSpec {
            drone: 3,
            layers: Layer::ALL.into_iter().collect(),
            binds: vec![
                Bind {
                    path: "/usr".into(),
                    writable: false,
                    source: None,
                },
                Bind {
                    path: "/dev/shm".into(),
                    writable: true,
                    source: Some("/dev/shm/ssw-0/r/d0".into()),
                },
            ],
            cwd: "/work".into(),
            limits: Limits::default(),
        };
        let text = serde_json::to_string(&spec).unwrap();
        assert_eq!(serde_json::from_str::<SandboxSpec>(&text).unwrap(), spec);
        assert!(text.contains("\"mount_namespace\""));
    }
}
