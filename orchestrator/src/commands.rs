//! The subcommands, each a thin layer over the library.
use std::path::Path;

use swarm_world::scenario::{self, Overrides, Scenario};

use crate::cli::{Cli, Cmd, RunArgs};
use crate::run::{self, RunOptions};
use crate::sink::SinkOptions;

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
    /// Bad command-line arguments (a malformed fault spec, a bad mode): exit 2.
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
            CommandError::BadArgs(_) => 2,
            CommandError::Mismatch(_) => 1,
            _ => 3,
        }
    }
}

/// Loads the scenario a `swarm run` names (or the built-in default) with the CLI overrides.
pub fn load_scenario(
    file: Option<&Path>,
    args: &RunArgs,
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
        s.policy.fixed_compute_us = us;
    }
    Ok(s)
}

/// Runs one subcommand.
pub fn dispatch(cli: Cli) -> Result<(), CommandError> {
    match cli.command {
        Cmd::Run(args) => run_command(&args),
        Cmd::Sweep(args) => {
            let o = crate::sweep::sweep(&args).map_err(anyhow::Error::from)?;
            if !args.quiet {
                println!(
                    "{}: {} cases ({} run now, {} failed); results.csv, summary.md and plots written",
                    o.out.display(),
                    o.cases,
                    o.ran,
                    o.failed
                );
            }
            Ok(())
        }
        Cmd::Validate { file, agents } => {
            let s = scenario::load(
                &file,
                &Overrides {
                    agents,
                    ..Overrides::default()
                },
            )?;
            println!(
                "{}: ok — {} drones, {} obstacles, policy {}, dt {} s, max {} ticks",
                file.display(),
                s.drones(),
                s.obstacles.len(),
                s.policy.name,
                s.dt_s,
                s.max_ticks
            );
            Ok(())
        }
        Cmd::Bench {
            agents,
            ticks,
            policies,
            wake_yield_us,
            realtime_hz,
            out,
        } => {
            if realtime_hz.is_some_and(|hz| !(hz.is_finite() && hz > 0.0)) {
                return Err(anyhow::anyhow!(
                    "--realtime-hz must be a positive number of ticks per second"
                )
                .into());
            }
            let policies = policies
                .iter()
                .map(|p| crate::bench::BenchPolicy::parse(p))
                .collect::<Result<Vec<_>, _>>()
                .map_err(|e| anyhow::anyhow!(e))?;
            for p in &policies {
                if !swarm_agent::policy::POLICY_NAMES.contains(&p.name.as_str()) {
                    return Err(anyhow::anyhow!(
                        "unknown policy {:?}; choose one of: {}",
                        p.name,
                        swarm_agent::policy::POLICY_NAMES.join(", ")
                    )
                    .into());
                }
            }
            let stamp = crate::rundir::new_run_id();
            let plan = crate::bench::BenchPlan {
                agents,
                ticks,
                policies,
                wake_yield_us,
                realtime_hz,
                out: out.unwrap_or_else(|| {
                    std::path::PathBuf::from("runs").join(format!("bench-{stamp}"))
                }),
            };
            eprintln!("swarm bench: writing {}", plan.out.display());
            let rows = crate::bench::run_plan(&plan, |r| {
                eprintln!(
                    "  {} N={} wake={}µs: tick p50 {:.3} ms, {:.0} ticks/s, overhead x{:.2}, transport {:.1} µs/agent, {} deadline misses, {} host stalls",
                    r.policy, r.agents, r.wake_yield_us, r.tick_p50_ms, r.ticks_per_s, r.overhead_ratio, r.transport_us_per_agent, r.deadline_misses, r.host_stalls
                )
            })
            .map_err(anyhow::Error::from)?;
            println!("{}", crate::bench::table(&rows));
            Ok(())
        }
        Cmd::Clean => {
            let removed = crate::cleanup::remove_stale_runs();
            println!("removed the files of {} dead run(s)", removed.len());
            Ok(())
        }
        Cmd::Report { run_dir } => {
            let path = crate::report::write_report(&run_dir).map_err(anyhow::Error::from)?;
            println!("{}", path.display());
            Ok(())
        }
        Cmd::Replay { run_dir } => {
            let outcome = crate::replay::replay(&run_dir).map_err(anyhow::Error::from)?;
            println!("{}", outcome.summary());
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
        })?),
        Cmd::Agent { run, id } => Ok(swarm_agent::node::run(&swarm_agent::node::AgentArgs {
            token: take_token("agent")?,
            run_id: run,
            drone: id,
            attach_timeout_s: 30.0,
            idle_timeout_s: 120.0,
        })?),
    }
}

/// The session token a world or agent process reads from its stdin (exit 2 without one).
fn take_token(role: &'static str) -> Result<swarm_world::session::Token, CommandError> {
    swarm_world::session::take_token(role).map_err(|e| CommandError::BadArgs(e.to_string()))
}

fn run_command(args: &RunArgs) -> Result<(), CommandError> {
    let scenario = load_scenario(args.scenario.as_deref(), args)?;
    // Refuse an unknown policy before any process starts.
    if !swarm_agent::policy::POLICY_NAMES.contains(&scenario.policy.name.as_str()) {
        return Err(anyhow::anyhow!(
            "unknown policy {:?}; choose one of: {}",
            scenario.policy.name,
            swarm_agent::policy::POLICY_NAMES.join(", ")
        )
        .into());
    }
    let supervision =
        crate::faults::supervision_from_args(args, &scenario).map_err(CommandError::BadArgs)?;
    let opts = RunOptions {
        out: args.out.clone(),
        in_process: args.in_process,
        sink: SinkOptions {
            record: !args.no_record,
            progress: !args.quiet && !args.json,
        },
        record_frames: !args.no_frames,
    };
    let (policy, dt_s, r_min_m) = (
        scenario.policy.name.clone(),
        scenario.dt_s,
        scenario.r_min_m,
    );
    let outcome = run::run_with(scenario, &opts, &supervision)?;
    if !args.no_report {
        // A report that cannot be drawn is not a failed run: say so and go on.
        if let Err(e) = crate::report::write_report(&outcome.dir.path) {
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
        println!(
            "{}",
            serde_json::to_string_pretty(&v).map_err(anyhow::Error::from)?
        );
    } else if !args.quiet {
        let mode = if args.in_process {
            "in-process"
        } else {
            "multi-process"
        };
        println!(
            "{}",
            crate::summary::text(&outcome, &policy, mode, r_min_m, dt_s)
        );
    }
    Ok(())
}
