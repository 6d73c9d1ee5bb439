//! `swarm-agent`, the lean agent executable (docs/performance.md, "Lean agents"): the
//! sandbox launcher and the built-in agent, without the CLI, the lab tools or the recorder.
//! `swarm run` spawns it for every drone when it lies beside the `swarm` executable and
//! carries the same build id (`swarm_runtime::lean`); otherwise `swarm` itself.
//!
//! Its command line is `swarm`'s for those roles, parsed by hand (clap's parser is most of
//! what a lean binary would otherwise touch at start):
//! - `swarm-agent sandbox [--probe] --spec JSON [-- CMD...]`
//! - `swarm-agent agent --run RUN --id DRONE`
//! - `swarm-agent --build-id`, `swarm-agent --version`
use std::ffi::{OsStr, OsString};

use swarm_agent::PolicyRegistry;

/// The build id stamped by build.rs: equal in `swarm` and `swarm-agent` of one build.
pub const BUILD_ID: &str = env!("SWARM_BUILD_ID");

/// A role of the lean executable.
#[derive(Debug, PartialEq, Eq)]
enum LeanCmd {
    Sandbox {
        spec: String,
        probe: bool,
        command: Vec<OsString>,
    },
    Agent(AgentRole),
    BuildId,
    Version,
}

/// `agent --run RUN --id DRONE`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct AgentRole {
    pub run_id: String,
    pub drone: u32,
}

const USAGE: &str = "usage: swarm-agent sandbox [--probe] --spec JSON [-- CMD...] | swarm-agent agent --run RUN --id DRONE | swarm-agent --build-id | --version (spawned by `swarm run`; docs/isolation.md)";

/// Parses `args` (without argv[0]).
fn parse(args: &[OsString]) -> Result<LeanCmd, String> {
    let first = args.first().and_then(|a| a.to_str());
    match first {
        Some("--build-id") if args.len() == 1 => Ok(LeanCmd::BuildId),
        Some("--version" | "-V") if args.len() == 1 => Ok(LeanCmd::Version),
        Some("agent") => AgentRole::parse(&args[1..]).map(LeanCmd::Agent),
        Some("sandbox") => parse_sandbox(&args[1..]),
        _ => Err(USAGE.to_string()),
    }
}

fn parse_sandbox(args: &[OsString]) -> Result<LeanCmd, String> {
    let mut spec = None;
    let mut probe = false;
    let mut i = 0;
    while i < args.len() {
        match args[i].to_str() {
            Some("--probe") => probe = true,
            Some("--spec") => {
                let v = args.get(i + 1).ok_or("sandbox: --spec needs a value")?;
                spec = Some(
                    v.to_str()
                        .ok_or("sandbox: --spec is not UTF-8")?
                        .to_string(),
                );
                i += 1;
            }
            Some("--") => {
                return Ok(LeanCmd::Sandbox {
                    spec: spec.ok_or("sandbox: --spec is missing")?,
                    probe,
                    command: args[i + 1..].to_vec(),
                })
            }
            _ => return Err(format!("sandbox: unexpected {:?}; {USAGE}", args[i])),
        }
        i += 1;
    }
    Ok(LeanCmd::Sandbox {
        spec: spec.ok_or("sandbox: --spec is missing")?,
        probe,
        command: Vec::new(),
    })
}

impl AgentRole {
    /// Parses `--run RUN --id DRONE` (either order).
    pub fn parse(args: &[OsString]) -> Result<AgentRole, String> {
        let (mut run_id, mut drone) = (None, None);
        let mut it = args.iter();
        while let Some(flag) = it.next() {
            let mut value = || {
                it.next()
                    .and_then(|v| v.to_str())
                    .map(str::to_string)
                    .ok_or_else(|| format!("agent: {flag:?} needs a value"))
            };
            match flag.to_str() {
                Some("--run") => run_id = Some(value()?),
                Some("--id") => {
                    let v = value()?;
                    drone = Some(
                        v.parse::<u32>()
                            .map_err(|e| format!("agent: --id {v:?}: {e}"))?,
                    );
                }
                _ => return Err(format!("agent: unexpected {flag:?}; {USAGE}")),
            }
        }
        match (run_id, drone) {
            (Some(run_id), Some(drone)) => Ok(AgentRole { run_id, drone }),
            _ => Err(format!("agent: --run and --id are required; {USAGE}")),
        }
    }

    /// The role in `command` (argv) when its program is this executable and its first
    /// argument `agent`: the agent the launcher runs in place, without a second exec.
    pub fn of_own_command(command: &[OsString]) -> Option<AgentRole> {
        let exe = std::env::current_exe().ok()?;
        let (program, rest) = command.split_first()?;
        if std::path::Path::new(program) != exe
            || rest.first().map(OsString::as_os_str) != Some(OsStr::new("agent"))
        {
            return None;
        }
        AgentRole::parse(&rest[1..]).ok()
    }

    /// Runs the built-in agent of `registry` (exit 0, 2 without a token, 3 on failure).
    pub fn run(&self, registry: &PolicyRegistry) -> i32 {
        let token = match swarm_world::session::take_token("agent") {
            Ok(t) => t,
            Err(e) => return report(&e, 2),
        };
        let args = swarm_agent::node::AgentArgs::new(self.run_id.clone(), self.drone, token);
        match swarm_agent::node::run(&args, registry) {
            Ok(()) => 0,
            Err(e) => report(&e, 3),
        }
    }
}

fn report(e: &dyn std::fmt::Display, code: i32) -> i32 {
    use std::io::Write;
    let _ = writeln!(std::io::stderr(), "swarm-agent: error: {e}");
    code
}

/// The lean executable's `main`: the built-in policies only.
pub fn entry() -> std::process::ExitCode {
    let args: Vec<OsString> = std::env::args_os().skip(1).collect();
    let cmd = match parse(&args) {
        Ok(c) => c,
        Err(e) => {
            eprintln!("swarm-agent: {e}");
            return std::process::ExitCode::from(2);
        }
    };
    let registry = PolicyRegistry::builtin();
    let code = match cmd {
        LeanCmd::BuildId => {
            println!("{BUILD_ID}");
            0
        }
        LeanCmd::Version => {
            println!("swarm-agent {} ({BUILD_ID})", env!("CARGO_PKG_VERSION"));
            0
        }
        LeanCmd::Agent(role) => {
            crate::start_logging(true);
            role.run(&registry)
        }
        LeanCmd::Sandbox {
            spec,
            probe,
            command,
        } => {
            let builtin = AgentRole::of_own_command(&command);
            crate::sandbox_role(
                &spec,
                probe,
                &command,
                builtin.map(|role| {
                    move || {
                        crate::start_logging(true);
                        role.run(&registry)
                    }
                }),
            )
        }
    };
    std::process::ExitCode::from(code as u8)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn os(args: &[&str]) -> Vec<OsString> {
        args.iter().map(OsString::from).collect()
    }

    #[test]
    fn the_roles_parse_as_swarm_spells_them() {
        assert_eq!(
            parse(&os(&["agent", "--run", "r1", "--id", "7"])),
            Ok(LeanCmd::Agent(AgentRole {
                run_id: "r1".into(),
                drone: 7
            }))
        );
        assert_eq!(
            parse(&os(&["sandbox", "--probe", "--spec", "{}"])),
            Ok(LeanCmd::Sandbox {
                spec: "{}".into(),
                probe: true,
                command: vec![]
            })
        );
        assert_eq!(
            parse(&os(&[
                "sandbox", "--spec", "{}", "--", "/bin/sh", "-c", "x --spec"
            ])),
            Ok(LeanCmd::Sandbox {
                spec: "{}".into(),
                probe: false,
                command: os(&["/bin/sh", "-c", "x --spec"])
            })
        );
        assert_eq!(parse(&os(&["--build-id"])), Ok(LeanCmd::BuildId));
    }

    #[test]
    fn bad_command_lines_are_refused_with_the_usage() {
        for bad in [
            vec![],
            vec!["run"],
            vec!["agent", "--run", "r1"],
            vec!["agent", "--run", "r1", "--id", "x"],
            vec!["agent", "--id"],
            vec!["sandbox", "--", "sh"],
            vec!["sandbox", "--spec"],
        ] {
            assert!(parse(&os(&bad)).is_err(), "{bad:?} accepted");
        }
    }
}
