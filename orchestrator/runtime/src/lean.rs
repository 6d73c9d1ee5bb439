//! Which executable runs a run's agents: the lean `swarm-agent` (the sandbox launcher and
//! the built-in agent, nothing of the CLI or the lab; docs/performance.md, "Lean agents")
//! when it lies beside the running executable and is of the same build, else the running
//! executable itself, whose `sandbox` and `agent` roles do the same.
//!
//! "The same build" is the build id both binaries carry (a hash of every source they link,
//! stamped by the CLI's build.rs): `cargo run` rebuilds `swarm` alone, and a stale
//! `swarm-agent` beside it would fly yesterday's agent.
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::OnceLock;
use std::time::Duration;

/// `0` keeps every agent in the running executable (for comparisons; docs/performance.md).
pub const LEAN_AGENT_ENV: &str = "SWARM_LEAN_AGENT";

static BUILD_ID: OnceLock<String> = OnceLock::new();

/// Installs the running executable's build id. Only an executable whose policies are the
/// built-in ones does: a binary with its own policies must run its agents itself.
pub fn install_build_id(id: &str) {
    let _ = BUILD_ID.set(id.to_string());
}

/// The lean agent's file beside `exe`: `<exe's name>-agent` (`swarm` → `swarm-agent`).
pub fn sibling(exe: &Path) -> Option<PathBuf> {
    let name = exe.file_name()?.to_str()?;
    Some(exe.with_file_name(format!("{name}-agent")))
}

/// The executable that runs the agents of a run started by `exe`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct AgentExecutable {
    pub path: PathBuf,
    /// True for the lean `swarm-agent`.
    pub lean: bool,
    /// Why it is not the lean one (empty when it is).
    pub why_not_lean: String,
}

/// The agents' executable for runs of `exe` (looked up once per process: `--build-id`
/// costs a process start).
pub fn agent_executable(exe: &Path) -> AgentExecutable {
    static FOUND: OnceLock<AgentExecutable> = OnceLock::new();
    FOUND
        .get_or_init(|| find(exe, BUILD_ID.get().map(String::as_str)))
        .clone()
}

fn find(exe: &Path, own_id: Option<&str>) -> AgentExecutable {
    let whole = |why: String| AgentExecutable {
        path: exe.to_path_buf(),
        lean: false,
        why_not_lean: why,
    };
    if std::env::var(LEAN_AGENT_ENV).is_ok_and(|v| v == "0") {
        return whole(format!("{LEAN_AGENT_ENV}=0"));
    }
    let Some(own_id) = own_id else {
        return whole("this executable has policies of its own".into());
    };
    let Some(lean) = sibling(exe) else {
        return whole("no file name".into());
    };
    let lean = std::fs::canonicalize(&lean).unwrap_or(lean);
    if !lean.is_file() {
        return whole(format!(
            "no {} beside it (`cargo build` builds it; `cargo run` does not)",
            lean.display()
        ));
    }
    match build_id_of(&lean) {
        Ok(id) if id == own_id => AgentExecutable {
            path: lean,
            lean: true,
            why_not_lean: String::new(),
        },
        Ok(id) => whole(format!(
            "{} is of another build ({id}, this one is {own_id}): rebuild it with `cargo build`",
            lean.display()
        )),
        Err(e) => whole(format!("{} --build-id: {e}", lean.display())),
    }
}

/// What `exe --build-id` prints, within 5 s.
fn build_id_of(exe: &Path) -> Result<String, String> {
    let out =
        crate::spawn::output_within(Command::new(exe).arg("--build-id"), Duration::from_secs(5))?;
    if !out.status.success() {
        return Err(out.status.to_string());
    }
    Ok(String::from_utf8_lossy(&out.stdout).trim().to_string())
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::os::unix::fs::PermissionsExt;

    fn script(dir: &Path, name: &str, body: &str) -> PathBuf {
        let p = dir.join(name);
        std::fs::write(&p, format!("#!/bin/sh\n{body}\n")).unwrap();
        std::fs::set_permissions(&p, std::fs::Permissions::from_mode(0o755)).unwrap();
        p
    }

    #[test]
    fn the_lean_agent_is_used_only_when_it_is_of_the_same_build() {
        let dir = tempfile::tempdir().unwrap();
        let exe = script(dir.path(), "swarm", "exit 0");
        let none = find(&exe, Some("abc"));
        assert!(!none.lean && none.path == exe, "{none:?}");
        assert!(none.why_not_lean.contains("swarm-agent"), "{none:?}");

        script(dir.path(), "swarm-agent", "echo abc");
        let same = find(&exe, Some("abc"));
        assert!(same.lean, "{same:?}");
        assert_eq!(same.path.file_name().unwrap(), "swarm-agent");

        let stale = find(&exe, Some("def"));
        assert!(!stale.lean && stale.path == exe, "{stale:?}");
        assert!(stale.why_not_lean.contains("another build"), "{stale:?}");

        let own_policies = find(&exe, None);
        assert!(!own_policies.lean, "{own_policies:?}");
    }

    #[test]
    fn a_failing_lean_agent_is_not_used() {
        let dir = tempfile::tempdir().unwrap();
        let exe = script(dir.path(), "my-swarm", "exit 0");
        script(dir.path(), "my-swarm-agent", "echo abc; exit 3");
        let found = find(&exe, Some("abc"));
        assert!(!found.lean, "{found:?}");
        assert!(found.why_not_lean.contains("--build-id"), "{found:?}");
    }
}
