//! Silent Swarm's orchestrator: the `swarm` CLI that spawns the world and one agent process
//! per drone, supervises them, profiles each tick, records the run and reports it.

pub mod bench;
pub mod cleanup;
pub mod cli;
pub mod commands;
pub mod faults;
pub mod gate;
pub mod inprocess;
pub mod metrics;
pub mod monitor_metrics;
pub mod progress;
pub mod record;
pub mod replay;
pub mod report;
pub mod run;
pub mod rundir;
pub mod sink;
pub mod spawn;
pub mod summary;
pub mod supervise;
pub mod sweep;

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
    match commands::dispatch(cli) {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("swarm: error: {e}");
            std::process::ExitCode::from(e.exit_code())
        }
    }
}
