//! Silent Swarm's `swarm` CLI: parses the command line and dispatches to the runtime
//! (swarm-runtime: run, and the world and agent processes it spawns) and the lab tools
//! (swarm-lab: sweep, bench, report, replay).

pub mod cli;
pub mod commands;

/// The whole `swarm` command: parse, set up logging, dispatch, map the outcome to an exit
/// code (0 ok, 2 bad input, 3 run failure). Shared by every binary that embeds the CLI.
pub fn entry() -> std::process::ExitCode {
    use clap::Parser;
    let cli = cli::Cli::parse();
    let child_role = matches!(cli.command, cli::Cmd::World { .. } | cli::Cmd::Agent { .. });
    let default_level = if child_role { "info" } else { "warn" };
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env()
                .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new(default_level)),
        )
        .with_writer(std::io::stderr)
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
    match commands::dispatch(cli) {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            // A closed or full stderr (a world whose log cannot be written) must not turn
            // the error into a panic: the exit code still says what happened.
            use std::io::Write;
            let _ = writeln!(std::io::stderr(), "swarm: error: {e}");
            std::process::ExitCode::from(e.exit_code())
        }
    }
}
