//! The `zenoh` feature's commands: `swarm run --remote-drones`, `swarm link`, `swarm agents`
//! (docs/remote.md). The link itself is the swarm-link crate.
use std::time::Duration;

use swarm_runtime::plan::remote::RemotePlan;
use swarm_world::scenario::Scenario;

use crate::cli::RunArgs;
use crate::error::CommandError;

fn bad(e: impl std::fmt::Display) -> CommandError {
    CommandError::BadArgs(e.to_string())
}

/// `--remote-drones`: the remote drones' launchers become their local links; refused with
/// `--in-process`, with a user agent command for the same drone, and with faults a remote
/// drone cannot take.
pub fn apply(
    args: &RunArgs,
    scenario: &Scenario,
    sup: &mut swarm_runtime::plan::Supervision,
) -> Result<(), CommandError> {
    let Some(range) = &args.remote_drones else {
        return Ok(());
    };
    if args.in_process {
        return Err(bad(
            "--remote-drones with --in-process: the in-process twin has no agents to place elsewhere (drop one of them)",
        ));
    }
    let drones = swarm_runtime::plan::parse_range(range, scenario.drones(), "--remote-drones")
        .map_err(bad)?;
    let plan = RemotePlan::new(drones, &args.link_listen, args.remote_wait_s).map_err(bad)?;
    swarm_runtime::plan::remote::check_faults(&plan, &sup.faults).map_err(bad)?;
    for &d in &plan.drones {
        if let Some(l) = sup.agents.launchers.get(&d) {
            return Err(bad(format!(
                "--remote-drones {range}: drone {d} already runs {} here (drop it from one of them)",
                l.describe()
            )));
        }
        let launcher = plan.launcher(d).expect("a remote drone has a launcher");
        sup.agents.launchers.insert(d, launcher);
        sup.agents.unconfined.insert(d);
    }
    sup.remote = Some(plan);
    Ok(())
}

/// `swarm link`.
pub fn link(
    run: String,
    drones: &str,
    listen: Option<String>,
    connect: Vec<String>,
    poll_us: u64,
) -> Result<(), CommandError> {
    let ids = parse_ids(drones, "--drones")?;
    let poll = Duration::from_micros(poll_us.max(1));
    match listen {
        Some(listen) => {
            // Spawned as a drone's agent: the token on stdin is the orchestrator's handover
            // (the remote agent proves it; this process only holds the drone's ports).
            swarm_world::session::take_token("link").map_err(bad)?;
            crate::link::world_side::run(&crate::link::world_side::WorldSideArgs {
                run_id: run,
                drones: ids,
                listen,
                poll,
            })
            .map_err(link_err)
        }
        None => {
            let args = crate::link::agents_side::AgentsArgs {
                run_id: run,
                drones: ids,
                link: String::new(),
                tokens: Default::default(),
                log_dir: Default::default(),
                poll,
            };
            crate::link::agents_side::link_only(&args, &connect).map_err(link_err)
        }
    }
}

/// `swarm agents`.
pub fn agents(
    run: String,
    range: &str,
    link: String,
    tokens: std::path::PathBuf,
    log_dir: Option<std::path::PathBuf>,
    poll_us: u64,
) -> Result<(), CommandError> {
    let drones = parse_ids(range, "--range")?;
    let log_dir = log_dir.unwrap_or_else(|| crate::link::agents_side::default_log_dir(&run));
    let exits = crate::link::agents_side::run(&crate::link::agents_side::AgentsArgs {
        run_id: run,
        drones,
        link,
        tokens,
        log_dir,
        poll: Duration::from_micros(poll_us.max(1)),
    })
    .map_err(link_err)?;
    for (d, e) in exits {
        eprintln!(
            "{}: drone {d}'s agent {e}",
            swarm_runtime::provenance::program()
        );
    }
    Ok(())
}

/// A range of drone ids without a drone count to check against (the other host's run has
/// it; an id it does not fly never gets a channel).
fn parse_ids(text: &str, flag: &str) -> Result<Vec<u32>, CommandError> {
    swarm_runtime::plan::parse_range(text, swarm_world::protocol::MAX_DRONES, flag).map_err(bad)
}

fn link_err(e: crate::link::LinkError) -> CommandError {
    match e {
        crate::link::LinkError::Input(_) | crate::link::LinkError::BadEndpoint { .. } => bad(e),
        other => CommandError::Other(anyhow::Error::new(other)),
    }
}

#[cfg(test)]
mod tests {
    use clap::Parser;

    fn refused(args: &[&str]) -> String {
        let cli = crate::cli::Cli::try_parse_from(args).expect("clap accepts it");
        let registry = std::sync::Arc::new(crate::PolicyRegistry::builtin());
        let e = crate::commands::dispatch(cli, &registry).expect_err("refused");
        assert_eq!(e.exit_code(), 2, "{e}");
        e.to_string()
    }

    #[test]
    fn remote_runs_refuse_what_a_remote_drone_cannot_take_before_any_process() {
        let base = ["swarm", "run", "--agents", "4", "--remote-drones", "2-3"];
        let with = |extra: &[&'static str]| {
            let mut v = base.to_vec();
            v.extend_from_slice(extra);
            refused(&v)
        };
        let e = with(&["--fault", "restart:3@5"]);
        assert!(
            e.contains("restart:3@5") && e.contains("drone 3 is remote"),
            "{e}"
        );
        assert!(with(&["--fault", "kill-world@5"]).contains("world restart"));
        assert!(with(&["--in-process"]).contains("--in-process"));
        assert!(with(&["--link-listen", "nohost"]).contains("HOST:PORT"));
        let e = with(&["--agent-cmd", "3=./my-agent"]);
        assert!(e.contains("drone 3 already runs"), "{e}");
        let e = refused(&["swarm", "run", "--agents", "4", "--remote-drones", "2-4"]);
        assert!(e.contains('4'), "{e}");
    }
}
