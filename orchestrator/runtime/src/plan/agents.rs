//! Who runs each drone's brain: the built-in `swarm agent`, or a user's command
//! (`--agent-cmd [RANGE=]CMD`, the scenario's `[[agents]]`): the launchers as data, and the
//! one place a user command's placeholders are filled in. Spawning them is
//! [`crate::agents`]'s. See docs/scenario-format.md ("Running your own agent process").
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// How one drone's agent process is started.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum AgentLauncher {
    /// `swarm agent --run R --id I` (this executable).
    Builtin,
    /// `PATH agent --run R --id I` (the hidden test-only `--agent-exe DRONE=PATH`).
    Exe(PathBuf),
    /// `/bin/sh -c CMD` with `{run}`, `{id}`, `{swarm}` substituted, `SWARM_RUN`,
    /// `SWARM_DRONE`, `SWARM_EXE`, `SWARM_SERVICE_PREFIX` in its environment, in its own
    /// process group.
    Command(String),
}

impl AgentLauncher {
    /// The command as the user reads it in messages.
    pub fn describe(&self) -> String {
        match self {
            AgentLauncher::Builtin => "`swarm agent` (built-in)".to_string(),
            AgentLauncher::Exe(p) => format!("`{} agent`", p.display()),
            AgentLauncher::Command(c) => format!("`sh -c {c}`"),
        }
    }
}

/// Every drone's launcher: absent = built-in.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct AgentPlan {
    /// Drones that do not run the built-in agent.
    pub launchers: BTreeMap<u32, AgentLauncher>,
    /// The sandbox every agent starts in (None: `--isolation off`, or not decided yet;
    /// the run sets it after its probe).
    pub sandbox: Option<crate::sandbox::AgentSandbox>,
    /// Drones whose local process is this project's own trusted code, never sandboxed: a
    /// remote drone's link, which needs the network (its agent runs on the other host,
    /// under `swarm agents`, outside this sandbox; docs/remote.md).
    pub unconfined: std::collections::BTreeSet<u32>,
}

impl AgentPlan {
    /// Drone `d`'s launcher.
    pub fn launcher(&self, d: u32) -> &AgentLauncher {
        self.launchers.get(&d).unwrap_or(&AgentLauncher::Builtin)
    }

    /// True when every one of the `drones` runs a user command: the policy name and its
    /// `[policy.params]` are then only the user agents' business (passed on in the map).
    pub fn all_commands(&self, drones: usize) -> bool {
        (0..drones as u32).all(|d| matches!(self.launcher(d), AgentLauncher::Command(_)))
    }

    /// True when some drone runs a user command (it cannot fly in-process).
    pub fn has_commands(&self) -> bool {
        self.launchers
            .values()
            .any(|l| matches!(l, AgentLauncher::Command(_)))
    }
}

/// `text` quoted for `sh` (single quotes; a quote inside becomes `'\''`).
fn sh_quote(text: &str) -> String {
    format!("'{}'", text.replace('\'', r"'\''"))
}

/// `cmd` with `{run}`, `{id}` and `{swarm}` (the `swarm` executable, shell-quoted) replaced.
pub fn substitute(cmd: &str, run_id: &str, drone: u32, swarm_exe: &Path) -> String {
    cmd.replace("{run}", run_id)
        .replace("{id}", &drone.to_string())
        .replace("{swarm}", &sh_quote(&swarm_exe.to_string_lossy()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn placeholders_are_substituted_and_the_exe_quoted() {
        let line = substitute(
            "exec {swarm} agent --run {run} --id {id} # ${HOME}",
            "R1",
            3,
            Path::new("/a b/it's/swarm"),
        );
        assert_eq!(
            line,
            r"exec '/a b/it'\''s/swarm' agent --run R1 --id 3 # ${HOME}"
        );
    }

    #[test]
    fn an_absent_drone_is_built_in() {
        let mut plan = AgentPlan::default();
        plan.launchers
            .insert(2, AgentLauncher::Command("./x.sh".into()));
        assert_eq!(plan.launcher(0), &AgentLauncher::Builtin);
        assert!(plan.has_commands());
        assert_eq!(plan.launcher(2).describe(), "`sh -c ./x.sh`");
    }
}
