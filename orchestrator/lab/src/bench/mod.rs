//! `swarm bench`: the scale benchmark. For each policy and each N it flies the benchmark
//! scenario multi-process (world + N agent processes) and in-process (every core), and
//! reports tick latency, throughput, the overhead ratio, transport cost per agent, memory,
//! descriptors and startup time. Figures are measurements, never test assertions.
mod classify;
mod jitter;
mod sample;
mod scenario;
mod steal;

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Duration;

pub use scenario::bench_scenario;

use swarm_runtime::run::{self, RunOptions, RunOutcome};
use swarm_runtime::sink::SinkOptions;

/// One policy of the sweep: a name and, for `fixed-compute`, its busy time.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct BenchPolicy {
    /// Policy name.
    pub name: String,
    /// Busy compute per drone per tick, µs (fixed-compute only).
    pub compute_us: u32,
}

/// A `--policies` entry that is not `NAME` or `fixed-compute:MICROSECONDS`.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum BenchPolicyError {
    /// `fixed-compute:x`.
    #[error("bad policy {spec:?}: expected fixed-compute:MICROSECONDS")]
    BadMicroseconds {
        /// As given.
        spec: String,
    },
    /// `orca-alpha:5`.
    #[error("bad policy {spec:?}: only fixed-compute takes a :MICROSECONDS suffix")]
    UnexpectedSuffix {
        /// As given.
        spec: String,
    },
}

impl BenchPolicy {
    /// Parses `orca-alpha` or `fixed-compute:50`.
    pub fn parse(spec: &str) -> Result<Self, BenchPolicyError> {
        let spec_owned = || spec.to_string();
        match spec.split_once(':') {
            Some(("fixed-compute", us)) => us
                .parse()
                .map(|compute_us| BenchPolicy {
                    name: "fixed-compute".into(),
                    compute_us,
                })
                .map_err(|_| BenchPolicyError::BadMicroseconds { spec: spec_owned() }),
            Some(_) => Err(BenchPolicyError::UnexpectedSuffix { spec: spec_owned() }),
            None => Ok(BenchPolicy {
                name: spec.to_string(),
                compute_us: 0,
            }),
        }
    }

    /// Label for tables.
    pub fn label(&self) -> String {
        if self.name == "fixed-compute" {
            format!("fixed {} µs", self.compute_us)
        } else {
            self.name.clone()
        }
    }
}

/// What to sweep.
#[derive(Debug, Clone)]
pub struct BenchPlan {
    /// Agent counts.
    pub agents: Vec<usize>,
    /// Ticks per case.
    pub ticks: u64,
    pub policies: Vec<BenchPolicy>,
    /// Wake-up strategies (yield window µs; 0 = pure event wait).
    pub wake_yield_us: Vec<u32>,
    /// Multi-process runs in realtime mode at this rate; None = lockstep.
    pub realtime_hz: Option<f64>,
    /// `--agent-cmd` specs the multi-process runs fly (empty = the built-in agents).
    pub agent_cmd: Vec<String>,
    /// Output folder.
    pub out: PathBuf,
    /// The policies the binary knows (the names above must be in it).
    pub registry: Arc<swarm_agent::PolicyRegistry>,
}

/// One row of the result table.
#[derive(Debug, Clone, serde::Serialize)]
pub struct BenchRow {
    /// Policy label.
    pub policy: String,
    /// Wake-up yield window, µs.
    pub wake_yield_us: u32,
    pub agents: usize,
    /// Multi-process tick p50, ms (first frame out → last command in).
    pub tick_p50_ms: f64,
    /// Multi-process tick p99, ms.
    pub tick_p99_ms: f64,
    /// Multi-process ticks per second (tick loop, world step and reporting included).
    pub ticks_per_s: f64,
    /// In-process tick p50, ms (the all-core policy phase).
    pub inproc_tick_p50_ms: f64,
    /// In-process ticks per second.
    pub inproc_ticks_per_s: f64,
    /// Multi-process loop time / in-process loop time.
    pub overhead_ratio: f64,
    /// (multi tick p50 − in-process tick p50) / N, µs.
    pub transport_us_per_agent: f64,
    /// World peak RSS (`VmHWM`), MiB.
    pub world_rss_mib: f64,
    /// Mean agent peak RSS (`VmHWM`), MiB.
    pub agent_rss_mib: f64,
    /// World open descriptors.
    pub world_fds: u64,
    /// Spawn → first tick record, s.
    pub startup_s: f64,
    /// Lost agents (should be 0).
    pub lost_agents: u64,
    /// Realtime deadline misses of the multi-process run (0 in lockstep).
    pub deadline_misses: u64,
    /// Multi-process ticks with at least one miss.
    pub ticks_with_misses: u64,
    /// Host stalls during the multi-process run: 1 ms sleeps of a probe thread that woke
    /// more than one tick period late (realtime) or 10 ms late (lockstep).
    pub host_stalls: u64,
    /// The probe's longest gap, ms.
    pub host_max_gap_ms: f64,
    /// Deadline misses in a tick whose window (the scheduled tick ± 2 ms) overlaps a gap of
    /// the probe longer than a quarter period (realtime) or 10 ms (lockstep), or around
    /// which the hypervisor provably stole ≥ 10 ms of vCPU time: the host's.
    pub misses_host: u64,
    /// Of `misses_host`, those only the steal counter explains.
    pub misses_host_steal: u64,
    /// The other deadline misses: the emulator's own.
    pub misses_emulator: u64,
    /// The hypervisor's steal time during the multi-process run, % of all CPU time
    /// (`/proc/stat`; NaN where it cannot be read): rows compare only at similar steal.
    pub host_steal_pct: f64,
    /// The same during the in-process twin.
    pub inproc_host_steal_pct: f64,
    /// The first ticks (at most 32) with emulator misses.
    pub emulator_miss_ticks: Vec<u64>,
    /// The world's pacing thread: `sched_fifo`, `cpu_affinity`, `mlockall` → `applied` or
    /// `refused (…)` (empty in lockstep).
    pub realtime_priorities: std::collections::BTreeMap<String, String>,
    /// Digests equal (multi-process vs in-process).
    pub digests_equal: bool,
}

/// A case failed.
#[derive(Debug, thiserror::Error)]
pub enum BenchError {
    #[error(transparent)]
    Scenario(#[from] swarm_world::scenario::ScenarioError),
    #[error("{policy} with {agents} agents: {source}")]
    Run {
        policy: String,
        agents: usize,
        /// Cause.
        #[source]
        source: run::RunError,
    },
    /// A refused `--agent-cmd` for this N.
    #[error("with {agents} agents: {source}")]
    AgentCmd {
        agents: usize,
        /// Cause.
        #[source]
        source: swarm_runtime::plan::AgentCmdError,
    },
    /// Output.
    #[error("writing {path}: {source}")]
    Io {
        /// File.
        path: PathBuf,
        /// Cause.
        #[source]
        source: std::io::Error,
    },
}

fn tick_stage(o: &RunOutcome, q: fn(&swarm_runtime::metrics::Percentiles) -> f64) -> f64 {
    o.metrics.latency_us.get("tick").map_or(f64::NAN, q) / 1000.0
}

fn throughput(o: &RunOutcome) -> f64 {
    match o.loop_s {
        Some(s) if s > 0.0 && o.metrics.ticks > 1 => (o.metrics.ticks - 1) as f64 / s,
        _ => f64::NAN,
    }
}

/// Ticks of `o`'s `ticks.csv` whose `misses` column is not 0.
fn ticks_with_misses(o: &RunOutcome) -> u64 {
    let Ok(text) = std::fs::read_to_string(o.dir.path.join("ticks.csv")) else {
        return 0;
    };
    let mut lines = text.lines();
    let column = lines
        .next()
        .and_then(|h| h.split(',').position(|c| c == "misses"));
    let Some(column) = column else {
        return 0;
    };
    lines
        .filter(|l| l.split(',').nth(column).is_some_and(|m| m != "0"))
        .count() as u64
}

fn case_dir(plan: &BenchPlan, p: &BenchPolicy, n: usize, wake: u32, tag: &str) -> PathBuf {
    plan.out
        .join(format!("{}{}-{n}-y{wake}-{tag}", p.name, p.compute_us))
}

fn fly(
    plan: &BenchPlan,
    p: &BenchPolicy,
    n: usize,
    wake: u32,
    in_process: bool,
) -> Result<RunOutcome, BenchError> {
    let s = bench_scenario(n, plan.ticks, &p.name, p.compute_us, wake)?;
    let agents = if in_process {
        Default::default()
    } else {
        swarm_runtime::plan::agent_plan(None, &plan.agent_cmd, n)
            .map_err(|source| BenchError::AgentCmd { agents: n, source })?
    };
    let sup = swarm_runtime::plan::Supervision {
        realtime_hz: plan.realtime_hz.filter(|_| !in_process),
        agents,
        ..swarm_runtime::plan::Supervision::default()
    };
    let tag = if in_process { "in" } else { "multi" };
    let opts = RunOptions {
        out: Some(case_dir(plan, p, n, wake, tag)),
        in_process,
        sink: SinkOptions {
            record: false,
            progress: false,
        },
        record_frames: false,
        registry: plan.registry.clone(),
    };
    run::run_with(s, &opts, &sup).map_err(|source| BenchError::Run {
        policy: p.label(),
        agents: n,
        source,
    })
}

/// A miss tick and what the classifier made of it (`probe.json`).
#[derive(serde::Serialize)]
struct ClassifiedMiss {
    #[serde(flatten)]
    tick: swarm_runtime::metrics::MissTick,
    class: classify::MissClass,
}

/// The contents of a multi-process case's `probe.json`.
#[derive(serde::Serialize)]
struct ProbeRecord<'a> {
    #[serde(flatten)]
    probe: &'a jitter::Jitter,
    miss_ticks: Vec<ClassifiedMiss>,
}

/// Writes `probe.json`: the probe's stalls and steal rises beside the miss ticks they were
/// matched with, each with its class, to read beside the case's `ticks.csv`. A failure is
/// reported and does not fail the case.
fn write_probe(
    dir: &Path,
    host: &jitter::Jitter,
    multi: &RunOutcome,
    classes: &classify::MissClasses,
) {
    let miss_ticks = multi
        .metrics
        .miss_ticks
        .iter()
        .zip(&classes.per_tick)
        .map(|(t, class)| ClassifiedMiss {
            tick: *t,
            class: *class,
        })
        .collect();
    let record = ProbeRecord {
        probe: host,
        miss_ticks,
    };
    let file = dir.join("probe.json");
    if let Err(e) = serde_json::to_vec_pretty(&record)
        .map_err(std::io::Error::other)
        .and_then(|bytes| std::fs::write(&file, bytes))
    {
        eprintln!(
            "{} bench: cannot write {}: {e}",
            swarm_runtime::provenance::program(),
            file.display()
        );
    }
}

/// Runs one case: multi-process with resource sampling, then the in-process twin.
pub fn case(
    plan: &BenchPlan,
    p: &BenchPolicy,
    n: usize,
    wake: u32,
) -> Result<BenchRow, BenchError> {
    let stop = Arc::new(AtomicBool::new(false));
    let sampler = sample::spawn_sampler(
        case_dir(plan, p, n, wake, "multi"),
        stop.clone(),
        Duration::from_millis(100),
    );
    let threshold = plan.realtime_hz.map_or(Duration::from_millis(10), |hz| {
        Duration::from_secs_f64(1.0 / hz)
    });
    // Stalls shorter than a tick can still eat the slack of one: record from a quarter
    // period on, for the classification.
    let record = plan
        .realtime_hz
        .map_or(threshold, |_| threshold.div_f64(4.0));
    let probe = jitter::spawn_probe(threshold, record, stop.clone());
    let cpu_before = steal::now();
    let multi = fly(plan, p, n, wake, false);
    let multi_steal = steal::steal_pct(cpu_before, steal::now());
    stop.store(true, Ordering::Relaxed);
    let res = sampler.join().unwrap_or_default();
    let host = probe.join().unwrap_or_default();
    let multi = multi?;
    let classes = classify::classify(
        &multi.metrics.miss_ticks,
        &host.windows,
        &host.steal_rises,
        threshold.as_nanos() as u64,
    );
    write_probe(
        &case_dir(plan, p, n, wake, "multi"),
        &host,
        &multi,
        &classes,
    );
    let cpu_before = steal::now();
    let single = fly(plan, p, n, wake, true)?;
    let single_steal = steal::steal_pct(cpu_before, steal::now());
    let (t50, i50) = (
        tick_stage(&multi, |q| q.p50),
        tick_stage(&single, |q| q.p50),
    );
    let mib = |kib: u64| kib as f64 / 1024.0;
    Ok(BenchRow {
        policy: p.label(),
        wake_yield_us: wake,
        agents: n,
        tick_p50_ms: t50,
        tick_p99_ms: tick_stage(&multi, |q| q.p99),
        ticks_per_s: throughput(&multi),
        inproc_tick_p50_ms: i50,
        inproc_ticks_per_s: throughput(&single),
        overhead_ratio: throughput(&single) / throughput(&multi),
        transport_us_per_agent: (t50 - i50) * 1000.0 / n as f64,
        world_rss_mib: mib(res.world_rss_kib),
        agent_rss_mib: mib(res.agent_rss_kib),
        world_fds: res.world_fds,
        startup_s: multi.startup_s.unwrap_or(f64::NAN),
        lost_agents: multi.metrics.lost_agents,
        deadline_misses: multi.metrics.deadline_misses,
        ticks_with_misses: ticks_with_misses(&multi),
        host_stalls: host.stalls,
        host_max_gap_ms: host.max_gap_ms,
        misses_host: classes.host,
        misses_host_steal: classes.host_steal,
        misses_emulator: classes.emulator,
        host_steal_pct: multi_steal,
        inproc_host_steal_pct: single_steal,
        emulator_miss_ticks: classes.emulator_ticks,
        realtime_priorities: multi.metrics.realtime_priorities.clone(),
        digests_equal: multi.metrics.digest == single.metrics.digest,
    })
}

/// The markdown table of `rows`.
pub fn table(rows: &[BenchRow]) -> String {
    let mut t = String::from(
        "| policy | wake yield µs | N | tick p50 ms | tick p99 ms | ticks/s | in-proc tick p50 ms | in-proc ticks/s | overhead ratio | transport µs/agent/tick | world RSS MiB | agent RSS MiB | world fds | startup s | lost | misses (ticks) | misses host (of which steal) | misses emulator | host stalls (max ms) | steal % multi / in-proc | digest = |\n|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n",
    );
    for r in rows {
        let _ = writeln!(
            t,
            "| {} | {} | {} | {:.3} | {:.3} | {:.0} | {:.3} | {:.0} | {:.2} | {:.1} | {:.1} | {:.1} | {} | {:.2} | {} | {} ({}) | {} ({}) | {} | {} ({:.0}) | {:.1} / {:.1} | {} |",
            r.policy, r.wake_yield_us, r.agents, r.tick_p50_ms, r.tick_p99_ms, r.ticks_per_s, r.inproc_tick_p50_ms,
            r.inproc_ticks_per_s, r.overhead_ratio, r.transport_us_per_agent, r.world_rss_mib, r.agent_rss_mib,
            r.world_fds, r.startup_s, r.lost_agents, r.deadline_misses, r.ticks_with_misses, r.misses_host, r.misses_host_steal, r.misses_emulator, r.host_stalls, r.host_max_gap_ms,
            r.host_steal_pct, r.inproc_host_steal_pct,
            if r.digests_equal { "yes" } else { "NO" }
        );
    }
    t
}

/// Runs the whole plan, printing each row as it completes; writes `bench.md` and `bench.json`.
pub fn run_plan(
    plan: &BenchPlan,
    mut on_row: impl FnMut(&BenchRow),
) -> Result<Vec<BenchRow>, BenchError> {
    std::fs::create_dir_all(&plan.out).map_err(|source| BenchError::Io {
        path: plan.out.clone(),
        source,
    })?;
    let mut rows = Vec::new();
    for p in &plan.policies {
        for &wake in &plan.wake_yield_us {
            for &n in &plan.agents {
                let row = case(plan, p, n, wake)?;
                on_row(&row);
                rows.push(row);
                let md = plan.out.join("bench.md");
                std::fs::write(&md, table(&rows))
                    .map_err(|source| BenchError::Io { path: md, source })?;
                let js = plan.out.join("bench.json");
                // Rows stay a list; the code and command that produced them sit beside it.
                let text = serde_json::to_string_pretty(&serde_json::json!({
                    "provenance": {
                        "code": swarm_runtime::provenance::code(),
                        "command": swarm_runtime::provenance::command_line(),
                    },
                    "rows": rows,
                }))
                .unwrap_or_default();
                std::fs::write(&js, text).map_err(|source| BenchError::Io { path: js, source })?;
            }
        }
    }
    Ok(rows)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bad_policy_specs_give_typed_errors_with_the_old_messages() {
        assert_eq!(
            BenchPolicy::parse("fixed-compute:50"),
            Ok(BenchPolicy {
                name: "fixed-compute".into(),
                compute_us: 50
            })
        );
        let e = BenchPolicy::parse("fixed-compute:x").unwrap_err();
        assert_eq!(
            e,
            BenchPolicyError::BadMicroseconds {
                spec: "fixed-compute:x".into()
            }
        );
        assert_eq!(
            e.to_string(),
            "bad policy \"fixed-compute:x\": expected fixed-compute:MICROSECONDS"
        );
        let e = BenchPolicy::parse("orca-alpha:5").unwrap_err();
        assert!(matches!(e, BenchPolicyError::UnexpectedSuffix { .. }));
        assert_eq!(
            e.to_string(),
            "bad policy \"orca-alpha:5\": only fixed-compute takes a :MICROSECONDS suffix"
        );
    }
}
