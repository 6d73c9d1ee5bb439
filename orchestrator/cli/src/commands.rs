//! The subcommands, each a thin layer over the library.
use std::path::Path;
use std::sync::Arc;

use swarm_agent::PolicyRegistry;
use swarm_world::scenario::{self, Overrides, Scenario};

use crate::cli::{Cli, Cmd, RunArgs};
use swarm_runtime::run::{self, RunOptions};
use swarm_runtime::sink::SinkOptions;

/// An error of a subcommand, with its exit code.
#[derive(Debug, thiserror::Error)]
pub enum CommandError {
    /// Bad user input (scenario, arguments): exit 2.
    #[error(transparent)]
    Input(#[from] scenario::ScenarioError),
    /// The run failed: exit 3.
    #[error(transparent)]
    Run(#[from] run::RunError),
    /// The world process failed: exit 3.
    #[error(transparent)]
    World(#[from] swarm_world::node::WorldError),
    /// The agent process failed: exit 3.
    #[error(transparent)]
    Agent(#[from] swarm_agent::node::AgentError),
    /// A refused fault plan, tick mode or fixture agent: exit 2.
    #[error(transparent)]
    Supervision(#[from] swarm_runtime::faults::SupervisionError),
    /// Bad command-line arguments (a malformed bench policy, a sweep file): exit 2.
    #[error("{0}")]
    BadArgs(String),
    /// Replay found a difference: exit 1.
    #[error("{0}")]
    Mismatch(String),
    /// Anything else: exit 3.
    #[error(transparent)]
    Other(#[from] anyhow::Error),
}

impl CommandError {
    /// The process exit code.
    pub fn exit_code(&self) -> u8 {
        match self {
            CommandError::Input(_) => 2,
            CommandError::BadArgs(_) | CommandError::Supervision(_) => 2,
            CommandError::Run(run::RunError::Dir(swarm_runtime::rundir::RunDirError::InUse {
                ..
            })) => 2,
            // `--isolation strict` on a machine that lacks a layer: the request, not the run.
            CommandError::Run(run::RunError::Sandbox(
                swarm_runtime::sandbox::SandboxError::Missing { .. },
            )) => 2,
            CommandError::Mismatch(_) => 1,
            _ => 3,
        }
    }
}

/// Loads the scenario a `swarm run` names (or the built-in default) with the CLI overrides;
/// its policy must be in `registry` and accept its parameters.
pub fn load_scenario(
    file: Option<&Path>,
    args: &RunArgs,
    registry: &PolicyRegistry,
) -> Result<Scenario, scenario::ScenarioError> {
    let overrides = Overrides {
        agents: args.agents,
        seed: args.seed,
        policy: args.policy.clone(),
        max_ticks: args.max_ticks,
    };
    let mut s = match file {
        Some(f) => scenario::load(f, &overrides)?,
        None => scenario::load_str(
            scenario::DEFAULT_TOML,
            "scenarios/default.toml (built-in)",
            &overrides,
        )?,
    };
    if let Some(us) = args.fixed_compute_us {
        if us > scenario::FIXED_COMPUTE_US_LIMIT {
            return Err(scenario::ScenarioError::Flag {
                flag: "--fixed-compute-us".into(),
                value: us.to_string(),
                message: format!(
                    "more than the limit of {} µs (10 s) per drone per tick: lower it",
                    scenario::FIXED_COMPUTE_US_LIMIT
                ),
            });
        }
        s.policy.fixed_compute_us = us;
    }
    let origin = file.map_or_else(
        || "scenarios/default.toml (built-in)".to_string(),
        |f| f.display().to_string(),
    );
    // A swarm flown only by user agents may name a policy this binary does not know: the
    // name and its parameters reach those agents' maps unchanged. (A bad agent spec is
    // reported later, with its own error.)
    let all_user_agents = !args.in_process
        && swarm_runtime::faults::agent_plan(file, &args.agent_cmd, s.drones())
            .is_ok_and(|plan| plan.all_commands(s.drones()));
    if !all_user_agents {
        check_policy(&s, &origin, args.policy.is_some(), registry)?;
    }
    Ok(s)
}

/// Refuses a policy the binary's `registry` does not hold, listing the ones it does (the
/// scenario loader cannot: the registry belongs to the binary), and a policy that refuses
/// its `[policy.params]` (every drone's policy is built once). `from_flag`: the name came
/// from `--policy`.
pub fn check_policy(
    s: &Scenario,
    origin: &str,
    from_flag: bool,
    registry: &PolicyRegistry,
) -> Result<(), scenario::ScenarioError> {
    let place = || scenario::Place {
        origin: origin.to_string(),
        location: None,
    };
    if registry.contains(&s.policy.name) {
        let maps = (0..s.drones() as u32).map(|i| scenario::drone_map(s, "check", i));
        return registry
            .check(maps)
            .map_err(|e| scenario::ScenarioError::Invalid {
                place: place(),
                field: "policy.params".into(),
                message: format!("policy {}: {e}", s.policy.name),
            });
    }
    let message = format!(
        "unknown policy; choose one of: {}",
        registry.names().join(", ")
    );
    Err(if from_flag {
        scenario::ScenarioError::Flag {
            flag: "--policy".into(),
            value: s.policy.name.clone(),
            message,
        }
    } else {
        scenario::ScenarioError::Invalid {
            place: place(),
            field: "policy.name".into(),
            message: format!("\"{}\": {message}", s.policy.name),
        }
    })
}

/// Prints `text` and a newline on stdout. A closed stdout (`swarm … | head`, `| true`) is a
/// normal end, not a panic and not a failure; any other write error is one.
fn print_out(text: impl std::fmt::Display) -> Result<(), CommandError> {
    use std::io::Write;
    let mut o = std::io::stdout().lock();
    match writeln!(o, "{text}").and_then(|()| o.flush()) {
        Err(e) if e.kind() != std::io::ErrorKind::BrokenPipe => {
            Err(anyhow::anyhow!("cannot write to stdout: {e}").into())
        }
        _ => Ok(()),
    }
}

fn sweep_error(e: swarm_lab::sweep::SweepError) -> CommandError {
    if e.is_input() {
        CommandError::BadArgs(e.to_string())
    } else {
        anyhow::Error::from(e).into()
    }
}

/// `swarm sweep FILE [--shard K/N]` and `swarm sweep merge OUT DIR...`.
fn sweep_command(
    cli: &swarm_lab::sweep::SweepCli,
    registry: &Arc<PolicyRegistry>,
) -> Result<(), CommandError> {
    if let Some(swarm_lab::sweep::SweepAction::Merge { out, dirs }) = &cli.action {
        let o = swarm_lab::sweep::merge(out, dirs).map_err(sweep_error)?;
        for (key, holders) in &o.duplicates {
            let names: Vec<String> = holders.iter().map(|h| h.display().to_string()).collect();
            eprintln!(
                "swarm sweep merge: duplicate case {key} in {} (kept the first)",
                names.join(", ")
            );
        }
        for key in &o.missing {
            eprintln!("swarm sweep merge: missing case {key}");
        }
        print_out(format_args!(
            "{}: {} of {} cases merged from {} folders ({} missing, {} duplicate); results.csv, losses.csv, summary.md and plots written",
            o.out.display(),
            o.rows,
            o.cases,
            dirs.len(),
            o.missing.len(),
            o.duplicates.len()
        ))?;
        if !o.missing.is_empty() {
            // An incomplete merge is not a success: exit 3 (fly the missing cases, merge again).
            return Err(anyhow::anyhow!(
                "{}: {} of {} cases missing (listed above)",
                o.out.display(),
                o.missing.len(),
                o.cases
            )
            .into());
        }
        return Ok(());
    }
    let args = cli.args().map_err(sweep_error)?;
    let o = swarm_lab::sweep::sweep(&args, registry).map_err(sweep_error)?;
    if !args.quiet {
        print_out(format_args!(
            "{}: {} cases ({} run now, {} failed); results.csv, summary.md and plots written",
            o.out.display(),
            o.cases,
            o.ran,
            o.failed
        ))?;
    }
    if o.failed > 0 {
        // A sweep with failed cases is not a success: exit 3 (a rerun retries them).
        return Err(anyhow::anyhow!(
            "{}: {} of {} cases failed (listed above; not in results.csv, so a rerun retries them)",
            args.file.display(),
            o.failed,
            o.ran
        )
        .into());
    }
    Ok(())
}

/// Runs one subcommand with the policies of `registry` (every role: run, the agent
/// process, validate, sweep, bench).
pub fn dispatch(cli: Cli, registry: &Arc<PolicyRegistry>) -> Result<(), CommandError> {
    match cli.command {
        Cmd::Run(args) => run_command(&args, registry),
        Cmd::Sweep(cli) => sweep_command(&cli, registry),
        Cmd::Validate { file, agents } => {
            let s = scenario::load(
                &file,
                &Overrides {
                    agents,
                    ..Overrides::default()
                },
            )?;
            check_policy(&s, &file.display().to_string(), false, registry)?;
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
        Cmd::Bench {
            agents,
            ticks,
            policies,
            wake_yield_us,
            realtime_hz,
            out,
            agent_cmd,
        } => {
            if realtime_hz.is_some_and(|hz| !(hz.is_finite() && hz > 0.0)) {
                return Err(anyhow::anyhow!(
                    "--realtime-hz must be a positive number of ticks per second"
                )
                .into());
            }
            let policies = policies
                .iter()
                .map(|p| swarm_lab::bench::BenchPolicy::parse(p))
                .collect::<Result<Vec<_>, _>>()
                .map_err(|e| CommandError::BadArgs(e.to_string()))?;
            for p in &policies {
                registry
                    .resolve(&p.name)
                    .map_err(|e| CommandError::BadArgs(e.to_string()))?;
            }
            // Checked against every N before any run starts (a RANGE beyond the smallest N).
            for &n in &agents {
                swarm_runtime::faults::agent_plan(None, &agent_cmd, n).map_err(|e| {
                    CommandError::BadArgs(format!("swarm bench with {n} agents: {e}"))
                })?;
            }
            let stamp = swarm_runtime::rundir::new_run_id();
            let plan = swarm_lab::bench::BenchPlan {
                agents,
                ticks,
                policies,
                wake_yield_us,
                realtime_hz,
                agent_cmd,
                out: out.unwrap_or_else(|| {
                    std::path::PathBuf::from("runs").join(format!("bench-{stamp}"))
                }),
                registry: registry.clone(),
            };
            eprintln!("swarm bench: writing {}", plan.out.display());
            let rows = swarm_lab::bench::run_plan(&plan, |r| {
                eprintln!(
                    "  {} N={} wake={}µs: tick p50 {:.3} ms, {:.0} ticks/s, overhead x{:.2}, transport {:.1} µs/agent, {} deadline misses ({} host of which {} steal, {} emulator), {} host stalls, steal {:.1} % / {:.1} %",
                    r.policy, r.agents, r.wake_yield_us, r.tick_p50_ms, r.ticks_per_s, r.overhead_ratio, r.transport_us_per_agent, r.deadline_misses, r.misses_host, r.misses_host_steal, r.misses_emulator, r.host_stalls, r.host_steal_pct, r.inproc_host_steal_pct
                )
            })
            .map_err(anyhow::Error::from)?;
            print_out(swarm_lab::bench::table(&rows))
        }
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
        Cmd::World {
            run,
            run_dir,
            record_frames,
            connect_timeout_s,
            resume,
            sensor_faults,
            realtime_hz,
            paced,
            remote_drones,
            confined,
        } => Ok(swarm_world::node::run(&swarm_world::node::WorldArgs {
            token: take_token("world")?,
            run_id: run,
            run_dir,
            record_frames,
            connect_timeout_s,
            resume,
            sensor_faults,
            realtime_hz,
            paced,
            remote_drones,
            confined,
        })?),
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
            &swarm_agent::node::AgentArgs {
                token: take_token("agent")?,
                run_id: run,
                drone: id,
                attach_timeout_s: 30.0,
                idle_timeout_s: 120.0,
            },
            registry,
        )?),
    }
}

/// The session token a world or agent process reads from its stdin (exit 2 without one).
fn take_token(role: &'static str) -> Result<swarm_world::session::Token, CommandError> {
    swarm_world::session::take_token(role).map_err(|e| CommandError::BadArgs(e.to_string()))
}

/// The `swarm run` options the runtime's supervision plan is made from.
fn supervision_args(args: &RunArgs) -> swarm_runtime::faults::SupervisionArgs {
    swarm_runtime::faults::SupervisionArgs {
        scenario: args.scenario.clone(),
        faults: args.faults.clone(),
        mode: match args.mode {
            crate::cli::TickMode::Lockstep => swarm_runtime::faults::TickMode::Lockstep,
            crate::cli::TickMode::Realtime => swarm_runtime::faults::TickMode::Realtime,
        },
        hz: args.hz,
        in_process: args.in_process,
        agent_exe: args.agent_exe.clone(),
        agent_cmd: args.agent_cmd.clone(),
        isolation: args.isolation,
        sandbox_expose: args.sandbox_expose.clone(),
    }
}

fn run_command(args: &RunArgs, registry: &Arc<PolicyRegistry>) -> Result<(), CommandError> {
    // Refuses an unknown policy (in load_scenario) before any process starts.
    let case = match (&args.case, &args.sweep) {
        (Some(key), Some(dir)) => {
            Some(swarm_lab::sweep::case_in_folder(dir, key, registry).map_err(sweep_error)?)
        }
        _ => None,
    };
    let scenario = match &case {
        Some(c) => c.scenario().map_err(sweep_error)?,
        None => load_scenario(args.scenario.as_deref(), args, registry)?,
    };
    let mut supervision =
        swarm_runtime::faults::supervision_from_args(&supervision_args(args), &scenario)?;
    if args.isolation == swarm_runtime::sandbox::Isolation::Off && !args.in_process {
        eprintln!(
            "swarm: warning: --isolation off: the agents run unconfined and can talk to each other (docs/isolation.md)"
        );
    }
    #[cfg(feature = "zenoh")]
    crate::remote::apply(args, &scenario, &mut supervision)?;
    if let Some(c) = &case {
        // The case's [[agents]] fly it as in the sweep, unless --agent-cmd says otherwise.
        if args.agent_cmd.is_empty() {
            supervision.agents = c.agent_plan().map_err(sweep_error)?;
        }
    }
    let opts = RunOptions {
        out: args.out.clone(),
        in_process: args.in_process,
        sink: SinkOptions {
            record: !args.no_record,
            progress: !args.quiet && !args.json,
        },
        record_frames: !args.no_frames,
        registry: registry.clone(),
    };
    let (policy, dt_s, r_min_m) = (
        scenario.policy.name.clone(),
        scenario.dt_s,
        scenario.r_min_m,
    );
    let outcome = run::run_with(scenario, &opts, &supervision)?;
    // The run completed; a drone whose agent misbehaved is named with its command and log.
    for p in &outcome.agent_problems {
        eprintln!("swarm: warning: {p}");
    }
    if !args.no_report {
        // A report that cannot be drawn is not a failed run: say so and go on.
        if let Err(e) = swarm_lab::report::write_report(&outcome.dir.path) {
            eprintln!("swarm: warning: report.html not written: {e}");
        }
    }
    if args.json {
        let v = serde_json::json!({
            "run_dir": outcome.dir.path,
            "run_id": outcome.dir.run_id,
            "wall_s": outcome.wall_s,
            "metrics": outcome.metrics,
        });
        print_out(serde_json::to_string_pretty(&v).map_err(anyhow::Error::from)?)?;
    } else if !args.quiet {
        let mode = if args.in_process {
            "in-process"
        } else {
            "multi-process"
        };
        print_out(swarm_runtime::summary::text(
            &outcome, &policy, mode, r_min_m, dt_s,
        ))?;
    }
    Ok(())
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
                "choose one of: bvc, fixed-compute, orca-alpha, orca-tracked, orca-zero, straight, vr-orca"
            ),
            "{text}"
        );
    }
}
