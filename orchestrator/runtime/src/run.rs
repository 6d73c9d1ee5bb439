//! `swarm run`: one run, multi-process (world + N agent processes over iceoryx2) or
//! in-process, into a run folder; returns the metrics.
use std::path::PathBuf;
use std::sync::Arc;
use std::time::{Duration, Instant};

use iceoryx2::port::update_connections::UpdateConnections;
use swarm_world::protocol::{Control, CONTROL_AGENT_PID};
use swarm_world::scenario::Scenario;

use crate::cleanup;
pub use crate::error::RunError;
use crate::metrics::Metrics;
use crate::plan::Supervision;
use crate::rundir::{RunDir, RunInfo, RunMode};
use crate::sink::{SinkOptions, TickSink};
use crate::spawn::{self, Spawned};
use crate::world_port::{open_ports, spawn_world, wait_for_control, world_log};
use swarm_world::IpcContext;

/// How to run.
#[derive(Debug, Clone)]
pub struct RunOptions {
    /// Run folder (default `runs/<run id>-<scenario>`).
    pub out: Option<PathBuf>,
    /// Run in one process without IPC.
    pub in_process: bool,
    /// What to write and show.
    pub sink: SinkOptions,
    /// Record each drone's sensed neighbours.
    pub record_frames: bool,
    /// The policies the run may fly: the in-process twin builds from it; spawned agents
    /// re-execute this binary, whose own registry must be the same.
    pub registry: Arc<swarm_agent::PolicyRegistry>,
}

/// A finished run.
#[derive(Debug, Clone)]
pub struct RunOutcome {
    /// Its folder.
    pub dir: RunDir,
    /// Its metrics.
    pub metrics: Metrics,
    /// Wall time, seconds.
    pub wall_s: f64,
    /// From the start until the first tick record arrived, seconds (spawn + attach + tick 0).
    pub startup_s: Option<f64>,
    /// From the first to the last tick record, seconds (the tick loop's throughput).
    pub loop_s: Option<f64>,
    /// One message per drone whose agent crashed, stopped answering or sent rejected
    /// commands: the drone, the command, the last lines of its log (multi-process only).
    pub agent_problems: Vec<String>,
}

/// Runs `scenario` per `opts`.
pub fn run(scenario: Scenario, opts: &RunOptions) -> Result<RunOutcome, RunError> {
    run_with(scenario, opts, &Supervision::default())
}

/// Runs `scenario` per `opts` with a fault plan / realtime mode / fixture agents.
pub fn run_with(
    scenario: Scenario,
    opts: &RunOptions,
    sup: &Supervision,
) -> Result<RunOutcome, RunError> {
    let scenario = Arc::new(scenario);
    let folder_err = |path: PathBuf| move |source| RunError::Folder { path, source };
    let dir = RunDir::create(opts.out.as_deref(), &scenario)?;
    let started = Instant::now();
    let mut sink = TickSink::new(&dir, &scenario, opts.sink)?;
    let mut agent_problems = Vec::new();
    let info = if opts.in_process {
        let info = run_info(
            &dir,
            &scenario,
            &sup.agents,
            RunMode::InProcess,
            None,
            vec![],
        );
        dir.write_json("run.json", &info)
            .map_err(folder_err(dir.path.clone()))?;
        let sensor = sup.faults.iter().filter_map(|f| f.sensor()).collect();
        crate::inprocess::fly_with(
            scenario.clone(),
            &opts.registry,
            opts.record_frames,
            sensor,
            |r| sink.tick(r),
        )??;
        info
    } else {
        let (info, problems) = multi_process(&scenario, &dir, opts, sup, &mut sink)?;
        agent_problems = problems;
        info
    };
    let timing = sink.timing();
    let mut metrics = sink.finish()?;
    metrics.realtime_priorities = read_priorities(&dir);
    if let Some(p) = &mut metrics.provenance {
        p.policy.clone_from(&info.policy);
        p.agents.clone_from(&info.agents);
    }
    metrics.isolation = info.isolation;
    crate::rundir::write_metrics(&dir, &metrics).map_err(folder_err(dir.path.clone()))?;
    Ok(RunOutcome {
        dir,
        metrics,
        wall_s: started.elapsed().as_secs_f64(),
        startup_s: timing.first.map(|t| (t - started).as_secs_f64()),
        loop_s: timing
            .first
            .zip(timing.last)
            .map(|(a, b)| (b - a).as_secs_f64()),
        agent_problems,
    })
}

/// What the world's pacing thread got (the world writes the file in realtime runs).
fn read_priorities(dir: &RunDir) -> std::collections::BTreeMap<String, String> {
    std::fs::read_to_string(dir.path.join(swarm_world::node::PRIORITIES_FILE))
        .ok()
        .and_then(|t| serde_json::from_str(&t).ok())
        .unwrap_or_default()
}

/// `run.json` of flying `s` with the agents of `plan`: the policy label, and each user
/// agent's static code (executable, files and their hashes).
fn run_info(
    dir: &RunDir,
    s: &Scenario,
    plan: &crate::plan::AgentPlan,
    mode: RunMode,
    world: Option<u32>,
    agents: Vec<u32>,
) -> RunInfo {
    let n = s.drones();
    let swarm_exe = std::env::current_exe().unwrap_or_else(|_| PathBuf::from("swarm"));
    let cwd = std::env::current_dir().unwrap_or_else(|_| PathBuf::from("."));
    RunInfo {
        run_id: dir.run_id.clone(),
        mode,
        scenario: s.name.clone(),
        policy: plan.policy_label(&s.policy.name, n),
        drones: n,
        seed: s.seed,
        orchestrator_pid: std::process::id(),
        world_pid: world,
        agent_pids: agents,
        isolation: None,
        agents: plan
            .user_agents(n)
            .iter()
            .map(|a| crate::provenance::user_code::agent_code(a, &swarm_exe, &cwd))
            .collect(),
    }
}

fn multi_process(
    scenario: &Arc<Scenario>,
    dir: &RunDir,
    opts: &RunOptions,
    sup: &Supervision,
    sink: &mut TickSink,
) -> Result<(RunInfo, Vec<String>), RunError> {
    spawn::raise_fd_limit();
    let root = cleanup::RunsRoot::open_default()?;
    root.remove_stale_runs();
    root.claim(&dir.run_id)?;
    let result = fly_processes(scenario, dir, opts, sup, sink);
    // Every process of the run has ended here (fly_processes reaps them), so removing what
    // iceoryx2 left (e.g. the per-prefix node counter) cannot hurt a live node.
    root.remove_run(&dir.run_id);
    result
}

fn fly_processes(
    scenario: &Arc<Scenario>,
    dir: &RunDir,
    opts: &RunOptions,
    sup: &Supervision,
    sink: &mut TickSink,
) -> Result<(RunInfo, Vec<String>), RunError> {
    let exe = std::env::current_exe().map_err(|source| RunError::Spawn {
        role: "swarm".into(),
        exe: PathBuf::from("swarm"),
        source,
    })?;
    let started = Instant::now();
    let agent_exe = crate::lean::agent_executable(&exe);
    if !agent_exe.lean {
        tracing::info!(why = %agent_exe.why_not_lean, "agents run the whole executable, not the lean swarm-agent");
    }
    let (agent_sandbox, mut isolation) = crate::sandbox::prepare(&agent_exe.path, &sup.sandbox)?;
    isolation.launcher = Some(agent_exe.path.to_string_lossy().into_owned());
    tracing::info!(
        ms = started.elapsed().as_millis() as u64,
        "sandbox prepared"
    );
    let mut plan = sup.agents.clone();
    plan.sandbox = agent_sandbox;
    plan.lean_exe = agent_exe.lean.then(|| agent_exe.path.clone());
    let ports = open_ports(&dir.run_id)?;
    crate::world_port::restrict_node_counter(&dir.run_id);
    let n = scenario.drones();
    let connect_timeout_s = 30.0 + 0.05 * n as f64 + sup.remote.as_ref().map_or(0.0, |r| r.wait_s);
    let world_args = swarm_world::node::WorldArgs {
        run_id: dir.run_id.clone(),
        run_dir: dir.path.clone(),
        record_frames: opts.record_frames,
        connect_timeout_s,
        resume: None,
        sensor_faults: sup.faults.iter().filter_map(|f| f.sensor()).collect(),
        realtime_hz: sup.realtime_hz,
        paced: sup.faults.iter().any(crate::plan::Fault::is_process),
        token: Default::default(),
        remote_drones: sup.remote.as_ref().map_or(Vec::new(), |r| r.drones.clone()),
        confined: plan.sandbox.as_ref().is_some_and(|s| s.confined()),
    };
    let mut world = spawn_world(&exe, dir, 0, &world_args)?;
    let mut gate = crate::gate::ReportGate::default();
    wait_for_control(
        &ports,
        &mut world,
        &world_log(dir, 0),
        connect_timeout_s,
        &mut gate,
    )?;
    let _ = ports.control.update_connections();
    tracing::info!(ms = started.elapsed().as_millis() as u64, "world ready");
    let mut agents: Vec<Spawned> = Vec::with_capacity(n);
    let services_deadline = Instant::now() + Duration::from_secs_f64(connect_timeout_s);
    for i in 0..n {
        crate::world_port::wait_for_drone(
            &dir.run_id,
            i as u32,
            &mut world,
            &world_log(dir, 0),
            services_deadline,
        )?;
        let agent = crate::agents::spawn_agent(
            &plan,
            &exe,
            &dir.run_id,
            i as u32,
            &dir.file(&format!("logs/agent-{i}.log")),
        )?;
        let control = Control {
            kind: CONTROL_AGENT_PID,
            drone: i as u32,
            pid: agent.pid(),
            token: world.token,
            agent_token: agent.token,
            ..Control::default()
        };
        ports.control.send_copy(control).ipc("send agent pid")?;
        agents.push(agent);
    }
    tracing::info!(ms = started.elapsed().as_millis() as u64, "agents spawned");
    if let Some(remote) = &sup.remote {
        announce_remote(remote, dir, &agents, connect_timeout_s)?;
    }
    let mut info = run_info(
        dir,
        scenario,
        &plan,
        RunMode::MultiProcess,
        Some(world.pid()),
        agents.iter().map(Spawned::pid).collect(),
    );
    info.isolation = Some(isolation);
    dir.write_json("run.json", &info)
        .map_err(|source| RunError::Folder {
            path: dir.path.clone(),
            source,
        })?;
    let ctx = crate::supervise::RunContext {
        exe: exe.clone(),
        dir,
        scenario: scenario.clone(),
        ports: &ports,
        connect_timeout_s,
        plan: plan.clone(),
    };
    let world = crate::supervise::World::new(world_args, world, gate);
    let mut supervisor = crate::supervise::Supervisor::new(ctx, world, agents, sup.faults.clone());
    let outcome = supervisor.pump(sink);
    supervisor.send_stop();
    supervisor.end();
    let _ = dir.write_json("pids.json", &supervisor.pids);
    let logs: Vec<PathBuf> = (0..n)
        .map(|d| supervisor.agent_log(d).to_path_buf())
        .collect();
    let problems = supervisor
        .watch
        .problems(&plan, &supervisor.exits(), &dir.path, &logs);
    // The SDKs the user agents announced in their logs (the first incarnation's of each
    // drone, then a restarted one's).
    let users = plan.user_agents(n);
    for (code, user) in info.agents.iter_mut().zip(&users) {
        let logs = user.drones.iter().flat_map(|&d| {
            [
                dir.file(&format!("logs/agent-{d}.log")),
                supervisor.agent_log(d as usize).to_path_buf(),
            ]
        });
        crate::provenance::user_code::read_sdk(code, logs);
    }
    if !info.agents.is_empty() {
        let _ = dir.write_json("run.json", &info);
    }
    let _ = dir.write_json(
        "supervision.json",
        &serde_json::json!({
            "longest_tick_gap_s": supervisor.gaps.longest_gap_s,
            "longest_tick_gap_ends_at_tick": supervisor.gaps.longest_gap_tick,
            "longest_world_restart_s": supervisor.gaps.longest_restart_s,
            "faults": sup.faults.iter().map(|f| f.to_string()).collect::<Vec<_>>(),
            "realtime_hz": sup.realtime_hz,
            "agent_problems": problems,
        }),
    );
    drop(supervisor);
    drop(ports);
    outcome.map(|()| (info, problems))
}

/// Writes the remote drones' tokens (their local links' session tokens, which the remote
/// agents must say HELLO with) into the run folder and tells the user what to run on the
/// other host.
fn announce_remote(
    remote: &crate::plan::remote::RemotePlan,
    dir: &RunDir,
    agents: &[Spawned],
    wait_s: f64,
) -> Result<(), RunError> {
    let tokens: Vec<_> = remote
        .drones
        .iter()
        .map(|&d| (d, agents[d as usize].token))
        .collect();
    let path = dir.file(crate::plan::remote::TOKENS_FILE);
    crate::token_file::write_tokens(&path, &tokens).map_err(|e| RunError::Folder {
        path: path.clone(),
        source: std::io::Error::other(e.to_string()),
    })?;
    // stderr: a `--json` summary on stdout stays parseable.
    eprintln!(
        "swarm: drones {} wait for their agents on another host (within {wait_s:.0} s): copy {} there and run\n  {}",
        remote.range_text(),
        path.display(),
        remote.agents_command(&dir.run_id)
    );
    Ok(())
}
