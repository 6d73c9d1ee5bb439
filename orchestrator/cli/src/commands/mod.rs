//! The subcommands, each a thin layer over the library.
use std::sync::Arc;

use swarm_agent::PolicyRegistry;
use swarm_world::scenario::{self, Overrides};

use crate::cli::{Cli, Cmd};
pub use crate::error::CommandError;

mod bench;
mod run;
mod sweep;

pub use run::{check_policy, load_scenario};

/// Prints `text` and a newline on stdout. A closed stdout (`swarm … | head`, `| true`) is a
/// normal end, not a panic and not a failure; any other write error is one.
pub(crate) fn print_out(text: impl std::fmt::Display) -> Result<(), CommandError> {
    use std::io::Write;
    let mut o = std::io::stdout().lock();
    match writeln!(o, "{text}").and_then(|()| o.flush()) {
        Err(e) if e.kind() != std::io::ErrorKind::BrokenPipe => {
            Err(anyhow::anyhow!("cannot write to stdout: {e}").into())
        }
        _ => Ok(()),
    }
}

/// Runs one subcommand with the policies of `registry` (every role: run, the agent
/// process, validate, sweep, bench).
pub fn dispatch(cli: Cli, registry: &Arc<PolicyRegistry>) -> Result<(), CommandError> {
    match cli.command {
        Cmd::Run(args) => run::run_command(&args, registry),
        Cmd::Sweep(cli) => sweep::sweep_command(&cli, registry),
        Cmd::Validate { file, agents } => {
            let text = std::fs::read_to_string(&file).unwrap_or_default();
            if swarm_lab::sweep::is_sweep(&text) {
                return validate_sweep(&file, agents, registry);
            }
            let s = scenario::load(
                &file,
                &Overrides {
                    agents,
                    ..Overrides::default()
                },
            )?;
            check_policy(&s, &file.display().to_string(), false, registry)?;
            for w in scenario::conditions::condition_warnings(&s, &[]) {
                eprintln!("{}: warning: {w}", file.display());
            }
            print_out(format_args!(
                "{}: ok — {} drones, {} obstacles, policy {}, dt {} s, max {} ticks",
                file.display(),
                s.drones(),
                s.obstacles.len(),
                s.policy.name,
                s.dt_s,
                s.max_ticks
            ))
        }
        Cmd::Bench(args) => bench::bench_command(args, registry),
        Cmd::Clean => {
            let removed =
                swarm_runtime::cleanup::remove_stale_runs().map_err(anyhow::Error::from)?;
            print_out(format_args!(
                "removed the files of {} dead run(s)",
                removed.len()
            ))
        }
        Cmd::Protocol { layout: _ } => {
            let layout = swarm_world::protocol::layout::protocol_layout();
            let text = serde_json::to_string_pretty(&layout).map_err(anyhow::Error::from)?;
            print_out(text)
        }
        Cmd::Report { run_dir } => {
            let path = swarm_lab::report::write_report(&run_dir).map_err(anyhow::Error::from)?;
            print_out(path.display())
        }
        Cmd::Replay { run_dir } => {
            let outcome = swarm_lab::replay::replay(&run_dir).map_err(anyhow::Error::from)?;
            print_out(outcome.summary())?;
            if outcome.matches {
                Ok(())
            } else {
                Err(CommandError::Mismatch(format!(
                    "{}: the recording does not reproduce metrics.json",
                    run_dir.display()
                )))
            }
        }
        Cmd::World => {
            let token = take_token("world")?;
            let line = swarm_world::session::take_line("world")
                .map_err(|e| CommandError::BadArgs(e.to_string()))?;
            let args = swarm_world::node::WorldArgs::from_line(&line, token)?;
            Ok(swarm_world::node::run(&args)?)
        }
        #[cfg(feature = "zenoh")]
        Cmd::Link {
            run,
            drones,
            listen,
            connect,
            poll_us,
        } => crate::remote::link(run, &drones, listen, connect, poll_us),
        #[cfg(feature = "zenoh")]
        Cmd::Agents {
            run,
            range,
            link,
            tokens,
            log_dir,
            poll_us,
        } => crate::remote::agents(run, &range, link, tokens, log_dir, poll_us),
        // Handled in `main_with` before logging starts.
        Cmd::Sandbox { .. } => Ok(()),
        Cmd::Agent { run, id } => Ok(swarm_agent::node::run(
            &swarm_agent::node::AgentArgs::new(run, id, take_agent_token()?),
            registry,
        )?),
    }
}

/// `swarm validate SWEEP.toml`: every case of the sweep built as `swarm sweep` would.
fn validate_sweep(
    file: &std::path::Path,
    agents: Option<usize>,
    registry: &Arc<PolicyRegistry>,
) -> Result<(), CommandError> {
    if agents.is_some() {
        return Err(CommandError::BadArgs(format!(
            "{}: --agents is for a scenario file; a sweep file sets its drone counts with `agents` (docs/sweep-format.md)",
            file.display()
        )));
    }
    let c = swarm_lab::sweep::check_file(file, registry).map_err(sweep::sweep_error)?;
    let processes = if c.needs_processes {
        "; user agents: fly it with --processes"
    } else {
        ""
    };
    let families = if c.families == 1 {
        "family"
    } else {
        "families"
    };
    print_out(format_args!(
        "{}: ok — sweep {}, {} cases ({} {families}, policies {}){processes}",
        file.display(),
        c.name,
        c.cases,
        c.families,
        c.policies.join(", "),
    ))
}

/// The agent's session token; then its SDK announcement goes to its log
/// (`swarm_runtime::provenance::user_code`), before anything else it writes.
fn take_agent_token() -> Result<swarm_world::session::Token, CommandError> {
    use std::io::Write;
    let token = take_token("agent")?;
    let line = swarm_runtime::provenance::user_code::sdk_announcement();
    // A closed stderr is no reason to fail: the log is for the record only.
    let _ = writeln!(std::io::stderr(), "{line}");
    Ok(token)
}

/// The session token a world or agent process reads from its stdin (exit 2 without one).
fn take_token(role: &'static str) -> Result<swarm_world::session::Token, CommandError> {
    swarm_world::session::take_token(role).map_err(|e| CommandError::BadArgs(e.to_string()))
}

#[cfg(test)]
mod tests {
    #[test]
    fn a_bad_bench_policy_is_bad_input_exit_2() {
        use clap::Parser;
        for policies in ["orca-alpha:5", "nope"] {
            let cli = crate::cli::Cli::try_parse_from(["swarm", "bench", "--policies", policies])
                .expect("clap accepts any text");
            let registry = std::sync::Arc::new(super::PolicyRegistry::builtin());
            let e = super::dispatch(cli, &registry).expect_err(policies);
            assert_eq!(e.exit_code(), 2, "{policies}: {e}");
        }
    }

    /// What `swarm validate FILE` does in the built-in binary (`entry`): a policy only a
    /// user's binary registers is bad input, and the error lists the built-in names.
    #[test]
    fn the_built_in_validate_refuses_a_user_policy_listing_its_own() {
        let dir = tempfile::tempdir().expect("tempdir");
        let file = dir.path().join("pf.toml");
        let text = swarm_world::scenario::DEFAULT_TOML
            .replace("name = \"orca-alpha\"", "name = \"potential-field\"");
        assert!(text.contains("potential-field"));
        std::fs::write(&file, text).expect("write");
        let cli = crate::cli::Cli {
            command: crate::cli::Cmd::Validate {
                file: file.clone(),
                agents: None,
            },
        };
        let registry = std::sync::Arc::new(super::PolicyRegistry::builtin());
        let e = super::dispatch(cli, &registry).expect_err("unknown policy");
        let text = e.to_string();
        assert_eq!(e.exit_code(), 2, "{text}");
        assert!(text.contains(&file.display().to_string()), "{text}");
        assert!(text.contains("policy.name: \"potential-field\""), "{text}");
        assert!(
            text.contains(
                "choose one of: bvc, bvc-robust, fixed-compute, fixed-delay, orca-alpha, orca-tracked, orca-zero, straight, vr-orca"
            ),
            "{text}"
        );
    }
}
