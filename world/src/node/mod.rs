//! `swarm world`: the ground-truth process. Creates every channel, waits for the agents,
//! then runs the tick protocol (DESIGN §2) over iceoryx2 and reports each tick to the
//! orchestrator. The only module of the crate that does I/O.
mod connect;
mod ports;
mod wait;

use std::path::PathBuf;
use std::sync::Arc;
use std::time::Duration;

use iceoryx2::port::update_connections::UpdateConnections;
use iceoryx2::prelude::*;

use crate::clock::monotonic_ns;
use crate::engine::{Engine, Stamps};
use crate::protocol::{
    codec, MapMsg, ReportBody, TickReport, FRAME_STOP, REPORT_DONE, REPORT_FAILED, REPORT_READY,
    REPORT_TICK,
};
use crate::scenario::{self, Scenario};

pub use connect::AgentRoster;
pub use ports::{control_service, report_service, DronePorts, RunPorts};

/// Arguments of `swarm world`.
#[derive(Debug, Clone)]
pub struct WorldArgs {
    /// Run id (iceoryx2 prefix and root path).
    pub run_id: String,
    /// Run folder; `scenario.toml` in it is the resolved scenario.
    pub run_dir: PathBuf,
    /// Record every drone's sensed neighbours in the tick records.
    pub record_frames: bool,
    /// How long to wait for all agents to attach, seconds.
    pub connect_timeout_s: f64,
}

/// Why the world could not run.
#[derive(Debug, thiserror::Error)]
pub enum WorldError {
    /// The scenario file could not be loaded.
    #[error(transparent)]
    Scenario(#[from] scenario::ScenarioError),
    /// An iceoryx2 operation failed.
    #[error("iceoryx2: {what} failed: {detail}")]
    Ipc {
        /// The operation.
        what: String,
        /// iceoryx2's error.
        detail: String,
    },
    /// Not every agent attached in time.
    #[error("agents of drones {missing:?} did not attach within {waited_s:.1} s (see their logs in the run folder's logs/)")]
    ConnectTimeout {
        /// Drones without a verified agent.
        missing: Vec<u32>,
        /// How long the world waited.
        waited_s: f64,
    },
    /// A body could not be encoded.
    #[error(transparent)]
    Codec(#[from] codec::CodecError),
}

impl WorldError {
    fn ipc(what: impl Into<String>, e: impl std::fmt::Debug) -> Self {
        WorldError::Ipc {
            what: what.into(),
            detail: format!("{e:?}"),
        }
    }
}

/// Runs the world until the run ends; reports failures to the orchestrator before returning.
pub fn run(args: &WorldArgs) -> Result<(), WorldError> {
    let scenario = Arc::new(scenario::load(
        &args.run_dir.join("scenario.toml"),
        &scenario::Overrides::default(),
    )?);
    let config =
        crate::protocol::run_config(&args.run_id).map_err(|e| WorldError::ipc("run config", e))?;
    let node = NodeBuilder::new()
        .name(&NodeName::new("world").map_err(|e| WorldError::ipc("node name", e))?)
        .config(&config)
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<ipc::Service>()
        .map_err(|e| WorldError::ipc("create world node", e))?;
    let n = scenario.drones();
    let run = RunPorts::create(&node, n, args.record_frames)?;
    let result = fly(&node, &run, scenario, args);
    if let Err(e) = &result {
        let body = codec::encode("report", &ReportBody::Failed(e.to_string()))?;
        let header = TickReport {
            kind: REPORT_FAILED,
            ..TickReport::default()
        };
        let _ = run.send_report(header, &body);
    }
    result
}

fn fly(
    node: &Node<ipc::Service>,
    run: &RunPorts,
    scenario: Arc<Scenario>,
    args: &WorldArgs,
) -> Result<(), WorldError> {
    let n = scenario.drones();
    let drones = (0..n as u32)
        .map(|i| DronePorts::create(node, i))
        .collect::<Result<Vec<_>, _>>()?;
    let map = codec::encode(
        "map",
        &MapMsg {
            run_id: args.run_id.clone(),
            scenario: (*scenario).clone(),
        },
    )?;
    let sample = run
        .map
        .loan_slice_uninit(map.len())
        .map_err(|e| WorldError::ipc("loan map", e))?;
    sample
        .write_from_slice(&map)
        .send()
        .map_err(|e| WorldError::ipc("send map", e))?;

    let mut engine = Engine::new(scenario.clone(), args.record_frames);
    let mut roster = AgentRoster::new(n);
    let mut events = Vec::new();
    connect::wait_for_agents(
        node,
        &drones,
        run,
        &mut roster,
        Duration::from_secs_f64(args.connect_timeout_s),
        &mut events,
    )?;
    for e in events {
        engine.push_event(e);
    }
    // Publishers connect to new subscribers lazily; connect now so tick 0's frames land.
    for d in &drones {
        d.sense
            .update_connections()
            .map_err(|e| WorldError::ipc("connect sense publisher", e))?;
    }
    let ready = TickReport {
        kind: REPORT_READY,
        live: n as u32,
        ..TickReport::default()
    };
    run.send_report(ready, &codec::encode("report", &ReportBody::Ready)?)?;

    let waitset = WaitSetBuilder::new()
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<ipc::Service>()
        .map_err(|e| WorldError::ipc("create waitset", e))?;
    let guards = drones
        .iter()
        .enumerate()
        .map(|(i, d)| {
            waitset
                .attach_notification(&d.cmd_listener)
                .map_err(|e| WorldError::ipc(format!("attach drone {i} listener"), e))
        })
        .collect::<Result<Vec<_>, _>>()?;
    let mut waiter = wait::CommandWaiter::new(node, &drones, &guards);
    let loss_timeout = Duration::from_secs_f64(scenario.run.loss_timeout_s);
    let mut arrived = 0u32;
    let mut lost = 0u32;
    while !engine.is_finished() && !roster.stop_requested {
        connect::drain_control(run, &mut roster)?;
        let tick = engine.tick();
        engine.build_frames();
        let mut stamps = vec![Stamps::default(); n];
        let first_send_ns = monotonic_ns();
        for (i, ports) in drones.iter().enumerate() {
            if !engine.expects_command(i) {
                continue;
            }
            let frame = engine.frame_mut(i);
            frame.world_send_ns = monotonic_ns();
            stamps[i].world_send_ns = frame.world_send_ns;
            let frame = *engine.frame(i);
            ports
                .sense
                .send_copy(frame)
                .map_err(|e| WorldError::ipc(format!("send frame to drone {i}"), e))?;
            let _ = ports.sense_notifier.notify();
        }
        let expected: Vec<bool> = (0..n).map(|i| engine.expects_command(i)).collect();
        let outcome = waiter.collect(&waitset, node, &drones, tick, &expected, loss_timeout)?;
        let last_in_ns = monotonic_ns();
        for (i, reason) in &outcome.lost {
            engine.mark_lost(*i, reason);
            lost += 1;
        }
        for (i, c) in outcome.commands.iter().enumerate() {
            if let Some(c) = c {
                stamps[i].agent_receive_ns = c.agent_receive_ns;
                stamps[i].agent_done_ns = c.agent_done_ns;
                stamps[i].world_receive_ns = outcome.received_ns[i];
            }
        }
        let step_start = monotonic_ns();
        let (record, report) = engine.apply(&outcome.commands, &stamps, &outcome.rejections, 0);
        let world_step_ns = monotonic_ns() - step_start;
        let record = crate::protocol::TickRecord {
            world_step_ns,
            makespan_ns: last_in_ns.saturating_sub(first_send_ns),
            ..record
        };
        arrived += report.arrived;
        let header = TickReport {
            tick,
            kind: REPORT_TICK,
            live: report.live,
            arrived,
            lost,
            collisions_drone_drone: report.collisions_drone_drone,
            collisions_drone_obstacle: report.collisions_drone_obstacle,
            min_separation_m: report.min_separation_m,
            min_obstacle_clearance_m: report.min_obstacle_clearance_m,
            makespan_ns: last_in_ns.saturating_sub(first_send_ns),
        };
        run.send_report(header, &codec::encode("report", &ReportBody::Tick(record))?)?;
    }
    // Tell every agent still attached that the run is over, so they exit on their own.
    for (i, ports) in drones.iter().enumerate() {
        let mut frame = *engine.frame(i);
        frame.tick = engine.tick();
        frame.flags |= FRAME_STOP;
        let _ = ports.sense.send_copy(frame);
        let _ = ports.sense_notifier.notify();
    }
    let done = TickReport {
        tick: engine.tick(),
        kind: REPORT_DONE,
        arrived,
        lost,
        ..TickReport::default()
    };
    run.send_report(
        done,
        &codec::encode("report", &ReportBody::Done(String::new()))?,
    )?;
    // Keep the report service alive until the orchestrator has read everything and says so.
    let deadline = std::time::Instant::now() + Duration::from_secs(10);
    while !roster.stop_requested && std::time::Instant::now() < deadline {
        connect::drain_control(run, &mut roster)?;
        std::thread::sleep(Duration::from_millis(2));
    }
    Ok(())
}
