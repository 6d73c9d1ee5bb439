//! The agent sandbox of a run (docs/isolation.md): the options (`--isolation`,
//! `--sandbox-expose`, the scenario's `[sandbox]`), the probe that finds which layers this
//! machine allows, and each agent's [`SandboxSpec`].
use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Duration;

use serde::Deserialize;
use swarm_sandbox::{plan, SandboxSpec};
pub use swarm_sandbox::{
    Isolation, IsolationParseError, IsolationReport, Layer, LayerState, Limits, ISOLATION_ENV,
};

/// What no layer closes, recorded with every sandboxed run.
pub const RESIDUAL: &[&str] = &[
    "timing: in lockstep an agent can delay its answer and another can time the next tick (measured: about 4.6 kbit/s, docs/isolation.md); realtime mode closes it; agents on shared cores contend for CPU",
    "shared counters: the free space of the host's /dev/shm, where every drone folder is, and the host's free memory",
];

/// The run's sandbox options.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SandboxOptions {
    /// `--isolation` (default `best`, or `SWARM_ISOLATION`).
    pub mode: Isolation,
    /// Resource limits (`[sandbox]` keys).
    pub limits: Limits,
    /// Host paths every agent may read besides what its command names
    /// (`--sandbox-expose`, `[sandbox] expose`).
    pub expose: Vec<PathBuf>,
}

impl Default for SandboxOptions {
    /// `SWARM_ISOLATION`'s mode (`best` when unset or invalid; the CLI refuses an invalid
    /// one), default limits, nothing exposed.
    fn default() -> Self {
        SandboxOptions {
            mode: Isolation::from_env().unwrap_or_default(),
            limits: Limits::default(),
            expose: Vec::new(),
        }
    }
}

/// The sandbox every agent of a run gets: the layers the probe found working.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct AgentSandbox {
    /// Layers to apply.
    pub layers: BTreeSet<Layer>,
    pub limits: Limits,
    /// Extra read-only paths.
    pub expose: Vec<PathBuf>,
    /// The agents' working directory (the orchestrator's).
    pub cwd: PathBuf,
}

impl AgentSandbox {
    /// The spec of drone `drone`'s agent of run `run_id`, which runs `exe` (the `swarm`
    /// executable), the shell line `command` if it is a user command, and sees `extra` too.
    /// Without a run (the probe) it sees the host's `/dev/shm`.
    pub fn spec(
        &self,
        exe: &Path,
        run_id: Option<&str>,
        drone: u32,
        command: Option<&str>,
        extra: &[PathBuf],
    ) -> SandboxSpec {
        let mut expose = self.expose.clone();
        expose.extend_from_slice(extra);
        let mut binds = plan::binds_for(exe, command, &self.cwd, &expose);
        let folder = run_id
            .filter(|_| self.confined())
            .map(|id| swarm_world::protocol::drone_folder(id, drone));
        let tick_board = format!(
            "{}/{}",
            swarm_world::protocol::CONFINED_SUBDIR,
            swarm_world::protocol::board::TICK_FILE
        );
        binds.extend(plan::shared_memory(folder.as_deref(), &[&tick_board]));
        SandboxSpec {
            drone,
            layers: self.layers.clone(),
            binds,
            cwd: self.cwd.clone(),
            limits: self.limits,
        }
    }

    /// True when every agent sees its drone's folder alone as `/dev/shm` (a mount namespace
    /// of its own; `protocol::DroneLayout`).
    pub fn confined(&self) -> bool {
        self.layers.contains(&Layer::MountNamespace)
    }
}

/// Why the sandbox cannot be what `--isolation` asks.
#[derive(Debug, thiserror::Error)]
pub enum SandboxError {
    /// `strict` and a layer is missing.
    #[error("--isolation strict: {layer} is {state}; run with --isolation best to fly without it (docs/isolation.md)")]
    Missing {
        /// The first missing layer.
        layer: &'static str,
        state: String,
    },
    /// The probe itself failed.
    #[error("the sandbox probe failed: {0}")]
    Probe(String),
    /// A bad `[sandbox]` table.
    #[error("{path}: [sandbox]: {message}")]
    File {
        /// The scenario file.
        path: PathBuf,
        /// What is wrong, and the fix.
        message: String,
    },
}

/// Runs `exe sandbox --probe` with a built-in agent's view and reads each layer's state.
pub fn probe(
    exe: &Path,
    opts: &SandboxOptions,
) -> Result<swarm_sandbox::launch::ProbeStates, SandboxError> {
    let cwd = std::env::current_dir().unwrap_or_else(|_| PathBuf::from("/"));
    let trial = AgentSandbox {
        layers: Layer::ALL.into_iter().collect(),
        limits: opts.limits,
        expose: opts.expose.clone(),
        cwd,
    };
    let spec = trial.spec(exe, None, 0, None, &[]);
    let json = serde_json::to_string(&spec).map_err(|e| SandboxError::Probe(e.to_string()))?;
    let output = crate::spawn::output_within(
        Command::new(exe)
            .args(["sandbox", "--probe", "--spec", &json])
            .env(
                swarm_sandbox::PARENT_PID_ENV,
                std::process::id().to_string(),
            ),
        Duration::from_secs(20),
    )
    .map_err(SandboxError::Probe)?;
    let (status, out) = (output.status, String::from_utf8_lossy(&output.stdout));
    let err = String::from_utf8_lossy(&output.stderr);
    let line = out.lines().rev().find(|l| l.starts_with('{'));
    match line {
        Some(l) if status.success() => {
            serde_json::from_str(l).map_err(|e| SandboxError::Probe(format!("{e}: {l}")))
        }
        _ => Err(SandboxError::Probe(format!(
            "{status}: {}",
            err.lines().last().unwrap_or("no output")
        ))),
    }
}

/// The sandbox of a run in `opts.mode`: `None` with `off`; refused in `strict` when a
/// layer is missing. The report goes to run.json and metrics.json.
pub fn prepare(
    exe: &Path,
    opts: &SandboxOptions,
) -> Result<(Option<AgentSandbox>, IsolationReport), SandboxError> {
    let residual: Vec<String> = RESIDUAL.iter().map(|s| s.to_string()).collect();
    if opts.mode == Isolation::Off {
        return Ok((
            None,
            swarm_sandbox::launch::report(Isolation::Off, &Default::default(), residual),
        ));
    }
    let states = probe(exe, opts)?;
    let report = swarm_sandbox::launch::report(opts.mode, &states, residual);
    if opts.mode == Isolation::Strict {
        if let Some((layer, state)) = report.missing().into_iter().next() {
            return Err(SandboxError::Missing {
                layer: layer.key(),
                state: state.to_string(),
            });
        }
    }
    let sandbox = AgentSandbox {
        layers: report.applied().into_iter().collect(),
        limits: opts.limits,
        expose: opts.expose.clone(),
        cwd: std::env::current_dir().unwrap_or_else(|_| PathBuf::from("/")),
    };
    Ok((Some(sandbox), report))
}

/// The scenario file's `[sandbox]` table.
#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawSandbox {
    max_processes: Option<u64>,
    max_memory_mb: Option<u64>,
    max_file_size_mb: Option<u64>,
    #[serde(default)]
    expose: Vec<PathBuf>,
}

#[derive(Debug, Default, Deserialize)]
struct SandboxOnly {
    sandbox: Option<RawSandbox>,
}

/// `opts` with the `[sandbox]` table of the scenario text `text` (from `origin`) applied:
/// limits replaced, `expose` paths (relative to the file's folder) added.
pub fn with_scenario(
    mut opts: SandboxOptions,
    text: &str,
    origin: &Path,
) -> Result<SandboxOptions, SandboxError> {
    let err = |message: String| SandboxError::File {
        path: origin.to_path_buf(),
        message,
    };
    let parsed: SandboxOnly = toml::from_str(text).map_err(|e| err(e.to_string()))?;
    let Some(raw) = parsed.sandbox else {
        return Ok(opts);
    };
    let positive = |v: Option<u64>, key: &str, default: u64| match v {
        Some(0) => Err(err(format!(
            "`{key}` must be at least 1 (default {default})"
        ))),
        Some(v) => Ok(v),
        None => Ok(default),
    };
    let d = Limits::default();
    opts.limits = Limits {
        max_processes: positive(raw.max_processes, "max_processes", d.max_processes)?,
        max_memory_mb: positive(raw.max_memory_mb, "max_memory_mb", d.max_memory_mb)?,
        max_file_size_mb: positive(raw.max_file_size_mb, "max_file_size_mb", d.max_file_size_mb)?,
    };
    let base = origin.parent().unwrap_or(Path::new("."));
    for p in raw.expose {
        let abs = if p.is_absolute() { p } else { base.join(p) };
        if !abs.exists() {
            return Err(err(format!(
                "`expose` names {}, which does not exist",
                abs.display()
            )));
        }
        opts.expose.push(abs);
    }
    Ok(opts)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_sandbox_table_sets_limits_and_exposes_paths_beside_the_file() {
        let dir = tempfile::tempdir().unwrap();
        std::fs::create_dir(dir.path().join("lib")).unwrap();
        let file = dir.path().join("s.toml");
        let opts = with_scenario(
            SandboxOptions::default(),
            "[sandbox]\nmax_processes = 8\nexpose = [\"lib\"]\n",
            &file,
        )
        .unwrap();
        assert_eq!(opts.limits.max_processes, 8);
        assert_eq!(opts.limits.max_memory_mb, Limits::default().max_memory_mb);
        assert_eq!(opts.expose, vec![dir.path().join("lib")]);
    }

    #[test]
    fn a_bad_sandbox_table_names_the_file_and_the_key() {
        let file = Path::new("/x/s.toml");
        let e = with_scenario(
            SandboxOptions::default(),
            "[sandbox]\nmax_procs = 8\n",
            file,
        )
        .unwrap_err()
        .to_string();
        assert!(
            e.starts_with("/x/s.toml: [sandbox]: TOML parse error at line 2")
                && e.contains("unknown field `max_procs`"),
            "{e}"
        );
        let e = with_scenario(
            SandboxOptions::default(),
            "[sandbox]\nmax_processes = 0\n",
            file,
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("`max_processes` must be at least 1"), "{e}");
        let e = with_scenario(
            SandboxOptions::default(),
            "[sandbox]\nexpose = [\"nope\"]\n",
            file,
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("/x/nope, which does not exist"), "{e}");
    }
}
