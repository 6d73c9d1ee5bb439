//! Silent Swarm's `swarm` CLI: parses the command line and dispatches to the runtime
//! (swarm-runtime: run, and the world and agent processes it spawns) and the lab tools
//! (swarm-lab: sweep, bench, report, replay).

pub mod cli;
pub mod commands;
pub mod error;
pub mod lean;
#[cfg(feature = "zenoh")]
mod link;
#[cfg(feature = "zenoh")]
mod remote;

pub use swarm_agent::{Policy, PolicyError, PolicyRegistry};
pub use swarm_runtime::provenance::UserCrate;

/// This crate's [`UserCrate`] (its `CARGO_PKG_NAME`, `CARGO_PKG_VERSION` and
/// `CARGO_MANIFEST_DIR`), expanded in the crate that calls it: `swarm_cli::main_for(registry,
/// swarm_cli::user_crate!())` in a user's `main`, so that provenance records that crate and
/// its git state (docs/agents.md).
#[macro_export]
macro_rules! user_crate {
    () => {
        $crate::UserCrate {
            name: env!("CARGO_PKG_NAME"),
            version: env!("CARGO_PKG_VERSION"),
            manifest_dir: env!("CARGO_MANIFEST_DIR"),
        }
    };
}

/// The code version stamped by build.rs (git commit and dirty flag at build time).
pub fn code_version() -> swarm_runtime::provenance::CodeVersion {
    swarm_runtime::provenance::CodeVersion {
        version: env!("CARGO_PKG_VERSION").to_string(),
        commit: env!("SWARM_GIT_COMMIT").to_string(),
        dirty: match env!("SWARM_GIT_DIRTY") {
            "true" => Some(true),
            "false" => Some(false),
            _ => None,
        },
    }
}

/// The whole `swarm` command with the built-in policies: [`main_with`] of
/// [`PolicyRegistry::builtin`], called `swarm` whatever its file is named (the test
/// packages build it under other names).
pub fn entry() -> std::process::ExitCode {
    swarm_runtime::provenance::install_program("swarm");
    main_with(PolicyRegistry::builtin())
}

/// The hidden `sandbox` role (docs/isolation.md) of `swarm` and of the lean `swarm-agent`.
/// `builtin`, when the command is the executable's own `agent` role, runs in the confined
/// process itself, without a second exec; any other command is exec'd there.
fn sandbox_role<F: FnOnce() -> i32>(
    spec: &str,
    probe: bool,
    command: &[std::ffi::OsString],
    builtin: Option<F>,
) -> i32 {
    swarm_world::session::die_with_parent();
    let spec: swarm_sandbox::SandboxSpec = match serde_json::from_str(spec) {
        Ok(s) => s,
        Err(e) => {
            eprintln!("{} sandbox: bad --spec: {e}", program());
            return 2;
        }
    };
    if probe {
        return swarm_sandbox::launch::probe(&spec);
    }
    match builtin {
        Some(agent) => swarm_sandbox::launch::run_in_place(&spec, agent),
        None => swarm_sandbox::launch::run(&spec, command),
    }
}

/// Logging to stderr (the process's log): tracing at info for the world and agents (warn
/// for the rest), and iceoryx2's own messages. Colour codes only on a terminal: the world's
/// and agents' stderr is a file in the run folder.
fn start_logging(child_role: bool) {
    use std::io::IsTerminal;
    use tracing_subscriber::filter::{LevelFilter, Targets};
    use tracing_subscriber::layer::SubscriberExt;
    use tracing_subscriber::util::SubscriberInitExt;
    let default_level = if child_role {
        LevelFilter::INFO
    } else {
        LevelFilter::WARN
    };
    // `RUST_LOG=debug` or `RUST_LOG=swarm_world=debug,warn`; one that does not parse is
    // ignored for the default.
    let filter = std::env::var("RUST_LOG")
        .ok()
        .and_then(|v| v.parse::<Targets>().ok())
        .unwrap_or_else(|| Targets::new().with_default(default_level));
    tracing_subscriber::registry()
        .with(
            tracing_subscriber::fmt::layer()
                .with_ansi(std::io::stderr().is_terminal())
                .with_writer(std::io::stderr),
        )
        .with(filter)
        .init();
    // iceoryx2 logs to stderr on its own, in several lines per expected failure (a service
    // that exists, a spawn that failed); our errors say what failed. The orchestrator shows
    // only its fatal messages on the terminal; the world and agents write theirs to their
    // logs. IOX2_LOG_LEVEL overrides both.
    let iox_level = if child_role {
        iceoryx2::prelude::LogLevel::Warn
    } else {
        iceoryx2::prelude::LogLevel::Fatal
    };
    iceoryx2::prelude::set_log_level_from_env_or(iox_level);
}

/// The binary's name, as messages give it ([`swarm_runtime::provenance::program`]).
fn program() -> &'static str {
    swarm_runtime::provenance::program()
}

/// `command` under this binary's name; a binary other than `swarm` gives the Silent Swarm
/// version it is built on as its version, since its own is not known here.
fn named(command: clap::Command) -> clap::Command {
    static VERSION: std::sync::OnceLock<String> = std::sync::OnceLock::new();
    let name = program();
    if name == "swarm" {
        return command;
    }
    let version = VERSION.get_or_init(|| format!("(Silent Swarm {})", code_version().version));
    command.name(name).bin_name(name).version(version.as_str())
}

/// A command's outcome as the process's exit code (0 ok, 2 bad input, 3 run failure).
fn exit_code(result: Result<(), commands::CommandError>) -> i32 {
    match result {
        Ok(()) => 0,
        Err(e) => {
            // A closed or full stderr (a world whose log cannot be written) must not turn
            // the error into a panic: the exit code still says what happened.
            use std::io::Write;
            let _ = writeln!(std::io::stderr(), "{}: error: {e}", program());
            i32::from(e.exit_code())
        }
    }
}

/// [`main_with`] for a user's binary that names its crate (`swarm_cli::user_crate!()`): every
/// run's provenance records the binary's hash and the crate's name, version, git commit and
/// dirty flag, and its agents announce the crate in their logs.
pub fn main_for(registry: PolicyRegistry, user: UserCrate) -> std::process::ExitCode {
    swarm_runtime::provenance::user_code::install_user_crate(user);
    main_with(registry)
}

/// The whole `swarm` command flying the policies of `registry`: parse, set up logging,
/// dispatch, map the outcome to an exit code (0 ok, 2 bad input, 3 run failure). Shared by
/// every binary that embeds the CLI; a user's binary passes the built-in registry plus its
/// own policies. Every role gets `registry`: `run` (both modes), `validate`, `sweep`,
/// `bench`, and the `agent` processes, which re-execute this same binary. The binary is
/// named after its own file in its usage, `--version` and messages.
pub fn main_with(registry: PolicyRegistry) -> std::process::ExitCode {
    use clap::{CommandFactory, FromArgMatches};
    swarm_runtime::provenance::install_code(code_version());
    // The lean `swarm-agent` flies the built-in policies only: a binary with its own
    // policies spawns itself (`swarm_runtime::lean`).
    if registry.is_builtin() {
        swarm_runtime::lean::install_build_id(lean::BUILD_ID);
    }
    swarm_runtime::provenance::install_program(&swarm_runtime::provenance::program_of(
        std::env::args_os().next().as_deref(),
    ));
    // `--policy`'s help lists this binary's names, not the built-in ones.
    let policy_help = format!("Policy: {}", registry.names().join(", "));
    let matches = named(cli::Cli::command())
        .mut_subcommand("run", |run| run.mut_arg("policy", |a| a.help(policy_help)))
        .get_matches();
    let cli = cli::Cli::from_arg_matches(&matches).unwrap_or_else(|e| e.exit());
    if let cli::Cmd::Sandbox {
        spec,
        probe,
        command,
    } = &cli.command
    {
        // Before anything else runs in this process: the launcher must stay single-threaded
        // and hold no descriptor but stdio.
        let builtin = lean::AgentRole::of_own_command(command).map(|role| {
            move || {
                start_logging(true);
                let agent = cli::Cli {
                    command: cli::Cmd::Agent {
                        run: role.run_id,
                        id: role.drone,
                    },
                };
                exit_code(commands::dispatch(agent, &std::sync::Arc::new(registry)))
            }
        });
        return std::process::ExitCode::from(sandbox_role(spec, *probe, command, builtin) as u8);
    }
    start_logging(cli.command.is_child_role());
    let code = exit_code(commands::dispatch(cli, &std::sync::Arc::new(registry)));
    std::process::ExitCode::from(code as u8)
}
