//! Variable-size bodies (bincode, through [`super::codec`]): the per-tick records sent to
//! the orchestrator.
use serde::{Deserialize, Serialize};

/// One drone's state in a [`TickRecord`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DroneRecord {
    /// Position at the start of the tick, metres.
    pub position_m: [f64; 3],
    /// Velocity flown during the tick, m/s.
    pub velocity_mps: [f64; 3],
    /// `DRONE_*` status code.
    pub status: u8,
    /// The command the world applied (None if none arrived in time).
    pub command: Option<CommandRecord>,
    /// Neighbours sensed this tick.
    pub sensed: u32,
    /// The sense frame's neighbours (id, relative position in metres), nearest first; empty
    /// when the run does not record frames.
    pub neighbours: Vec<(u32, [f64; 3])>,
    /// Timestamps, monotonic ns: world send, agent receive, agent done, world receive (0 = none).
    pub timestamps_ns: [u64; 4],
}

/// The part of a command worth recording.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CommandRecord {
    /// Velocity as commanded (before clamping), m/s.
    pub velocity_mps: [f64; 3],
    /// Bend point S, metres.
    pub bend_m: [f64; 3],
    /// `STATUS_*` bits.
    pub status: u32,
    /// α, m/s.
    pub alpha_mps: f64,
    /// Total slack the policy's optimisation used (0 when none was needed; `Command::slack`).
    pub slack: f64,
    /// The bends after `bend_m` of a k-bend path, metres; the first `bend_count - 1` are
    /// meaningful, the rest 0 (absent in recordings before protocol 3).
    #[serde(default)]
    pub later_bends_m: [[f64; 3]; super::MAX_LATER_BENDS],
    /// Bends of the planned path (0 straight, no path or not reported; 1 … 4).
    #[serde(default)]
    pub bend_count: u32,
}

impl CommandRecord {
    /// Every bend of the path in flight order (`bend_m` first; just `bend_m` when the command
    /// reported no count).
    pub fn bends(&self) -> impl Iterator<Item = [f64; 3]> + '_ {
        let later = (self.bend_count as usize)
            .saturating_sub(1)
            .min(super::MAX_LATER_BENDS);
        std::iter::once(self.bend_m).chain(self.later_bends_m[..later].iter().copied())
    }
}

/// Drone status: flying under its agent's command.
pub const DRONE_FLYING: u8 = 0;
/// Drone status: arrived and landed.
pub const DRONE_ARRIVED: u8 = 1;
/// Drone status: agent lost; behaving per `on_agent_loss`.
pub const DRONE_LOST: u8 = 2;
/// Drone status: removed (lost with `land`).
pub const DRONE_REMOVED: u8 = 3;
/// Drone status: crashed (its body touched an obstacle or another drone's with
/// `run.on_contact = "crash"`); it stays where it stopped, a static hazard sensed by the others.
pub const DRONE_CRASHED: u8 = 4;

/// Something that happened at a tick.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
// Externally tagged: bincode cannot decode internally tagged enums. `kind()` names it.
#[serde(rename_all = "snake_case")]
pub enum Event {
    /// Two drones came closer than `r_min` (counted once per pair when the loss begins).
    SeparationLoss {
        /// Lower id.
        a: u32,
        /// Higher id.
        b: u32,
        /// Centre distance, metres.
        distance_m: f64,
    },
    /// A drone came closer than `r_min` to an obstacle (once per contact start).
    ObstacleContact {
        /// The drone it concerns (id, 0-based).
        drone: u32,
        /// Obstacle index.
        obstacle: u32,
        /// Clearance, metres.
        clearance_m: f64,
    },
    /// A drone arrived.
    Arrived {
        /// The drone it concerns (id, 0-based).
        drone: u32,
    },
    /// An agent was declared lost.
    AgentLost {
        /// The drone it concerns (id, 0-based).
        drone: u32,
        /// Why.
        reason: String,
    },
    /// A command was not applied as sent.
    CommandRejected {
        /// The drone it concerns (id, 0-based).
        drone: u32,
        /// Why.
        reason: Rejection,
    },
    /// A foreign participant, recorded once per (node, service): a port on a drone's
    /// channel that is not its verified agent's, a command or HELLO with a wrong token, a
    /// control message or report without the session token, a foreign map subscriber or
    /// wake notifier, a service under the run's prefix the run did not create.
    IntruderRefused {
        /// Drone whose channel was targeted ([`NO_DRONE`] for run-wide services).
        drone: u32,
        /// What was seen.
        detail: String,
    },
    /// A fault of the fault plan was injected (kill, stall, restart, kill-world, sensor
    /// bursts beginning and ending).
    FaultInjected {
        /// What it did.
        fault: FaultKind,
        /// The drone it hits ([`NO_DRONE`] for world-wide faults).
        drone: u32,
        /// The spec and what happened.
        detail: String,
    },
    /// A lost drone's agent is back (restarted, or continued after a stall) and verified:
    /// the drone flies under its commands again.
    AgentRestored {
        /// The drone it concerns (id, 0-based).
        drone: u32,
        /// The agent's process id.
        pid: u32,
    },
    /// Realtime mode: the drone's command for this tick was not in by the tick's deadline.
    DeadlineMiss {
        /// The drone it concerns (id, 0-based).
        drone: u32,
    },
    /// The world was restarted from its last checkpoint caught up to this tick (the first
    /// tick it flies; no tick is flown twice).
    WorldResumed {
        /// The tick the restarted world resumed at.
        checkpoint_tick: u64,
    },
    /// The safety monitor (`world::monitor`): the first legs of drones `a` and `b` come within
    /// `r_min` and at least one of the paper's visibility conditions (Section VI) fails. One
    /// event per violating pair per tick.
    ConditionViolation {
        /// Lower id.
        a: u32,
        /// Higher id.
        b: u32,
        /// `D_a` sees `S_b` (segment clear of obstacles by `r_min`).
        a_sees_b: bool,
        /// `D_b` sees `S_a`.
        b_sees_a: bool,
        /// Distance between the two first legs, metres.
        legs_distance_m: f64,
    },
    /// The tightened k-bend condition (`world::monitor::kbend`): the first legs of `a` and `b`
    /// come within `r_min` and the pair holds Section VI, but a drone does not see the
    /// other's *second* bend. Only these extra pairs are events: the pairs violating the
    /// tightened condition are the [`Event::ConditionViolation`] ones plus these.
    TightenedViolation {
        /// Lower id.
        a: u32,
        /// Higher id.
        b: u32,
        /// `D_a` sees `S1_b` and `S2_b`.
        a_sees_b: bool,
        /// `D_b` sees `S1_a` and `S2_a`.
        b_sees_a: bool,
        /// Distance between the two first legs, metres.
        legs_distance_m: f64,
    },
    /// A drone's step would have taken it out of the arena (through a wall, the ground or
    /// the ceiling): it is held on the boundary (once per contact start).
    ArenaContact {
        /// The drone it concerns (id, 0-based).
        drone: u32,
        /// The face: `x_min`, `x_max`, `y_min`, `y_max`, `ground` or `ceiling`.
        face: String,
    },
    /// A drone's body touched an obstacle or another drone's body (`run.on_contact =
    /// "crash"`): it stopped at the first point of its tick's motion where it touched and is
    /// [`DRONE_CRASHED`] from then on (once per drone; a drone–drone contact crashes both).
    Crashed {
        /// The drone it concerns (id, 0-based).
        drone: u32,
        /// What its body touched.
        hit: Collider,
        /// Where it stopped, metres.
        position_m: [f64; 3],
    },
}

/// What a crashed drone's body touched (`hit` of [`Event::Crashed`]; JSON
/// `{"obstacle": 3}` or `{"drone": 7}`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Collider {
    /// The obstacle of this index (the resolved scenario's `[[obstacles]]` order).
    Obstacle(u32),
    /// The drone of this id.
    Drone(u32),
}

impl std::fmt::Display for Collider {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Collider::Obstacle(k) => write!(f, "obstacle {k}"),
            Collider::Drone(d) => write!(f, "drone {d}"),
        }
    }
}

/// Why the world did not apply a command as sent (`reason` of
/// [`Event::CommandRejected`]; its JSON is the snake_case name, its text the message).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Rejection {
    /// The command answered another tick.
    Stale,
    /// NaN or infinite velocity: dropped.
    NonFinite,
    /// Over `v_max`: clamped.
    OverLimit,
    /// The command's `drone` field names another drone: dropped (the drone holds its last
    /// command), counted against the drone whose channel carried it.
    WrongDrone,
    /// A non-finite reported bend (first or later): dropped.
    NonFiniteBend,
    /// `bend_count` above 4: dropped.
    TooManyBends,
}

impl std::fmt::Display for Rejection {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Rejection::Stale => "stale: command for another tick",
            Rejection::NonFinite => "non-finite velocity: dropped",
            Rejection::OverLimit => "over speed limit: clamped",
            Rejection::WrongDrone => "names another drone: dropped",
            Rejection::NonFiniteBend => "non-finite bend: dropped",
            Rejection::TooManyBends => "bend_count over 4: dropped",
        })
    }
}

/// What an [`Event::FaultInjected`] did (its JSON is the snake_case name). Process faults
/// are the orchestrator's (`random-kill` shows as the kills and restarts it makes); the
/// sensor kinds are the world's, at a burst's first and last tick.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FaultKind {
    /// SIGKILL of an agent.
    Kill,
    /// SIGSTOP of an agent.
    Stall,
    /// SIGCONT of a stalled agent.
    Continue,
    /// A fresh agent for the drone.
    Restart,
    /// SIGKILL of the world (restarted from its checkpoint).
    KillWorld,
    /// A sensing-noise burst begins or ends.
    Noise,
    /// A dropout burst begins or ends.
    Dropout,
    /// A sensing-delay burst begins or ends.
    Delay,
}

impl FaultKind {
    /// The JSON name (`kill_world`).
    pub fn name(self) -> &'static str {
        match self {
            FaultKind::Kill => "kill",
            FaultKind::Stall => "stall",
            FaultKind::Continue => "continue",
            FaultKind::Restart => "restart",
            FaultKind::KillWorld => "kill_world",
            FaultKind::Noise => "noise",
            FaultKind::Dropout => "dropout",
            FaultKind::Delay => "delay",
        }
    }

    /// True for the process faults that take a drone's agent away (a loss they cause is
    /// injected, not the agent's failure).
    pub fn takes_the_agent(self) -> bool {
        matches!(self, FaultKind::Kill | FaultKind::Stall)
    }
}

impl std::fmt::Display for FaultKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// `drone` of an [`Event::FaultInjected`] that hits no single drone.
pub const NO_DRONE: u32 = u32::MAX;

impl Event {
    /// The event's kind, as its JSON tag (`separation_loss`, `arrived`, …).
    pub fn kind(&self) -> &'static str {
        match self {
            Event::SeparationLoss { .. } => "separation_loss",
            Event::ObstacleContact { .. } => "obstacle_contact",
            Event::Arrived { .. } => "arrived",
            Event::AgentLost { .. } => "agent_lost",
            Event::CommandRejected { .. } => "command_rejected",
            Event::IntruderRefused { .. } => "intruder_refused",
            Event::ConditionViolation { .. } => "condition_violation",
            Event::TightenedViolation { .. } => "tightened_violation",
            Event::FaultInjected { .. } => "fault_injected",
            Event::AgentRestored { .. } => "agent_restored",
            Event::DeadlineMiss { .. } => "deadline_miss",
            Event::WorldResumed { .. } => "world_resumed",
            Event::ArenaContact { .. } => "arena_contact",
            Event::Crashed { .. } => "crashed",
        }
    }
}

/// Everything the world knows about one tick; the recording is made from these.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TickRecord {
    /// The tick this record is of (0-based).
    pub tick: u64,
    /// Simulated time at the start of the tick, seconds.
    pub sim_time_s: f64,
    /// Every drone, in id order.
    pub drones: Vec<DroneRecord>,
    /// Events of this tick.
    pub events: Vec<Event>,
    /// World step (integrate + checks) duration, ns (timing: not part of the digest).
    pub world_step_ns: u64,
    /// Wall time from the first frame sent to the last command in (multi-process), or of the
    /// policy phase (in-process), ns (timing: not part of the digest).
    pub makespan_ns: u64,
    /// Smallest centre distance between two airborne drones after this tick's step, metres
    /// (infinite with fewer than two).
    pub min_separation_m: f64,
    /// Smallest drone–obstacle clearance after this tick's step, metres (infinite without obstacles).
    pub min_obstacle_clearance_m: f64,
}

/// The body of a `world/report` sample.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum ReportBody {
    /// All agents connected.
    Ready,
    /// One tick.
    Tick(TickRecord),
    /// A world checkpoint (opaque bytes, restored by the world).
    Checkpoint(Vec<u8>),
    /// The run ended; the world's final summary as JSON text.
    Done(String),
    /// The world could not run; the message.
    Failed(String),
    /// A paced world waits before this report's tick (see [`super::REPORT_BARRIER`]).
    Barrier,
    /// The world holds the control subscriber slot (see [`super::REPORT_LISTENING`]).
    Listening,
}
