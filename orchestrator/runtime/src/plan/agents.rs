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
    Command {
        /// The user agent's name, as outputs show it (`mine`, `my_policy.py`).
        name: String,
        /// The command line, before substitution.
        cmd: String,
    },
}

impl AgentLauncher {
    /// A user command named `name`.
    pub fn command(name: impl Into<String>, cmd: impl Into<String>) -> AgentLauncher {
        AgentLauncher::Command {
            name: name.into(),
            cmd: cmd.into(),
        }
    }

    /// The command as the user reads it in messages.
    pub fn describe(&self) -> String {
        match self {
            AgentLauncher::Builtin => "`swarm agent` (built-in)".to_string(),
            AgentLauncher::Exe(p) => format!("`{} agent`", p.display()),
            AgentLauncher::Command { cmd, .. } => format!("`sh -c {cmd}`"),
        }
    }

    /// A user command's name (None for the built-in agent and `--agent-exe`).
    pub fn name(&self) -> Option<&str> {
        match self {
            AgentLauncher::Command { name, .. } => Some(name),
            _ => None,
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
    /// The lean `swarm-agent` that launches and runs the agents instead of this executable
    /// (None: this executable; the run sets it, `crate::lean`).
    pub lean_exe: Option<PathBuf>,
}

impl AgentPlan {
    /// Drone `d`'s launcher.
    pub fn launcher(&self, d: u32) -> &AgentLauncher {
        self.launchers.get(&d).unwrap_or(&AgentLauncher::Builtin)
    }

    /// True when every one of the `drones` runs a user command: the policy name and its
    /// `[policy.params]` are then only the user agents' business (passed on in the map).
    pub fn all_commands(&self, drones: usize) -> bool {
        (0..drones as u32).all(|d| matches!(self.launcher(d), AgentLauncher::Command { .. }))
    }

    /// True when some drone runs a user command (it cannot fly in-process).
    pub fn has_commands(&self) -> bool {
        self.launchers
            .values()
            .any(|l| matches!(l, AgentLauncher::Command { .. }))
    }

    /// The user agents of a run of `drones` drones, by first drone: each name once with its
    /// command and drones. A remote drone's link is no user agent (its drone flies the
    /// built-in agent on the other host).
    pub fn user_agents(&self, drones: usize) -> Vec<UserAgent> {
        let mut out: Vec<UserAgent> = Vec::new();
        for d in 0..drones as u32 {
            if self.unconfined.contains(&d) {
                continue;
            }
            if let AgentLauncher::Command { name, cmd } = self.launcher(d) {
                match out.iter_mut().find(|u| &u.name == name) {
                    Some(u) => u.drones.push(d),
                    None => out.push(UserAgent {
                        name: name.clone(),
                        cmd: cmd.clone(),
                        drones: vec![d],
                    }),
                }
            }
        }
        out
    }

    /// What flies the swarm, as every output names it ([`super::names::policy_label`]):
    /// `builtin` (the scenario's policy) when no drone runs a user agent, the user agent's
    /// name when it flies every drone, else each part with its drones,
    /// `mine (0-7) + orca-alpha (8-15)`.
    pub fn policy_label(&self, builtin: &str, drones: usize) -> String {
        let who: Vec<&str> = (0..drones as u32)
            .map(|d| match self.launcher(d) {
                AgentLauncher::Command { name, .. } if !self.unconfined.contains(&d) => {
                    name.as_str()
                }
                _ => builtin,
            })
            .collect();
        super::names::policy_label(&who)
    }
}

/// One user agent of a run: its name, command and drones (ascending).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct UserAgent {
    /// Its name.
    pub name: String,
    /// Its command, before substitution.
    pub cmd: String,
    /// The drones it flies.
    pub drones: Vec<u32>,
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
            .insert(2, AgentLauncher::command("x", "./x.sh"));
        assert_eq!(plan.launcher(0), &AgentLauncher::Builtin);
        assert!(plan.has_commands());
        assert_eq!(plan.launcher(2).describe(), "`sh -c ./x.sh`");
    }

    #[test]
    fn the_label_names_every_part_of_a_mixed_swarm() {
        let mut plan = AgentPlan::default();
        assert_eq!(plan.policy_label("orca-alpha", 4), "orca-alpha");
        for d in 0..4 {
            plan.launchers
                .insert(d, AgentLauncher::command("mine", "./m"));
        }
        assert_eq!(plan.policy_label("orca-alpha", 4), "mine");
        plan.launchers.remove(&1);
        plan.launchers.remove(&2);
        assert_eq!(
            plan.policy_label("orca-alpha", 4),
            "mine (0,3) + orca-alpha (1-2)"
        );
        let users = plan.user_agents(4);
        assert_eq!(users.len(), 1);
        assert_eq!(
            (users[0].name.as_str(), &users[0].drones[..]),
            ("mine", &[0, 3][..])
        );
        plan.unconfined.insert(3);
        assert_eq!(
            plan.policy_label("orca-alpha", 4),
            "mine (0) + orca-alpha (1-3)"
        );
    }
}
