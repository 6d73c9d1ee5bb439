//! `swarm run`: one run, multi-process (world + N agent processes over iceoryx2) or
//! in-process, into a run folder; returns the metrics.
use std::path::PathBuf;
use std::sync::Arc;
use std::time::{Duration, Instant};

use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::port::update_connections::UpdateConnections;
use iceoryx2::prelude::*;
use swarm_world::node::{control_service, report_service};
use swarm_world::protocol::{self, codec, Control, TickReport, CONTROL_AGENT_PID};
use swarm_world::scenario::Scenario;

use crate::cleanup;
use crate::metrics::Metrics;
use crate::rundir::{RunDir, RunInfo};
use crate::sink::{SinkError, SinkOptions, TickSink};
use crate::spawn::{self, Spawned};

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

/// What a run does beyond flying: the fault plan, realtime mode, fixture agents. The
/// default is a plain lockstep run.
#[derive(Debug, Clone, Default)]
pub struct Supervision {
    /// The fault plan (process faults are executed by the orchestrator, sensor faults by
    /// the world's engine).
    pub faults: Vec<crate::faults::Fault>,
    /// Realtime mode at this rate (Hz); None = lockstep.
    pub realtime_hz: Option<f64>,
    /// Who runs each drone's agent (default: the built-in `swarm agent` for every drone).
    pub agents: crate::agents::AgentPlan,
    /// Drones whose agents attach from another host (their launchers are local links).
    pub remote: Option<crate::remote::RemotePlan>,
    /// The agent sandbox (docs/isolation.md).
    pub sandbox: crate::sandbox::SandboxOptions,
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

/// Why a run failed.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// The run folder could not be written.
    #[error("cannot write the run folder {path}: {source}")]
    Folder {
        /// Folder.
        path: PathBuf,
        /// Cause.
        #[source]
        source: std::io::Error,
    },
    /// The run folder is refused (busy, unwritable).
    #[error(transparent)]
    Dir(#[from] crate::rundir::RunDirError),
    /// The per-user iceoryx2 runs root is refused (not ours, not 0700, a symlink).
    #[error(transparent)]
    Root(#[from] cleanup::RootError),
    /// A process could not be started.
    #[error("cannot start {role} ({exe}): {source}")]
    Spawn {
        /// Role.
        role: String,
        /// Executable.
        exe: PathBuf,
        /// Cause.
        #[source]
        source: std::io::Error,
    },
    /// iceoryx2 failed in the orchestrator.
    #[error(transparent)]
    Ipc(#[from] swarm_world::IpcError),
    /// The run's services could not be opened.
    #[error("cannot open the run's services: {0}")]
    Services(#[source] Box<swarm_world::node::WorldError>),
    /// The world reported a failure.
    #[error("the world failed: {0} (see {1})")]
    World(String, String),
    /// The world exited before the run ended.
    #[error("the world exited ({status}) before the run ended (see {log})")]
    WorldExited {
        /// Exit status.
        status: String,
        /// The log of the world incarnation that exited.
        log: String,
    },
    /// Every agent exited before the run started (the first one is named).
    #[error("every agent exited before the run started; {role} {detail}")]
    AgentExited {
        /// Role.
        role: String,
        /// Its command, exit status and the last lines of its log.
        detail: String,
    },
    /// Writing outputs failed.
    #[error(transparent)]
    Sink(#[from] SinkError),
    /// A policy could not be built (in-process).
    #[error(transparent)]
    Policy(#[from] swarm_agent::PolicyError),
    /// A report could not be decoded.
    #[error(transparent)]
    Codec(#[from] codec::CodecError),
    /// The agent sandbox cannot be what `--isolation` asks.
    #[error(transparent)]
    Sandbox(#[from] crate::sandbox::SandboxError),
}

/// The log of world incarnation `restarts` (0 = the first world).
pub(crate) fn world_log(dir: &RunDir, restarts: u32) -> PathBuf {
    match restarts {
        0 => dir.file("logs/world.log"),
        n => dir.file(&format!("logs/world-restart{n}.log")),
    }
}

pub(crate) fn last_line(log: &std::path::Path) -> String {
    std::fs::read_to_string(log)
        .ok()
        .and_then(|t| {
            t.lines()
                .rev()
                .find(|l| !l.trim().is_empty())
                .map(str::to_string)
        })
        .unwrap_or_else(|| format!("no output (see {})", log.display()))
}

pub(crate) fn ipc(op: &'static str, e: impl std::error::Error + Send + Sync + 'static) -> RunError {
    RunError::Ipc(swarm_world::IpcError::new(op, e))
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
        let info = run_info(&dir, &scenario, "in-process", None, vec![]);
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

fn run_info(
    dir: &RunDir,
    s: &Scenario,
    mode: &str,
    world: Option<u32>,
    agents: Vec<u32>,
) -> RunInfo {
    RunInfo {
        run_id: dir.run_id.clone(),
        mode: mode.to_string(),
        scenario: s.name.clone(),
        policy: s.policy.name.clone(),
        drones: s.drones(),
        seed: s.seed,
        orchestrator_pid: std::process::id(),
        world_pid: world,
        agent_pids: agents,
        isolation: None,
    }
}

/// iceoryx2 creates the run's node counter (`<prefix>…global_mgmt` in /dev/shm, made by
/// the orchestrator's node, the run's first) with mode 0666; every process of the run has
/// the orchestrator's uid, so 0600 is enough and no other user can write it.
fn restrict_node_counter(run_id: &str) {
    use std::os::unix::fs::PermissionsExt;
    let prefix = protocol::run_prefix(run_id);
    for entry in std::fs::read_dir("/dev/shm")
        .into_iter()
        .flatten()
        .flatten()
    {
        let name = entry.file_name();
        let name = name.to_string_lossy();
        if name.starts_with(&prefix) && name.ends_with(".global_mgmt") {
            let _ = std::fs::set_permissions(entry.path(), std::fs::Permissions::from_mode(0o600));
        }
    }
}

pub(crate) struct OrchestratorPorts {
    _control_service:
        iceoryx2::service::port_factory::publish_subscribe::PortFactory<ipc::Service, Control, ()>,
    pub(crate) control: Publisher<ipc::Service, Control, ()>,
    pub(crate) report: Subscriber<ipc::Service, [u8], TickReport>,
    pub(crate) node: Node<ipc::Service>,
}

fn open_ports(run_id: &str) -> Result<OrchestratorPorts, RunError> {
    let config = protocol::run_config(run_id).map_err(|e| ipc("run config", e))?;
    let node = NodeBuilder::new()
        .name(&NodeName::new("orchestrator").map_err(|e| ipc("node name", e))?)
        .config(&config)
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<ipc::Service>()
        .map_err(|e| ipc("create orchestrator node", e))?;
    let world_err = |e| RunError::Services(Box::new(e));
    let control_service = control_service(&node).map_err(world_err)?;
    let control = control_service
        .publisher_builder()
        .create()
        .map_err(|e| ipc("control publisher", e))?;
    let report = report_service(&node)
        .map_err(world_err)?
        .subscriber_builder()
        .create()
        .map_err(|e| ipc("report subscriber", e))?;
    Ok(OrchestratorPorts {
        _control_service: control_service,
        control,
        report,
        node,
    })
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
    let (agent_sandbox, isolation) = crate::sandbox::prepare(&exe, &sup.sandbox)?;
    let mut plan = sup.agents.clone();
    plan.sandbox = agent_sandbox;
    let ports = open_ports(&dir.run_id)?;
    restrict_node_counter(&dir.run_id);
    let spawn_role = |exe: &PathBuf, role: String, args: Vec<String>| {
        spawn::spawn(exe, &args, &role, &dir.file(&format!("logs/{role}.log"))).map_err(|source| {
            RunError::Spawn {
                role: role.clone(),
                exe: exe.clone(),
                source,
            }
        })
    };
    let n = scenario.drones();
    let connect_timeout_s = 30.0 + 0.05 * n as f64 + sup.remote.as_ref().map_or(0.0, |r| r.wait_s);
    let mut world_args = vec![
        "world".to_string(),
        "--run".into(),
        dir.run_id.clone(),
        "--run-dir".into(),
        dir.path.to_string_lossy().to_string(),
        "--connect-timeout-s".into(),
        format!("{connect_timeout_s}"),
    ];
    if opts.record_frames {
        world_args.push("--record-frames".into());
    }
    for f in &sup.faults {
        if let Some(s) = f.sensor() {
            world_args.push("--sensor-fault".into());
            world_args.push(s.spec());
        }
    }
    if sup.faults.iter().any(crate::faults::Fault::is_process) {
        world_args.push("--paced".into());
    }
    if let Some(remote) = &sup.remote {
        world_args.push("--remote-drones".into());
        let ids: Vec<String> = remote.drones.iter().map(u32::to_string).collect();
        world_args.push(ids.join(","));
    }
    if plan.sandbox.as_ref().is_some_and(|s| s.confined()) {
        world_args.push("--confined".into());
    }
    if let Some(hz) = sup.realtime_hz {
        world_args.push("--realtime-hz".into());
        world_args.push(format!("{hz}"));
    }
    let mut world = spawn_role(&exe, "world".into(), world_args.clone())?;
    let mut gate = crate::gate::ReportGate::default();
    wait_for_control(
        &ports,
        &mut world,
        &world_log(dir, 0),
        connect_timeout_s,
        &mut gate,
    )?;
    let _ = ports.control.update_connections();
    let mut agents: Vec<Spawned> = Vec::with_capacity(n);
    for i in 0..n {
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
        ports
            .control
            .send_copy(control)
            .map_err(|e| ipc("send agent pid", e))?;
        agents.push(agent);
    }
    if let Some(remote) = &sup.remote {
        announce_remote(remote, dir, &agents, connect_timeout_s)?;
    }
    let mut info = run_info(
        dir,
        scenario,
        "multi-process",
        Some(world.pid()),
        agents.iter().map(Spawned::pid).collect(),
    );
    info.isolation = Some(isolation);
    dir.write_json("run.json", &info)
        .map_err(|source| RunError::Folder {
            path: dir.path.clone(),
            source,
        })?;
    let mut supervisor = crate::supervise::Supervisor::new(
        exe.clone(),
        dir,
        scenario.clone(),
        &ports,
        world_args,
        world,
        agents,
        plan.clone(),
        sup.faults.clone(),
        connect_timeout_s,
        gate,
    );
    let outcome = supervisor.pump(sink);
    supervisor.send_stop();
    supervisor.end();
    let _ = dir.write_json("pids.json", &supervisor.pids);
    let logs: Vec<PathBuf> = (0..n)
        .map(|d| supervisor.agent_log(d).to_path_buf())
        .collect();
    let problems = supervisor
        .watch
        .problems(&plan, &supervisor.exits, &dir.path, &logs);
    let _ = dir.write_json(
        "supervision.json",
        &serde_json::json!({
            "longest_tick_gap_s": supervisor.longest_gap_s,
            "longest_tick_gap_ends_at_tick": supervisor.longest_gap_tick,
            "longest_world_restart_s": supervisor.longest_restart_s,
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
    remote: &crate::remote::RemotePlan,
    dir: &RunDir,
    agents: &[Spawned],
    wait_s: f64,
) -> Result<(), RunError> {
    let tokens: Vec<_> = remote
        .drones
        .iter()
        .map(|&d| (d, agents[d as usize].token))
        .collect();
    let path = dir.file(crate::remote::TOKENS_FILE);
    crate::remote::write_tokens(&path, &tokens).map_err(|e| RunError::Folder {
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

/// Waits until the (new) world reports, with its session token, that it holds the single
/// control subscriber slot: control messages have no history, and none may reach anyone
/// but that world. Reports without the token are dropped (and recorded by `gate`).
pub(crate) fn wait_for_control(
    ports: &OrchestratorPorts,
    world: &mut Spawned,
    log: &std::path::Path,
    connect_timeout_s: f64,
    gate: &mut crate::gate::ReportGate,
) -> Result<(), RunError> {
    let deadline = Instant::now() + Duration::from_secs_f64(connect_timeout_s);
    loop {
        while let Some(sample) = ports
            .report
            .receive()
            .map_err(|e| ipc("receive report", e))?
        {
            let publisher = format!("{:?}", sample.header().publisher_id());
            if gate.admit(sample.user_header(), publisher, world.token)
                && sample.user_header().kind == protocol::REPORT_LISTENING
            {
                return Ok(());
            }
        }
        if let Ok(Some(status)) = world.child.try_wait() {
            // A world that fails this early has no report channel yet: its log's last line
            // (its `swarm: error: …`) names the cause.
            return Err(RunError::WorldExited {
                status: format!("{status}: {}", last_line(log)),
                log: log.display().to_string(),
            });
        }
        if Instant::now() > deadline {
            return Err(RunError::World(
                "did not open its control channel".into(),
                log.display().to_string(),
            ));
        }
        std::thread::sleep(Duration::from_millis(1));
    }
}
