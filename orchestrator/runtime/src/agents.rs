//! Starting and inspecting agent processes per the run's [`AgentPlan`]: the one function
//! behind an agent's first spawn and every restart, the cleanup of a dead agent's nodes, and
//! its log's last lines for messages.
use std::path::{Path, PathBuf};

use crate::error::RunError;
use crate::plan::{substitute, AgentLauncher, AgentPlan};
use crate::spawn::{self, Spawned};

mod report;

pub use report::{AgentExit, AgentWatch};

/// Starts drone `drone`'s agent per `plan`, output to `log`, as role `agent-<drone>`:
/// the one function behind the first spawn and every restart. With a sandbox, the process
/// spawned is the launcher (`swarm-agent sandbox`, or this executable's `swarm sandbox`
/// without the lean agent; `crate::lean`), which confines itself and runs the built-in
/// agent in place or execs the user's (docs/isolation.md).
pub fn spawn_agent(
    plan: &AgentPlan,
    swarm_exe: &Path,
    run_id: &str,
    drone: u32,
    log: &Path,
) -> Result<Spawned, RunError> {
    let launcher = plan.launcher(drone);
    let role = format!("agent-{drone}");
    // The lean executable launches every agent and runs the built-in one.
    let agent_exe = plan.lean_exe.as_deref().unwrap_or(swarm_exe);
    let builtin_args = || {
        vec![
            "agent".to_string(),
            "--run".into(),
            run_id.to_string(),
            "--id".into(),
            drone.to_string(),
        ]
    };
    let (exe, args, env, group) = match launcher {
        AgentLauncher::Builtin => (agent_exe.to_path_buf(), builtin_args(), vec![], false),
        AgentLauncher::Exe(p) => (p.clone(), builtin_args(), vec![], false),
        AgentLauncher::Command { cmd, .. } => {
            let env = vec![
                ("SWARM_RUN".to_string(), run_id.to_string()),
                ("SWARM_DRONE".to_string(), drone.to_string()),
                (
                    "SWARM_EXE".to_string(),
                    swarm_exe.to_string_lossy().to_string(),
                ),
                (
                    "SWARM_SERVICE_PREFIX".to_string(),
                    swarm_world::protocol::run_prefix(run_id),
                ),
            ];
            let line = substitute(cmd, run_id, drone, swarm_exe);
            // Its own group: a wrapper's children are stopped, killed and torn down with it.
            (PathBuf::from("/bin/sh"), vec!["-c".into(), line], env, true)
        }
    };
    if !is_executable(&exe) {
        // Found here, not by the launcher's exec inside the sandbox: a start that cannot
        // work stays a spawn failure (exit 3) whether or not the agent is sandboxed.
        return Err(RunError::Spawn {
            role,
            exe,
            source: std::io::Error::from(std::io::ErrorKind::PermissionDenied),
        });
    }
    let sandbox = plan
        .sandbox
        .as_ref()
        .filter(|_| !plan.unconfined.contains(&drone));
    let spawned = if let Some(sandbox) = sandbox {
        let (line, mut extra) = match launcher {
            AgentLauncher::Command { .. } => (args.last().map(String::as_str), vec![]),
            AgentLauncher::Exe(p) => (None, vec![p.clone()]),
            AgentLauncher::Builtin => (None, vec![]),
        };
        if agent_exe != swarm_exe {
            extra.push(agent_exe.to_path_buf());
        }
        let spec = sandbox.spec(swarm_exe, Some(run_id), drone, line, &extra);
        let mut env = env.clone();
        env.extend(drone_dir_env(run_id, drone, sandbox.confined())?);
        let mut sandboxed = vec![
            "sandbox".to_string(),
            "--spec".into(),
            serde_json::to_string(&spec).expect("a sandbox spec is plain data"),
            "--".into(),
            exe.to_string_lossy().to_string(),
        ];
        sandboxed.extend(args.iter().cloned());
        spawn::Launch::swarm(agent_exe, &sandboxed, &role, log)
            .env(&env)
            .own_group()
            .spawn()
    } else if matches!(launcher, AgentLauncher::Builtin) {
        spawn::Launch::swarm(&exe, &args, &role, log).spawn()
    } else {
        let mut env = env.clone();
        env.extend(drone_dir_env(run_id, drone, false)?);
        let launch = spawn::Launch::foreign(&exe, &args, &role, log).env(&env);
        if group { launch.own_group() } else { launch }.spawn()
    };
    spawned.map_err(|source| RunError::Spawn {
        role: role.clone(),
        exe,
        source,
    })
}

/// The agent's [`swarm_world::protocol::DRONE_ROOT_ENV`] and `DRONE_DIR_ENV`: where its
/// drone's iceoryx2 files are.
fn drone_dir_env(
    run_id: &str,
    drone: u32,
    confined: bool,
) -> Result<[(String, String); 2], RunError> {
    let layout =
        swarm_world::protocol::DroneLayout::world(run_id, drone, confined).map_err(|e| {
            RunError::Spawn {
                role: format!("agent-{drone}"),
                exe: PathBuf::from("swarm"),
                source: std::io::Error::other(e.to_string()),
            }
        })?;
    Ok(layout.env())
}

/// Removes what the dead agents of drone `drone` left registered in the drone's folder
/// (their node holds one of each service's two node slots, so a restarted agent would be
/// refused as a second one). Retried for up to a second: iceoryx2 lets one cleaner in at a
/// time, and the world may be cleaning the same node.
pub fn clean_dead_agent_nodes(plan: &AgentPlan, run_id: &str, drone: u32) {
    use iceoryx2::prelude::*;
    let confined =
        plan.sandbox.as_ref().is_some_and(|s| s.confined()) && !plan.unconfined.contains(&drone);
    let Ok(config) = swarm_world::protocol::DroneLayout::world(run_id, drone, confined)
        .and_then(|l| l.config(run_id))
    else {
        return;
    };
    let Ok(node) = NodeBuilder::new()
        .config(&config)
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<swarm_world::drone::Drone>()
    else {
        return;
    };
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(1);
    loop {
        let _ = node.try_cleanup_dead_nodes();
        let mut dead = 0;
        let _ = Node::<swarm_world::drone::Drone>::list(&config, |state| {
            if matches!(state, NodeState::Dead(_)) {
                dead += 1;
            }
            CallbackProgression::Continue
        });
        if dead == 0 || std::time::Instant::now() >= deadline {
            return;
        }
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
}

/// True when `path` is a file someone may execute (what exec needs besides the loader).
fn is_executable(path: &Path) -> bool {
    use std::os::unix::fs::PermissionsExt;
    std::fs::metadata(path).is_ok_and(|m| m.is_file() && m.permissions().mode() & 0o111 != 0)
}

/// The last `n` non-empty lines of `log` (fewer if it has fewer), for messages.
pub fn last_lines(log: &Path, n: usize) -> Vec<String> {
    let text = std::fs::read_to_string(log).unwrap_or_default();
    let mut lines: Vec<String> = text
        .lines()
        .rev()
        .filter(|l| !l.trim().is_empty())
        .take(n)
        .map(str::to_string)
        .collect();
    lines.reverse();
    lines
}

/// "last lines of logs/agent-3.log: …" (or "logs/agent-3.log is empty").
pub fn log_tail_text(dir: &Path, log: &Path) -> String {
    let shown = log.strip_prefix(dir).unwrap_or(log).display().to_string();
    let lines = last_lines(log, 5);
    if lines.is_empty() {
        format!("{shown} is empty")
    } else {
        format!("last lines of {shown}:\n    {}", lines.join("\n    "))
    }
}
