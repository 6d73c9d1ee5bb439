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
use swarm_world::protocol::{
    self, codec, Control, ReportBody, TickReport, CONTROL_AGENT_PID, CONTROL_STOP,
};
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
    #[error("iceoryx2: {what} failed: {detail}")]
    Ipc {
        /// What.
        what: String,
        /// Detail.
        detail: String,
    },
    /// The world reported a failure.
    #[error("the world failed: {0} (see {1}/logs/world.log)")]
    World(String, String),
    /// The world exited before the run ended.
    #[error("the world exited ({status}) before the run ended (see {dir}/logs/world.log)")]
    WorldExited {
        /// Exit status.
        status: String,
        /// Run folder.
        dir: String,
    },
    /// An agent exited before the run started.
    #[error("{role} exited ({status}) before the run started: {last_line}")]
    AgentExited {
        /// Role.
        role: String,
        /// Exit status.
        status: String,
        /// Last line of its log.
        last_line: String,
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
}

fn last_line(log: &std::path::Path) -> String {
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

fn ipc(what: &str, e: impl std::fmt::Debug) -> RunError {
    RunError::Ipc {
        what: what.to_string(),
        detail: format!("{e:?}"),
    }
}

/// Runs `scenario` per `opts`.
pub fn run(scenario: Scenario, opts: &RunOptions) -> Result<RunOutcome, RunError> {
    let scenario = Arc::new(scenario);
    let folder_err = |path: PathBuf| move |source| RunError::Folder { path, source };
    let dir = RunDir::create(opts.out.as_deref(), &scenario).map_err(folder_err(
        opts.out.clone().unwrap_or_else(|| PathBuf::from("runs")),
    ))?;
    let started = Instant::now();
    let mut sink = TickSink::new(&dir, &scenario, opts.sink)?;
    let info = if opts.in_process {
        let info = run_info(&dir, &scenario, "in-process", None, vec![]);
        dir.write_json("run.json", &info)
            .map_err(folder_err(dir.path.clone()))?;
        crate::inprocess::fly(scenario.clone(), opts.record_frames, |r| sink.tick(r))??;
        info
    } else {
        multi_process(&scenario, &dir, opts, &mut sink)?
    };
    let _ = info;
    let metrics = sink.finish()?;
    crate::rundir::write_metrics(&dir, &metrics).map_err(folder_err(dir.path.clone()))?;
    Ok(RunOutcome {
        dir,
        metrics,
        wall_s: started.elapsed().as_secs_f64(),
    })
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
    }
}

struct OrchestratorPorts {
    control_service:
        iceoryx2::service::port_factory::publish_subscribe::PortFactory<ipc::Service, Control, ()>,
    control: Publisher<ipc::Service, Control, ()>,
    report: Subscriber<ipc::Service, [u8], TickReport>,
    _node: Node<ipc::Service>,
}

fn open_ports(run_id: &str) -> Result<OrchestratorPorts, RunError> {
    let config = protocol::run_config(run_id).map_err(|e| ipc("run config", e))?;
    let node = NodeBuilder::new()
        .name(&NodeName::new("orchestrator").map_err(|e| ipc("node name", e))?)
        .config(&config)
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<ipc::Service>()
        .map_err(|e| ipc("create orchestrator node", e))?;
    let world_err = |e: swarm_world::node::WorldError| RunError::Ipc {
        what: "open run services".into(),
        detail: e.to_string(),
    };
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
        control_service,
        control,
        report,
        _node: node,
    })
}

fn multi_process(
    scenario: &Arc<Scenario>,
    dir: &RunDir,
    opts: &RunOptions,
    sink: &mut TickSink,
) -> Result<RunInfo, RunError> {
    spawn::raise_fd_limit();
    cleanup::remove_stale_runs();
    cleanup::claim(&dir.run_id).map_err(|source| RunError::Folder {
        path: swarm_world::protocol::run_root(&dir.run_id),
        source,
    })?;
    let result = fly_processes(scenario, dir, opts, sink);
    // Every process of the run has ended here (fly_processes reaps them), so removing what
    // iceoryx2 left (e.g. the per-prefix node counter) cannot hurt a live node.
    cleanup::remove_run_files(&dir.run_id);
    result
}

fn fly_processes(
    scenario: &Arc<Scenario>,
    dir: &RunDir,
    opts: &RunOptions,
    sink: &mut TickSink,
) -> Result<RunInfo, RunError> {
    let exe = std::env::current_exe().map_err(|source| RunError::Spawn {
        role: "swarm".into(),
        exe: PathBuf::from("swarm"),
        source,
    })?;
    let ports = open_ports(&dir.run_id)?;
    let spawn_role = |role: String, args: Vec<String>| {
        spawn::spawn(&exe, &args, &role, &dir.file(&format!("logs/{role}.log"))).map_err(|source| {
            RunError::Spawn {
                role: role.clone(),
                exe: exe.clone(),
                source,
            }
        })
    };
    let n = scenario.drones();
    let connect_timeout_s = 30.0 + 0.05 * n as f64;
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
    let mut world = spawn_role("world".into(), world_args)?;
    // Control messages have no history: wait until the world listens before sending any.
    let deadline = Instant::now() + Duration::from_secs_f64(connect_timeout_s);
    while ports
        .control_service
        .dynamic_config()
        .number_of_subscribers()
        == 0
    {
        if let Ok(Some(status)) = world.child.try_wait() {
            return Err(RunError::WorldExited {
                status: status.to_string(),
                dir: dir.path.display().to_string(),
            });
        }
        if Instant::now() > deadline {
            return Err(RunError::World(
                "did not open its control channel".into(),
                dir.path.display().to_string(),
            ));
        }
        std::thread::sleep(Duration::from_millis(1));
    }
    let _ = ports.control.update_connections();
    let mut agents: Vec<Spawned> = Vec::with_capacity(n);
    for i in 0..n {
        let agent = spawn_role(
            format!("agent-{i}"),
            vec![
                "agent".into(),
                "--run".into(),
                dir.run_id.clone(),
                "--id".into(),
                i.to_string(),
            ],
        )?;
        let control = Control {
            kind: CONTROL_AGENT_PID,
            drone: i as u32,
            pid: agent.pid(),
            _reserved: 0,
            tick: 0,
        };
        ports
            .control
            .send_copy(control)
            .map_err(|e| ipc("send agent pid", e))?;
        agents.push(agent);
    }
    let info = run_info(
        dir,
        scenario,
        "multi-process",
        Some(world.pid()),
        agents.iter().map(Spawned::pid).collect(),
    );
    dir.write_json("run.json", &info)
        .map_err(|source| RunError::Folder {
            path: dir.path.clone(),
            source,
        })?;
    let outcome = pump_reports(&ports, &mut world, &mut agents, dir, sink);
    let _ = ports.control.send_copy(Control {
        kind: CONTROL_STOP,
        ..Control::default()
    });
    world.end(Duration::from_secs(10));
    for a in &mut agents {
        a.end(Duration::from_secs(5));
    }
    drop(ports);
    outcome.map(|()| info)
}

/// Reads the world's reports until the run is done.
fn pump_reports(
    ports: &OrchestratorPorts,
    world: &mut Spawned,
    agents: &mut [Spawned],
    dir: &RunDir,
    sink: &mut TickSink,
) -> Result<(), RunError> {
    let mut world_exit: Option<String> = None;
    let mut ready = false;
    loop {
        let mut idle = true;
        while let Some(sample) = ports
            .report
            .receive()
            .map_err(|e| ipc("receive report", e))?
        {
            idle = false;
            let body: ReportBody = codec::decode("report", sample.payload())?;
            match body {
                ReportBody::Ready => ready = true,
                ReportBody::Checkpoint(_) => {}
                ReportBody::Tick(record) => sink.tick(&record)?,
                ReportBody::Done(_) => return Ok(()),
                ReportBody::Failed(msg) => {
                    return Err(RunError::World(msg, dir.path.display().to_string()))
                }
            }
        }
        if let Some(status) = world_exit.take() {
            return Err(RunError::WorldExited {
                status,
                dir: dir.path.display().to_string(),
            });
        }
        if idle && !ready {
            // An agent that fails at start (bad build, refused channel) ends the run at once
            // instead of after the world's connect timeout.
            for a in agents.iter_mut() {
                if let Ok(Some(status)) = a.child.try_wait() {
                    return Err(RunError::AgentExited {
                        role: a.name.clone(),
                        status: status.to_string(),
                        last_line: last_line(&dir.file(&format!("logs/{}.log", a.name))),
                    });
                }
            }
        }
        if idle {
            if let Ok(Some(status)) = world.child.try_wait() {
                // One more pass: reports sent just before the exit are still readable.
                world_exit = Some(status.to_string());
                continue;
            }
            std::thread::sleep(Duration::from_micros(500));
        }
    }
}
