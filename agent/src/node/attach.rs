//! Attaching to the world: the drone's own ports (whose single agent slot iceoryx2
//! enforces), its tick wake-up (the board, or the `drone/<i>/tick` listener) and its map,
//! each retried until the world has made it or the attach deadline passed.
use std::time::{Duration, Instant};

use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use swarm_protocol::board::AgentBoard;
use swarm_protocol::{self as protocol, Command, DroneMap, MapError, SenseFrame};

use super::{AgentArgs, AgentError};
use swarm_protocol::IpcContext;

/// The agent's subscription to the world's map.
type MapSubscriber = Subscriber<ipc::Service, [u8], ()>;

pub(super) struct Ports {
    pub(super) sense: Subscriber<ipc::Service, SenseFrame, ()>,
    pub(super) cmd: Publisher<ipc::Service, Command, ()>,
    pub(super) wake_notifier: Notifier<ipc::Service>,
}

/// How the agent learns that a tick's frame is out, and tells the world its command is in.
pub(super) enum TickWake {
    /// The run's tick board (`swarm_protocol::board`): one futex word for every agent,
    /// one answer word of its own.
    Board(AgentBoard),
    /// No board (a remote host): the `drone/<i>/tick` listener (the wake-up is always
    /// `drone/<i>/wake`).
    Listener(Box<Listener<ipc::Service>>),
}

enum OpenFailure {
    /// Still missing at the deadline (iceoryx2's last answer).
    Timeout(String),
    /// Refused: the service's node slots are taken (another agent holds this drone).
    Refused(Box<dyn std::error::Error + Send + Sync>),
}

/// True when iceoryx2 refused to open a service because all its node slots are taken.
fn slots_taken(e: &(dyn std::error::Error + 'static)) -> bool {
    use iceoryx2::service::builder::event::EventOpenError;
    use iceoryx2::service::builder::publish_subscribe::PublishSubscribeOpenError;
    matches!(
        e.downcast_ref(),
        Some(PublishSubscribeOpenError::ExceedsMaxNumberOfNodes)
    ) || matches!(
        e.downcast_ref(),
        Some(EventOpenError::ExceedsMaxNumberOfNodes)
    )
}

/// Retries `f` until it succeeds or the deadline passes (the world may still be starting);
/// a refusal for lack of slots is final at once.
fn retry<T, E: std::error::Error + Send + Sync + 'static>(
    deadline: Instant,
    mut f: impl FnMut() -> Result<T, E>,
) -> Result<T, OpenFailure> {
    let mut backoff = Duration::from_millis(2);
    loop {
        match f() {
            Ok(v) => return Ok(v),
            Err(e) => {
                if slots_taken(&e) {
                    return Err(OpenFailure::Refused(Box::new(e)));
                }
                if Instant::now() >= deadline {
                    return Err(OpenFailure::Timeout(format!("{e:?}")));
                }
                // Back off: a thousand agents polling the file system every few
                // milliseconds slow the world's own startup down.
                std::thread::sleep(backoff);
                backoff = (backoff * 2).min(Duration::from_millis(100));
            }
        }
    }
}

/// Maps an open failure of `channel` to the agent's error.
fn open_failed<'a>(
    args: &'a AgentArgs,
    channel: &'static str,
) -> impl Fn(OpenFailure) -> AgentError + 'a {
    move |f: OpenFailure| match f {
        OpenFailure::Timeout(last) => AgentError::NoWorld {
            drone: args.drone,
            channel,
            last,
            run_id: args.run_id.clone(),
            waited_s: args.attach_timeout_s,
        },
        OpenFailure::Refused(source) => AgentError::AlreadyFlying {
            drone: args.drone,
            channel,
            source,
        },
    }
}

/// The tick board when the drone's folder has one (opened only once this agent holds its
/// drone's channels, so a second agent for the drone never touches the first one's board),
/// else a listener of `drone/<i>/tick`.
pub(super) fn tick_wake(
    node: &Node<ipc::Service>,
    layout: &protocol::DroneLayout,
    args: &AgentArgs,
    deadline: Instant,
) -> Result<TickWake, AgentError> {
    let i = args.drone;
    match AgentBoard::open(&layout.folder()) {
        Ok(Some(board)) => return Ok(TickWake::Board(board)),
        Ok(None) => {}
        Err(e) => tracing::warn!(
            drone = i,
            "cannot use the tick board ({e}); waiting on drone/{i}/tick"
        ),
    }
    let tick_name = protocol::tick(i).ipc_for(i, "tick name")?;
    let tick_event = retry(deadline, || node.service_builder(&tick_name).event().open())
        .map_err(open_failed(args, "tick event"))?;
    let listener = tick_event
        .listener_builder()
        .create()
        .ipc_for(i, "tick listener")?;
    Ok(TickWake::Listener(Box::new(listener)))
}

pub(super) fn open_ports(
    node: &Node<ipc::Service>,
    args: &AgentArgs,
    deadline: Instant,
) -> Result<Ports, AgentError> {
    let i = args.drone;
    let taken = |channel: &'static str| {
        move |e: Box<dyn std::error::Error + Send + Sync>| AgentError::AlreadyFlying {
            drone: i,
            channel,
            source: e,
        }
    };
    let sense_name = protocol::sense(i).ipc_for(i, "sense name")?;
    let cmd_name = protocol::cmd(i).ipc_for(i, "cmd name")?;
    // A refusal at open() because the node limit is reached also means the slot is taken.
    let sense_svc = retry(deadline, || {
        node.service_builder(&sense_name)
            .publish_subscribe::<SenseFrame>()
            .open()
    })
    .map_err(open_failed(args, "sense"))?;
    let sense = sense_svc
        .subscriber_builder()
        .create()
        .map_err(|e| taken("sense")(e.into()))?;
    let cmd_svc = retry(deadline, || {
        node.service_builder(&cmd_name)
            .publish_subscribe::<Command>()
            .open()
    })
    .map_err(open_failed(args, "cmd"))?;
    let cmd = cmd_svc
        .publisher_builder()
        .create()
        .map_err(|e| taken("cmd")(e.into()))?;
    // The drone's wake-up: this agent notifies it, only the world listens.
    let wake_name = protocol::wake(i).ipc_for(i, "wake name")?;
    let wake_event = retry(deadline, || node.service_builder(&wake_name).event().open())
        .map_err(open_failed(args, "wake event"))?;
    let wake_notifier = wake_event
        .notifier_builder()
        .default_event_id(EventId::new(i as usize))
        .create()
        .ipc_for(i, "wake notifier")?;
    Ok(Ports {
        sense,
        cmd,
        wake_notifier,
    })
}

/// Receives this drone's own map (JSON, history 1) on `drone/<i>/map`. The subscriber is
/// returned so it stays attached for the run: the world waits until agent i's node
/// subscribes its map before tick 0 (and before re-admitting a restarted agent).
pub(super) fn receive_map(
    node: &Node<ipc::Service>,
    args: &AgentArgs,
    deadline: Instant,
) -> Result<(DroneMap, MapSubscriber), AgentError> {
    let i = args.drone;
    let name = protocol::map(i).ipc_for(i, "map name")?;
    let no_world = |last| AgentError::NoWorld {
        drone: i,
        channel: "map",
        last,
        run_id: args.run_id.clone(),
        waited_s: args.attach_timeout_s,
    };
    let svc = retry(deadline, || {
        node.service_builder(&name)
            .publish_subscribe::<[u8]>()
            .open()
    })
    .map_err(|f| match f {
        OpenFailure::Timeout(last) => no_world(last),
        OpenFailure::Refused(source) => AgentError::AlreadyFlying {
            drone: i,
            channel: "map",
            source,
        },
    })?;
    // One subscriber slot besides the world's: another holder means another agent.
    let sub = svc
        .subscriber_builder()
        .create()
        .map_err(|e| AgentError::AlreadyFlying {
            drone: i,
            channel: "map",
            source: Box::new(e),
        })?;
    let mut pause = Duration::from_millis(1);
    loop {
        if let Some(sample) = sub.receive().ipc_for(i, "receive map")? {
            let map = DroneMap::from_json(sample.payload())
                .map_err(|source| AgentError::Map { drone: i, source })?;
            drop(sample);
            let wrong = |field: &'static str, detail: String| AgentError::Map {
                drone: i,
                source: MapError::Field { field, detail },
            };
            if map.drone != i {
                return Err(wrong("drone", format!("the map is drone {}'s", map.drone)));
            }
            if map.run_id != args.run_id {
                return Err(wrong(
                    "run_id",
                    format!("the map is run {:?}'s", map.run_id),
                ));
            }
            return Ok((map, sub));
        }
        if Instant::now() >= deadline {
            return Err(no_world("the service is there, but no map came".into()));
        }
        // The map comes at the world's next connection update: while the world makes
        // the other drones' services, a thousand agents polling every 2 ms took its core.
        std::thread::sleep(pause);
        pause = (pause * 2).min(Duration::from_millis(16));
    }
}
