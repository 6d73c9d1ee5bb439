//! The orchestrator's channel to the world: its node and ports, and the waits of a start
//! (the world's control subscriber, each drone's services).
use std::path::PathBuf;
use std::time::{Duration, Instant};

use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use swarm_world::node::{control_service, report_service};
use swarm_world::protocol::{self, Control, TickReport};

use crate::error::RunError;
use crate::rundir::RunDir;
use crate::spawn::Spawned;
use swarm_world::IpcContext;

/// Starts incarnation `restarts` of the world (`swarm world`, its arguments on stdin).
pub(crate) fn spawn_world(
    exe: &std::path::Path,
    dir: &RunDir,
    restarts: u32,
    args: &swarm_world::node::WorldArgs,
) -> Result<Spawned, RunError> {
    let line = args.to_line();
    let role_args = ["world".to_string()];
    let log = world_log(dir, restarts);
    crate::spawn::Launch::swarm(exe, &role_args, "world", &log)
        .input(&line)
        .spawn()
        .map_err(|source| RunError::Spawn {
            role: "world".into(),
            exe: exe.to_path_buf(),
            source,
        })
}

/// The log of world incarnation `restarts` (0 = the first world).
pub(crate) fn world_log(dir: &RunDir, restarts: u32) -> PathBuf {
    match restarts {
        0 => dir.file("logs/world.log"),
        n => dir.file(&format!("logs/world-restart{n}.log")),
    }
}

/// The last non-empty line of `log` (a failed process's `swarm: error: …`).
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

/// iceoryx2 creates the run's node counter (`<prefix>…global_mgmt` in /dev/shm, made by
/// the orchestrator's node, the run's first) with mode 0666; every process of the run has
/// the orchestrator's uid, so 0600 is enough and no other user can write it.
pub(crate) fn restrict_node_counter(run_id: &str) {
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

/// The orchestrator's ends of the run-wide services: control out, reports in.
pub(crate) struct OrchestratorPorts {
    _control_service:
        iceoryx2::service::port_factory::publish_subscribe::PortFactory<ipc::Service, Control, ()>,
    pub(crate) control: Publisher<ipc::Service, Control, ()>,
    pub(crate) report: Subscriber<ipc::Service, [u8], TickReport>,
    pub(crate) node: Node<ipc::Service>,
}

/// Creates the orchestrator's node (the run's first) and its control and report ports.
pub(crate) fn open_ports(run_id: &str) -> Result<OrchestratorPorts, RunError> {
    let config = protocol::run_config(run_id).ipc("run config")?;
    let node = NodeBuilder::new()
        .name(&NodeName::new("orchestrator").ipc("node name")?)
        .config(&config)
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<ipc::Service>()
        .ipc("create orchestrator node")?;
    let world_err = |e| RunError::Services(Box::new(e));
    let control_service = control_service(&node).map_err(world_err)?;
    let control = control_service
        .publisher_builder()
        .create()
        .ipc("control publisher")?;
    let report = report_service(&node)
        .map_err(world_err)?
        .subscriber_builder()
        .create()
        .ipc("report subscriber")?;
    Ok(OrchestratorPorts {
        _control_service: control_service,
        control,
        report,
        node,
    })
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
        while let Some(sample) = ports.report.receive().ipc("receive report")? {
            let publisher = format!("{:?}", sample.header().publisher_id());
            if gate.admit(sample.user_header(), publisher, world.token)
                && sample.user_header().kind == protocol::REPORT_LISTENING
            {
                return Ok(());
            }
        }
        still_starting(world, log, deadline, || {
            "did not open its control channel".into()
        })?;
        std::thread::sleep(Duration::from_millis(1));
    }
}

/// Waits until the world has made drone `drone`'s services and published its map (its
/// [`protocol::drone_ready_marker`] exists), so that the drone's first agent finds them at
/// once. Fails when the world exits first (its log's last line names why) or at `deadline`.
pub(crate) fn wait_for_drone(
    run_id: &str,
    drone: u32,
    world: &mut Spawned,
    log: &std::path::Path,
    deadline: Instant,
) -> Result<(), RunError> {
    let marker = protocol::drone_ready_marker(run_id, drone);
    let mut pause = Duration::from_micros(100);
    loop {
        if marker.exists() {
            return Ok(());
        }
        still_starting(world, log, deadline, || {
            format!("did not make drone {drone}'s services")
        })?;
        std::thread::sleep(pause);
        pause = (pause * 2).min(Duration::from_millis(2));
    }
}

/// Ok while the starting world lives and `deadline` has not passed. A world that fails
/// this early may have no report channel yet: its log's last line (its `swarm: error: …`)
/// names the cause.
fn still_starting(
    world: &mut Spawned,
    log: &std::path::Path,
    deadline: Instant,
    late: impl FnOnce() -> String,
) -> Result<(), RunError> {
    if let Ok(Some(status)) = world.child.try_wait() {
        return Err(RunError::WorldExited {
            status: format!("{status}: {}", last_line(log)),
            log: log.display().to_string(),
        });
    }
    if Instant::now() > deadline {
        return Err(RunError::World(late(), log.display().to_string()));
    }
    Ok(())
}
