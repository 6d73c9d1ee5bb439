//! `swarm agent --run RUN --id I`: one drone's brain as a process. It opens only drone I's
//! channels (whose single agent slot iceoryx2 enforces), learns the map from the world, and
//! answers each sense frame with a command. The only module of the crate that does I/O.
use std::time::{Duration, Instant};

use iceoryx2::port::listener::{Listener, ListenerWaitError};
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use nalgebra::Vector3;
use swarm_protocol::board::AgentBoard;
use swarm_protocol::clock::monotonic_ns;
use swarm_protocol::{self as protocol, Command, DroneMap, MapError, SenseFrame, FRAME_STOP};

use crate::policy::{
    DroneContext, Observation, Policy, PolicyError, PolicyRegistry, SensedNeighbour,
};
use swarm_protocol::IpcContext;

/// Arguments of `swarm agent`.
#[derive(Debug, Clone)]
pub struct AgentArgs {
    pub run_id: String,
    /// Drone id.
    pub drone: u32,
    /// Give up when the world's channels do not appear within this time, seconds.
    pub attach_timeout_s: f64,
    /// Exit when no frame arrives for this long, seconds (the world is gone).
    pub idle_timeout_s: f64,
    /// The session token from stdin: the HELLO and every command carry it.
    pub token: swarm_protocol::session::Token,
}

impl AgentArgs {
    /// Drone `drone`'s agent of run `run_id` with `token`, waiting the protocol's default
    /// times ([`swarm_protocol::ATTACH_TIMEOUT_S`], [`swarm_protocol::IDLE_TIMEOUT_S`]).
    pub fn new(run_id: String, drone: u32, token: swarm_protocol::session::Token) -> Self {
        AgentArgs {
            run_id,
            drone,
            attach_timeout_s: swarm_protocol::ATTACH_TIMEOUT_S,
            idle_timeout_s: swarm_protocol::IDLE_TIMEOUT_S,
            token,
        }
    }
}

/// Why an agent stopped with an error.
#[derive(Debug, thiserror::Error)]
pub enum AgentError {
    /// Another process already holds this drone's channels.
    #[error("drone {drone} is already flying: its {channel} channel has no free slot (refused by iceoryx2: {source})")]
    AlreadyFlying {
        /// Drone id.
        drone: u32,
        /// Which channel.
        channel: &'static str,
        /// iceoryx2's refusal (a `*OpenError::ExceedsMaxNumberOfNodes` or a port's
        /// `ExceedsMaxSupported*`).
        #[source]
        source: Box<dyn std::error::Error + Send + Sync>,
    },
    /// The world's channels did not appear.
    #[error("drone {drone}: the world's channels did not appear within {waited_s:.1} s (is a world running for run {run_id}? the first missing was {channel}: {last})")]
    NoWorld {
        /// Drone id.
        drone: u32,
        /// The first channel that did not appear.
        channel: &'static str,
        /// iceoryx2's last answer when opening it.
        last: String,
        run_id: String,
        waited_s: f64,
    },
    /// An iceoryx2 operation failed (the error names the drone).
    #[error(transparent)]
    Ipc(#[from] swarm_protocol::IpcError),
    /// The map could not be read (or is another drone's or run's).
    #[error("drone {drone}: {source}")]
    Map {
        /// Drone id.
        drone: u32,
        /// What is wrong with the map.
        #[source]
        source: MapError,
    },
    /// The policy could not answer a tick (a foreign policy raised or answered garbage:
    /// [`Policy::take_failure`]); `reason` names the drone and the tick.
    #[error("{reason}")]
    PolicyFailed {
        /// Drone id.
        drone: u32,
        /// The tick left unanswered.
        tick: u64,
        /// What went wrong.
        reason: String,
    },
    /// The policy could not be built.
    #[error("drone {drone}: {source}")]
    Policy {
        /// Drone id.
        drone: u32,
        /// Policy error.
        #[source]
        source: PolicyError,
    },
}

/// Decodes a sense frame into what a policy sees (shared with the in-process twin, so both
/// modes feed policies bit-identical inputs).
pub fn observation_from_frame<'a>(
    frame: &SenseFrame,
    scratch: &'a mut Vec<SensedNeighbour>,
) -> Observation<'a> {
    scratch.clear();
    scratch.extend(frame.neighbours().iter().map(|n| SensedNeighbour {
        id: n.id,
        relative_position_m: Vector3::from(n.relative_position_m),
    }));
    Observation {
        tick: frame.tick,
        sim_time_s: frame.sim_time_s,
        own_position_m: Vector3::from(frame.own_position_m),
        neighbours: scratch,
    }
}

/// Builds the command answering `frame` from a policy decision.
pub fn command_for(
    frame: &SenseFrame,
    policy: &mut dyn Policy,
    scratch: &mut Vec<SensedNeighbour>,
) -> Command {
    let observation = observation_from_frame(frame, scratch);
    let d = policy.decide_frame(frame, &observation);
    Command {
        tick: frame.tick,
        velocity_mps: d.velocity_mps.into(),
        bend_m: d.bend_m.into(),
        drone: frame.drone,
        status: d.status,
        agent_receive_ns: 0,
        agent_done_ns: 0,
        alpha_mps: d.alpha_mps,
        slack: d.slack,
        token: [0; 2],
        later_bends_m: d.later_bends_m.map(Into::into),
        bend_count: d.bend_count,
        _reserved: 0,
    }
}

/// The agent's subscription to the world's map.
type MapSubscriber = Subscriber<ipc::Service, [u8], ()>;

struct Ports {
    sense: Subscriber<ipc::Service, SenseFrame, ()>,
    cmd: Publisher<ipc::Service, Command, ()>,
    wake_notifier: Notifier<ipc::Service>,
}

/// How the agent learns that a tick's frame is out, and tells the world its command is in.
enum TickWake {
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
fn tick_wake(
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

fn open_ports(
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
fn receive_map(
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

/// Polls `sub` with `sched_yield` in between for at most `window`; true once a sample
/// waits. Cheaper than an event wake-up across cores, and yields the core to computing
/// processes instead of spinning on it.
pub fn poll_with_yield<T: std::fmt::Debug + iceoryx2::prelude::ZeroCopySend>(
    sub: &Subscriber<ipc::Service, T, ()>,
    window: Duration,
) -> bool {
    let start = Instant::now();
    while start.elapsed() < window {
        if sub.has_samples().unwrap_or(false) {
            return true;
        }
        std::thread::yield_now();
    }
    false
}

/// While no frame comes, the HELLO is repeated this often.
const HELLO_EVERY: Duration = Duration::from_millis(100);
/// The longest pause between repeated HELLOs while no frame comes.
const HELLO_EVERY_MAX: Duration = Duration::from_millis(1600);

/// Runs one agent until the world says stop (or disappears), flying the policy the map
/// names from `registry` (the binary's own, so a user's binary flies the user's policies).
pub fn run(args: &AgentArgs, registry: &PolicyRegistry) -> Result<(), AgentError> {
    run_with(args, |context| registry.build(context))
}

/// [`run`] with the policy `build` makes from the drone's context: a policy from outside
/// any registry (the Python SDK's native loop wraps a Python callable this way).
pub fn run_with(
    args: &AgentArgs,
    build: impl FnOnce(DroneContext) -> Result<Box<dyn Policy>, PolicyError>,
) -> Result<(), AgentError> {
    let i = args.drone;
    let layout = protocol::DroneLayout::agent(&args.run_id, i).ipc_for(i, "drone folder")?;
    let config = layout.config(&args.run_id).ipc_for(i, "run config")?;
    let node_name = NodeName::new(&format!("agent-{i}")).ipc_for(i, "node name")?;
    let node = NodeBuilder::new()
        .name(&node_name)
        .config(&config)
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<ipc::Service>()
        .ipc_for(i, "create node")?;
    let deadline = Instant::now() + Duration::from_secs_f64(args.attach_timeout_s);
    // Claim the drone's own channels first: a second agent for the same id fails here.
    let ports = open_ports(&node, args, deadline)?;
    let wake = tick_wake(&node, &layout, args, deadline)?;
    let (map, _map_subscriber) = receive_map(&node, args, deadline)?;
    // Announce ourselves: the world admits this drone's ports only after a HELLO with the
    // token the orchestrator gave this process (see world/src/node/connect.rs). Sent once
    // the map is read, so an admitted agent has its map (a remote drone's map may have to
    // be sent again until it crosses the link: world/src/node/remote.rs).
    let hello = Command::hello(i, args.token);
    let say_hello = || {
        let _ = ports.cmd.send_copy(hello);
        let _ = ports.wake_notifier.notify();
    };
    say_hello();
    let mut last_hello = Instant::now();
    let mut hello_every = HELLO_EVERY;
    let wake_yield_us = map.wake_yield_us;
    let checkpoint_every = map.checkpoint_every_ticks.min(1 << 20);
    let max_ticks = map.max_ticks;
    let mut policy = build(DroneContext::from_map(map))
        .map_err(|source| AgentError::Policy { drone: i, source })?;
    tracing::info!(drone = i, policy = policy.name(), "attached; flying");
    let mut scratch = Vec::with_capacity(protocol::MAX_NEIGHBOURS);
    let idle = Duration::from_secs_f64(args.idle_timeout_s);
    let yield_window = (wake_yield_us > 0).then(|| Duration::from_micros(u64::from(wake_yield_us)));
    // When the newest frame was received (CLOCK_MONOTONIC, ns: the stamp the command
    // carries, so no second clock read per tick).
    let mut last_frame_ns = monotonic_ns();
    let replay_window = 2 * checkpoint_every + 16;
    let mut answered = crate::answered::Answered::new(replay_window, max_ticks);
    // Board agents, once they answered: the tick word read before that frame. The world
    // bumps the word after every frame it sends, so the agent waits on it straight away
    // instead of first finding its channel empty (one receive and two clock reads less per
    // tick; if the word moved meanwhile, the wait returns at once).
    let mut answered_at: Option<u32> = None;
    loop {
        if let (Some(seen), TickWake::Board(board)) = (answered_at.take(), &wake) {
            if let Err(e) = board.wait_tick(seen, yield_window, HELLO_EVERY) {
                return Err(swarm_protocol::IpcError::drone(i, "wait for the tick", e).into());
            }
        }
        // Read before looking for a frame: a tick published after this read moves the word,
        // and the wait below returns at once.
        let tick_seen = match &wake {
            TickWake::Board(board) => board.tick_sequence(),
            TickWake::Listener(_) => 0,
        };
        // Drain first, then sleep: a notification that lands in between is kept by the listener.
        // The newest frame is read in place in shared memory (older ones are released).
        let mut latest = None;
        while let Some(sample) = ports.sense.receive().ipc_for(i, "receive frame")? {
            latest = Some((sample, monotonic_ns()));
        }
        if let Some((sample, receive_ns)) = latest {
            let frame: &SenseFrame = sample.payload();
            last_frame_ns = receive_ns;
            hello_every = HELLO_EVERY;
            if frame.flags & FRAME_STOP != 0 {
                return Ok(());
            }
            // A world restarted from a checkpoint sends ticks again: answer them with the
            // command already computed, so the policy's state sees every tick once.
            let mut cmd = match answered.get(frame.tick) {
                Some(c) => c,
                None => {
                    let c = command_for(frame, policy.as_mut(), &mut scratch);
                    // A foreign policy that could not answer: nothing is sent for the tick.
                    if let Some(reason) = policy.take_failure() {
                        return Err(AgentError::PolicyFailed {
                            drone: i,
                            tick: frame.tick,
                            reason,
                        });
                    }
                    answered.insert(c);
                    c
                }
            };
            cmd.token = args.token;
            cmd.agent_receive_ns = receive_ns;
            cmd.agent_done_ns = monotonic_ns();
            ports.cmd.send_copy(cmd).ipc_for(i, "send command")?;
            match &wake {
                TickWake::Board(board) => {
                    board.answered();
                    answered_at = Some(tick_seen);
                }
                TickWake::Listener(_) => {
                    let _ = ports.wake_notifier.notify();
                }
            }
            continue;
        }
        // No frames: a restarted world, or a re-admission after a stall, needs a new HELLO
        // (the one sent at attach went to a subscriber that is gone or was drained).
        let since_frame = Duration::from_nanos(monotonic_ns().saturating_sub(last_frame_ns));
        if since_frame > HELLO_EVERY && last_hello.elapsed() > hello_every {
            say_hello();
            last_hello = Instant::now();
            // Each repeat waits twice as long: a thousand agents waiting for the start
            // re-sent 10 000 HELLOs (and wake-ups) a second while the world made domains.
            hello_every = (hello_every * 2).min(HELLO_EVERY_MAX);
        }
        if since_frame > idle {
            tracing::warn!(
                drone = i,
                "no frame for {:.1} s; the world is gone, exiting",
                idle.as_secs_f64()
            );
            return Ok(());
        }
        match &wake {
            TickWake::Board(board) => {
                if let Err(e) = board.wait_tick(tick_seen, yield_window, hello_every) {
                    return Err(swarm_protocol::IpcError::drone(i, "wait for the tick", e).into());
                }
            }
            TickWake::Listener(listener) => {
                if yield_window.is_some_and(|w| poll_with_yield(&ports.sense, w)) {
                    // A frame came while polling: drop the wake-up the world sent with it.
                    let _ = listener.try_wait(|_| {});
                    continue;
                }
                match listener.timed_wait(|_| {}, hello_every) {
                    // SIGCONT after a stall (fault injection) interrupts the wait: go on.
                    Ok(_) | Err(ListenerWaitError::InterruptSignal) => {}
                    Err(e) => {
                        return Err(swarm_protocol::IpcError::drone(i, "wait for frame", e).into())
                    }
                }
            }
        }
    }
}
