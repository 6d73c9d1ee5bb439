//! `swarm world`: the ground-truth process. Creates every channel, waits for the agents,
//! then runs the tick protocol (DESIGN §2) over iceoryx2 and reports each tick to the
//! orchestrator. The only module of the crate that does I/O.
mod args;
mod board_wait;
mod connect;
mod intruders;
mod lineage;
mod map;
mod ports;
mod priority;
mod realtime;
mod remote;
mod scan;
mod tick;
mod wait;
mod wake_set;

use std::sync::Arc;
use std::time::Duration;

use iceoryx2::port::update_connections::UpdateConnections;
use iceoryx2::prelude::*;

use crate::engine::Engine;
use crate::protocol::{codec, ReportBody, TickReport, REPORT_FAILED, REPORT_READY};
use crate::scenario::{self, Scenario};

use crate::IpcContext;
pub use args::WorldArgs;
pub use connect::AgentRoster;
pub use ports::{control_service, report_service, DronePorts, RunPorts};
pub use priority::FILE as PRIORITIES_FILE;

/// Why the world could not run.
#[derive(Debug, thiserror::Error)]
pub enum WorldError {
    /// The scenario file could not be loaded.
    #[error(transparent)]
    Scenario(#[from] scenario::ScenarioError),
    /// An iceoryx2 operation failed.
    #[error(transparent)]
    Ipc(#[from] crate::IpcError),
    /// Not every agent attached in time.
    #[error("agents of drones {missing:?} did not attach within {waited_s:.1} s (see their logs in the run folder's logs/)")]
    ConnectTimeout {
        /// Drones without a verified agent.
        missing: Vec<u32>,
        /// How long the world waited.
        waited_s: f64,
    },
    /// A paced world's orchestrator did not answer a barrier.
    #[error("the orchestrator gave no go for tick {tick} within {waited_s:.0} s")]
    NoGo {
        /// The tick waiting at the barrier.
        tick: u64,
        /// How long the world waited.
        waited_s: f64,
    },
    /// A body could not be encoded.
    #[error(transparent)]
    Codec(#[from] codec::CodecError),
    /// The checkpoint to resume from could not be used.
    #[error("cannot resume from {path}: {detail}")]
    Resume {
        /// The checkpoint file.
        path: String,
        /// What is wrong.
        detail: String,
    },
    /// The arguments line on stdin is not a [`WorldArgs`] (a `swarm world` started by
    /// hand, or by an orchestrator of another build).
    #[error("bad world arguments on stdin: {detail} (`swarm world` is started by `swarm run`)")]
    BadArgs {
        /// What is wrong.
        detail: String,
    },
}

/// The run's ports. A restarted world retries for a while, cleaning dead nodes between
/// tries: another process cleaning the dead world's node at the same moment (iceoryx2 0.10
/// lets only one cleaner in) can leave its ports counted a little longer. A slot a live
/// process holds stays taken, and the world then fails naming it.
fn create_run_ports(
    node: &Node<ipc::Service>,
    n: usize,
    args: &WorldArgs,
) -> Result<RunPorts, WorldError> {
    let resume = args.resume.is_some();
    let deadline = std::time::Instant::now() + Duration::from_secs(3);
    loop {
        match RunPorts::create(node, n, args.record_frames, args.token) {
            Ok(run) => return Ok(run),
            Err(e) if resume && std::time::Instant::now() < deadline => {
                tracing::debug!("run ports not ready yet ({e}); cleaning dead nodes and retrying");
                let _ = node.try_cleanup_dead_nodes();
                std::thread::sleep(Duration::from_millis(20));
            }
            Err(e) => return Err(e),
        }
    }
}

/// Where drone `i`'s files are, seen from the world.
fn drone_layout(args: &WorldArgs, i: u32) -> Result<crate::protocol::DroneLayout, WorldError> {
    let confined = args.confined && !args.remote_drones.contains(&i);
    Ok(
        crate::protocol::DroneLayout::world(&args.run_id, i, confined)
            .ipc_for(i, "lay out the drone's folder")?,
    )
}

/// The drones' layouts (in drone order).
fn drone_layouts(
    args: &WorldArgs,
    n: usize,
) -> Result<Vec<crate::protocol::DroneLayout>, WorldError> {
    (0..n as u32).map(|i| drone_layout(args, i)).collect()
}

/// While creating the drones' services, the maps already out are refreshed after every
/// this many drones (an agent started meanwhile waits that long for its map).
const MAP_REFRESH_EVERY: usize = 8;

/// Creates (or, resumed, opens) every drone's node and services and the world's ports on
/// them, each in the drone's own folder, and publishes each drone's map. After drone i's,
/// its [`drone_ready_marker`](crate::protocol::drone_ready_marker) exists: the orchestrator
/// starts agent i then, while the next drones' services are made.
fn create_drones(args: &WorldArgs, scenario: &Scenario, n: usize) -> Result<Drones, WorldError> {
    let started = std::time::Instant::now();
    let resume = args.resume.is_some();
    let mut ports = Vec::with_capacity(n);
    let mut listeners = Vec::with_capacity(n);
    for i in 0..n as u32 {
        let slots = remote::port_slots(&args.remote_drones, i);
        let (drone, listener) =
            DronePorts::create(&args.run_id, drone_layout(args, i)?, i, resume, slots)?;
        drone
            .map
            .publish(&crate::scenario::drone_map(scenario, &args.run_id, i))?;
        let marker = crate::protocol::drone_ready_marker(&args.run_id, i);
        std::fs::File::create(&marker).ipc_for(i, "mark the drone's services ready")?;
        ports.push(drone);
        listeners.push(listener);
        // The agents of the drones made so far subscribe their maps meanwhile; the history
        // reaches them only at a connection update (cheap when nobody new subscribed).
        if ports.len() % MAP_REFRESH_EVERY == 0 {
            ports::refresh_all(&ports);
        }
    }
    tracing::info!(
        ms = started.elapsed().as_millis() as u64,
        resume,
        "drone services ready"
    );
    Ok((ports, listeners))
}

/// Every drone's ports and, apart, the world's wake listener of each (in drone order).
type Drones = (
    Vec<DronePorts>,
    Vec<iceoryx2::port::listener::Listener<crate::drone::Drone>>,
);

/// Runs the world until the run ends; reports failures to the orchestrator before returning.
pub fn run(args: &WorldArgs) -> Result<(), WorldError> {
    let scenario = Arc::new(scenario::load(
        &args.run_dir.join("scenario.toml"),
        &scenario::Overrides::default(),
    )?);
    let config = crate::protocol::run_config(&args.run_id).ipc("run config")?;
    let node = NodeBuilder::new()
        .name(&NodeName::new("world").ipc("node name")?)
        .config(&config)
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<ipc::Service>()
        .ipc("create world node")?;
    let n = scenario.drones();
    let mut run = create_run_ports(&node, n, args)?;
    // Before any agent starts (a restarted world opens the boards its agents hold).
    let board = drone_layouts(args, n)
        .map_err(|e| std::io::Error::other(e.to_string()))
        .and_then(|layouts| crate::protocol::board::WorldBoard::create(&args.run_id, &layouts));
    run.board = match board {
        Ok(board) => Some(board),
        Err(e) => {
            tracing::warn!("no tick board ({e}); every agent waits on the iceoryx2 events");
            None
        }
    };
    // We hold the single control subscriber slot now: the orchestrator may talk to us. A
    // fresh world says so before it makes the drones' services: the orchestrator starts
    // agent i once drone i's marker exists (its services and map are out), so the agents
    // start on the other core while the world makes the rest, and none polls for a
    // service that is not there yet. A resumed world opens them later (its agents live).
    run.send_report(
        TickReport {
            kind: crate::protocol::REPORT_LISTENING,
            ..TickReport::default()
        },
        &codec::encode("report", &ReportBody::Listening)?,
    )?;
    let early = if args.resume.is_none() {
        match create_drones(args, &scenario, n) {
            Ok(d) => Some(d),
            Err(e) => {
                report_failure(&run, &e);
                return Err(e);
            }
        }
    } else {
        None
    };
    let result = fly(&node, &run, scenario, args, early);
    if let Err(e) = &result {
        report_failure(&run, e);
    }
    result
}

/// Tells the orchestrator why the world fails (best effort: the world exits anyway).
fn report_failure(run: &RunPorts, e: &WorldError) {
    let Ok(body) = codec::encode("report", &ReportBody::Failed(e.to_string())) else {
        return;
    };
    let header = TickReport {
        kind: REPORT_FAILED,
        ..TickReport::default()
    };
    let _ = run.send_report(header, &body);
}

/// The flight in phases: start (ports, map, engine, agents), the tick loop
/// ([`tick::Flight::tick`]), the end (stop frames, DONE).
fn fly(
    node: &Node<ipc::Service>,
    run: &RunPorts,
    scenario: Arc<Scenario>,
    args: &WorldArgs,
    early: Option<Drones>,
) -> Result<(), WorldError> {
    let (mut flight, listeners) = start(node, run, scenario, args, early)?;
    let waitset = WaitSetBuilder::new()
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<crate::drone::Drone>()
        .ipc("create waitset")?;
    let wakes = wake_set::WakeSet::attach(&waitset, &listeners)?;
    while !flight.engine.is_finished() && !flight.roster.stop_requested {
        if !flight.tick(&wakes)? {
            break;
        }
    }
    flight.end()
}

/// The start phase: drone ports, the map, the engine (fresh or from the checkpoint), the
/// agents' admission, READY.
fn start<'a>(
    node: &'a Node<ipc::Service>,
    run: &'a RunPorts,
    scenario: Arc<Scenario>,
    args: &'a WorldArgs,
    early: Option<Drones>,
) -> Result<
    (
        tick::Flight<'a>,
        Vec<iceoryx2::port::listener::Listener<crate::drone::Drone>>,
    ),
    WorldError,
> {
    let n = scenario.drones();
    let resume = args.resume.is_some();
    let started = std::time::Instant::now();
    let (drones, listeners) = match early {
        Some(d) => d,
        None => create_drones(args, &scenario, n)?,
    };

    let mut engine = match &args.resume {
        None => Engine::new(scenario.clone(), args.record_frames),
        Some(path) => {
            let resume_err = |detail: String| WorldError::Resume {
                path: path.display().to_string(),
                detail,
            };
            let bytes = std::fs::read(path).map_err(|e| resume_err(e.to_string()))?;
            Engine::from_checkpoint(scenario.clone(), &bytes, args.record_frames)
                .map_err(|e| resume_err(e.to_string()))?
        }
    };
    if !resume {
        engine.set_sensor_faults(args.sensor_faults.clone());
    }
    let loss_timeout = Duration::from_secs_f64(scenario.run.loss_timeout_s);
    let mut roster = AgentRoster::new(n, args.token);
    let mut events = Vec::new();
    // A resumed world waits for the drones still flying in the checkpoint; agents that died
    // with the old world are given up after the loss timeout (their drones are lost).
    let required: Vec<bool> = (0..n).map(|i| engine.expects_command(i)).collect();
    let admission = connect::Admission {
        required: &required,
        timeout: Duration::from_secs_f64(args.connect_timeout_s),
        give_up: resume.then_some(loss_timeout.max(Duration::from_secs(1))),
    };
    let gave_up = connect::wait_for_agents(&drones, run, &mut roster, &admission, &mut events)?;
    for e in events {
        engine.push_event(e);
    }
    tracing::info!(
        ms = started.elapsed().as_millis() as u64,
        fds = tick::open_descriptors(),
        "agents attached"
    );
    // A resumed world declares a drone whose agent is gone lost where the dead world would
    // have: in the first tick, after its frames (see `lose_after_frames`).
    let mut lose_after_frames = Vec::new();
    for i in gave_up {
        let why = if roster.gone[i] && resume {
            "agent process died"
        } else if roster.gone[i] {
            "agent process exited before the run started"
        } else {
            "agent did not reattach to the restarted world"
        };
        if resume {
            lose_after_frames.push((i, why));
        } else {
            engine.mark_lost(i, why);
        }
    }
    // Publishers connect to new subscribers lazily; connect now so the first frames land.
    for d in &drones {
        d.sense
            .update_connections()
            .ipc("connect sense publisher")?;
    }
    let ready = TickReport {
        kind: REPORT_READY,
        tick: engine.tick(),
        live: engine.state().live(),
        ..TickReport::default()
    };
    run.send_report(ready, &codec::encode("report", &ReportBody::Ready)?)?;
    let flight = tick::Flight::new(node, run, args, drones, engine, roster, lose_after_frames);
    Ok((flight, listeners))
}

/// Re-admits lost drones whose new agent (pid from the orchestrator) is attached and owns
/// its ports: the drone flies under commands again from this tick.
fn reattach(
    run: &RunPorts,
    drones: &[DronePorts],
    roster: &mut AgentRoster,
    restoring: &mut [bool],
    engine: &mut Engine,
    waiter: &mut wait::CommandWaiter,
) {
    // A lost drone's slots are free for anyone: whoever says HELLO or commands there
    // without the drone's token is recorded (once) and never admitted.
    for (i, ports) in drones.iter().enumerate() {
        if engine.state().status[i] == crate::protocol::DRONE_LOST
            && ports.cmd.has_samples().unwrap_or(false)
        {
            if let Err(detail) = connect::read_hellos(ports, i, roster) {
                let holder = ports.cmd_publisher_node();
                let key = format!("drone/{i}/{}", connect::node_text(holder.as_ref()));
                roster.intruders.record(key, i as u32, detail);
            }
        }
    }
    if !restoring.iter().any(|&r| r) {
        return;
    }
    for i in 0..restoring.len() {
        if !restoring[i] {
            continue;
        }
        // The dead agent's ports hold the slots until its node is cleaned up.
        let _ = drones[i].node.try_cleanup_dead_nodes();
        if engine.state().status[i] != crate::protocol::DRONE_LOST {
            restoring[i] = false;
            continue;
        }
        // The new agent says HELLO only once it has read its map, which reaches it through
        // the history at the map publisher's next connection update: update now, so a paced
        // run's restore wait (tick.rs, barrier) sees the HELLO within the wait whatever the
        // agent's start time. `map::refresh` updates only when the subscriber count changed,
        // which a dead subscriber replaced between two looks hides.
        // A lost drone's map goes only to a subscriber of the process the orchestrator
        // started for it (or a descendant): nobody else gets the drone's start and goal.
        let expected = roster.expected_pid[i];
        let released = expected != 0
            && drones[i].map.release_to(|ids| {
                let pids = connect::agent_node_pids(ids, expected);
                ids.iter().all(|id| {
                    pids.get(id)
                        .is_some_and(|&p| lineage::is_self_or_descendant(p, expected))
                })
            });
        if !released {
            continue;
        }
        drones[i].map.update();
        match connect::try_reattach(run, &drones[i], i, roster) {
            // The new agent waits for the map before it answers frames: re-admit it only
            // once it subscribed the map (history reaches it at the update below).
            Ok(true) if !drones[i].map.subscribed_by(&drones[i].agent_node_ids()) => {}
            Ok(true) => {
                restoring[i] = false;
                waiter.refresh(drones, i);
                let _ = drones[i].sense.update_connections();
                drones[i].map.update();
                while let Ok(Some(_)) = drones[i].cmd.receive() {}
                engine.mark_restored(i, roster.expected_pid[i]);
                roster.admit(i);
                tracing::info!(drone = i, pid = roster.expected_pid[i], "agent re-attached");
            }
            Ok(false) => {}
            Err(detail) => {
                let holder = drones[i].cmd_publisher_node();
                let key = format!("drone/{i}/{}", connect::node_text(holder.as_ref()));
                roster.intruders.record(key, i as u32, detail);
            }
        }
    }
}
