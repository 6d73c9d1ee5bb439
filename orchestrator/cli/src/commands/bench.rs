//! `swarm bench`: the transport and startup benchmark over agent counts and policies.
use std::sync::Arc;

use swarm_agent::PolicyRegistry;

use super::{print_out, CommandError};
use crate::cli::BenchArgs;

/// Runs the bench plan of `args` and prints its table.
pub(super) fn bench_command(
    args: BenchArgs,
    registry: &Arc<PolicyRegistry>,
) -> Result<(), CommandError> {
    let BenchArgs {
        agents,
        ticks,
        policies,
        wake_yield_us,
        realtime_hz,
        out,
        agent_cmd,
    } = args;
    if realtime_hz.is_some_and(|hz| !(hz.is_finite() && hz > 0.0)) {
        return Err(
            anyhow::anyhow!("--realtime-hz must be a positive number of ticks per second").into(),
        );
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
        swarm_runtime::plan::agent_plan(None, &agent_cmd, n)
            .map_err(|e| CommandError::BadArgs(format!("swarm bench with {n} agents: {e}")))?;
    }
    let stamp = swarm_runtime::rundir::new_run_id();
    let plan = swarm_lab::bench::BenchPlan {
        agents,
        ticks,
        policies,
        wake_yield_us,
        realtime_hz,
        agent_cmd,
        out: out.unwrap_or_else(|| std::path::PathBuf::from("runs").join(format!("bench-{stamp}"))),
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
