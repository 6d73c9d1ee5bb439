//! `swarm agent --run RUN --id I`: one drone's brain as a process. It opens only drone I's
//! channels (whose single agent slot iceoryx2 enforces), learns the map from the world, and
//! answers each sense frame with a command. The only module of the crate that does I/O
//! (`attach` opens what the loop below flies on).
use std::time::{Duration, Instant};

use iceoryx2::port::listener::ListenerWaitError;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use nalgebra::Vector3;
use swarm_protocol::clock::monotonic_ns;
use swarm_protocol::{self as protocol, Command, MapError, SenseFrame, FRAME_STOP};

use crate::policy::{
    DroneContext, Observation, Policy, PolicyError, PolicyRegistry, SensedNeighbour,
};
use swarm_protocol::IpcContext;

mod attach;

use attach::{open_ports, receive_map, tick_wake, TickWake};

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
    /// [`Policy::answer_frame`]); `reason` names the drone and the tick.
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
    command_from(frame, policy.decide(&observation))
}

/// [`command_for`] through [`Policy::answer_frame`] (the agent process's path): `Err` when
/// the policy could not answer.
pub fn try_command_for(
    frame: &SenseFrame,
    policy: &mut dyn Policy,
    scratch: &mut Vec<SensedNeighbour>,
) -> Result<Command, String> {
    let observation = observation_from_frame(frame, scratch);
    Ok(command_from(
        frame,
        policy.answer_frame(frame, &observation)?,
    ))
}

fn command_from(frame: &SenseFrame, d: crate::policy::Decision) -> Command {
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
                    // A foreign policy that could not answer: nothing is sent for the tick.
                    let c = try_command_for(frame, policy.as_mut(), &mut scratch).map_err(
                        |reason| AgentError::PolicyFailed {
                            drone: i,
                            tick: frame.tick,
                            reason,
                        },
                    )?;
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
