//! `swarm link --listen EP`: the world's half of remote drones' links, spawned by `swarm
//! run --remote-drones` as the "agent" of one remote drone (so a kill or stall fault on the
//! drone cuts its link, and the world's liveness check watches this process). It reads the
//! drone's session token from stdin like an agent (the orchestrator hands one to every
//! agent it spawns; the remote agent got the same one through the token file) and holds,
//! on the link's node, the drone's agent-side ports the link opens, plus:
//! - a `drone/<i>/wake` notifier: the remote agent's own wake-up stays on its host (wake-ups
//!   never cross), so this side wakes the world whenever a command came through;
//! - a cmd subscriber that tells it so (the world's slot limits leave room: node/remote.rs);
//! - a `drone/<i>/tick` listener, as every agent holds one (the world admits a drone only
//!   when its cmd publisher's node listens there); the link sleeps on it, so a frame the
//!   world published crosses at once (the remote agent's own wake-up is made on its host,
//!   `agents_side`).
//!
//! One drone per link: each drone is an iceoryx2 domain of its own (`protocol::DroneLayout`).
//!
//! It ends once the world has gone (the world's sense publisher left), after a short drain
//! so the last frame (the stop) reaches the other host.
use std::time::{Duration, Instant};

use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use iceoryx2::service::port_factory::publish_subscribe;
use swarm_world::protocol::{self, Command, SenseFrame};

use crate::link::filter;
use crate::link::runner::{LinkError, SwarmLink};
use crate::link::zconfig::Endpoints;
use swarm_world::IpcContext;

/// Arguments of `swarm link --listen`.
#[derive(Debug, Clone)]
pub struct WorldSideArgs {
    pub run_id: String,
    /// The remote drones this link carries (one, as `swarm run` spawns it).
    pub drones: Vec<u32>,
    /// `tcp/HOST:PORT` to listen on.
    pub listen: String,
    /// Longest sleep between two looks at the local side.
    pub poll: Duration,
}

struct Drone {
    id: u32,
    cmd: Subscriber<ipc::Service, Command, ()>,
    wake: Notifier<ipc::Service>,
    sense: publish_subscribe::PortFactory<ipc::Service, SenseFrame, ()>,
}

/// How long the world's services may take to appear (the world creates them after it
/// started listening for control, possibly after this process started).
const ATTACH_TIMEOUT: Duration = Duration::from_secs(30);

/// `f` until it succeeds or the deadline passed (then its last error).
fn retry<T, E>(deadline: Instant, mut f: impl FnMut() -> Result<T, E>) -> Result<T, E> {
    loop {
        match f() {
            Ok(v) => return Ok(v),
            Err(e) if Instant::now() >= deadline => return Err(e),
            Err(_) => std::thread::sleep(Duration::from_millis(10)),
        }
    }
}

/// After the world left: keep moving this long, so its stop frame crosses.
const DRAIN: Duration = Duration::from_millis(500);

/// Runs the world's half until the world has gone.
pub fn run(args: &WorldSideArgs) -> Result<(), LinkError> {
    let drones = args.drones.clone();
    let &[drone] = drones.as_slice() else {
        return Err(LinkError::Input(format!(
            "swarm link --listen carries one drone (each is a domain of its own), not {}",
            filter_name(&drones)
        )));
    };
    let name = format!("link-{drone}");
    let mut link = SwarmLink::open(
        &args.run_id,
        drone,
        &name,
        &Endpoints::Listen(&args.listen),
        move |n| filter::bridged(n, &drones),
        args.poll,
    )?;
    let node = link.node();
    let wake_name = protocol::wake(drone).ipc("wake name")?;
    let deadline = Instant::now() + ATTACH_TIMEOUT;
    let wake_service = retry(deadline, || node.service_builder(&wake_name).event().open())
        .ipc("open the drone's wake (is the world of this run running?)")?;
    let tick_name = protocol::tick(drone).ipc("tick name")?;
    let tick = retry(deadline, || node.service_builder(&tick_name).event().open())
        .ipc("open the drone's tick")?
        .listener_builder()
        .create()
        .ipc("listen on the drone's tick")?;
    let mut ports = Vec::new();
    for &d in &args.drones {
        let cmd_name = protocol::cmd(d).ipc("cmd name")?;
        let sense_name = protocol::sense(d).ipc("sense name")?;
        let cmd = retry(deadline, || {
            node.service_builder(&cmd_name)
                .publish_subscribe::<Command>()
                .open()
        })
        .ipc_for(d, "open cmd")?
        .subscriber_builder()
        .create()
        .ipc_for(d, "subscribe cmd")?;
        let sense = retry(deadline, || {
            node.service_builder(&sense_name)
                .publish_subscribe::<SenseFrame>()
                .open()
        })
        .ipc_for(d, "open sense")?;
        let wake = wake_service
            .notifier_builder()
            .create()
            .ipc("notify the drone's wake")?;
        ports.push(Drone {
            id: d,
            cmd,
            wake,
            sense,
        });
    }
    tracing::info!(drones = ?args.drones, listen = %args.listen, "link up; waiting for the other host");
    let mut world_seen = false;
    let mut world_gone_at: Option<Instant> = None;
    loop {
        link.step();
        let _ = tick.try_wait(|_| {});
        for p in &ports {
            let mut got = false;
            while let Ok(Some(_)) = p.cmd.receive() {
                got = true;
            }
            if got {
                let _ = p.wake.notify();
                link.traffic_came();
            }
        }
        // The world's sense publisher and the link's: two while the world lives.
        let publishers = ports
            .first()
            .map_or(0, |p| p.sense.dynamic_config().number_of_publishers());
        if publishers >= 2 {
            world_seen = true;
        } else if world_seen && world_gone_at.is_none() {
            world_gone_at = Some(Instant::now());
        }
        if world_gone_at.is_some_and(|t| t.elapsed() > DRAIN) {
            tracing::info!(drones = ?ports.iter().map(|p| p.id).collect::<Vec<_>>(), "the world has gone; link down");
            return Ok(());
        }
        link.wait(&[&tick]);
    }
}

/// `3`, or `3-5` for several: the link node's name.
fn filter_name(drones: &[u32]) -> String {
    swarm_runtime::plan::remote::range_text(drones)
}
