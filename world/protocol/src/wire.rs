//! Fixed-size wire types. `#[repr(C)]`, explicit padding, no pointers; layout pinned by tests.
use iceoryx2::prelude::ZeroCopySend;

use super::MAX_NEIGHBOURS;

/// One sensed neighbour: who it is and where it is relative to the sensing drone.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("swarm.Neighbour.v1")]
pub struct Neighbour {
    /// Id of the sensed drone.
    pub id: u32,
    /// Explicit padding, always 0.
    pub _reserved: u32,
    /// Position of the neighbour minus the sensing drone's position, in metres.
    pub relative_position_m: [f64; 3],
}

impl Neighbour {
    /// An empty slot.
    pub const EMPTY: Neighbour = Neighbour {
        id: u32::MAX,
        _reserved: 0,
        relative_position_m: [0.0; 3],
    };
}

/// Frame flag: the run is over; the agent should exit.
pub const FRAME_STOP: u32 = 1 << 0;
/// Frame flag: this drone has arrived (it is landing and leaves the airspace).
pub const FRAME_ARRIVED: u32 = 1 << 1;

/// What one drone senses at one tick: its own position and the relative positions of the
/// drones within sensing range. There is deliberately **no velocity field**: the paper's
/// drones sense positions only, and the type system keeps it so.
#[repr(C)]
#[derive(Debug, Clone, Copy, ZeroCopySend)]
#[type_name("swarm.SenseFrame.v1")]
pub struct SenseFrame {
    /// Tick this frame belongs to; the command answering it must carry the same tick.
    pub tick: u64,
    /// Simulated time at this tick, in seconds.
    pub sim_time_s: f64,
    /// Monotonic clock (CLOCK_MONOTONIC, ns) when the world published this frame.
    pub world_send_ns: u64,
    /// The drone's own position, in metres.
    pub own_position_m: [f64; 3],
    /// Id of the drone this frame is for.
    pub drone: u32,
    /// Number of valid entries in `neighbours`.
    pub neighbour_count: u32,
    /// Number of neighbours in range that did not fit (the farthest ones are dropped).
    pub neighbours_dropped: u32,
    /// `FRAME_*` bits.
    pub flags: u32,
    /// Neighbours in range, nearest first (ties by id); `neighbour_count` are valid.
    pub neighbours: [Neighbour; MAX_NEIGHBOURS],
}

impl SenseFrame {
    /// An empty frame for `drone`.
    pub fn empty(drone: u32) -> Self {
        SenseFrame {
            tick: 0,
            sim_time_s: 0.0,
            world_send_ns: 0,
            own_position_m: [0.0; 3],
            drone,
            neighbour_count: 0,
            neighbours_dropped: 0,
            flags: 0,
            neighbours: [Neighbour::EMPTY; MAX_NEIGHBOURS],
        }
    }

    /// The valid neighbours.
    pub fn neighbours(&self) -> &[Neighbour] {
        let n = (self.neighbour_count as usize).min(MAX_NEIGHBOURS);
        &self.neighbours[..n]
    }
}

/// Command status: the planner flew straight at the goal (no bend needed).
pub const STATUS_STRAIGHT: u32 = 1 << 0;
/// Command status: the planner returned a bend point.
pub const STATUS_BEND: u32 = 1 << 1;
/// Command status: the planner found no path within `policy.max_bends` bends (the drone holds
/// position).
pub const STATUS_NO_PATH: u32 = 1 << 2;
/// Command status: the collision-avoidance problem was infeasible; a fallback was used.
pub const STATUS_INFEASIBLE: u32 = 1 << 3;
/// Command status: the VR-ORCA QP needed slack (some pair constraint was relaxed).
pub const STATUS_SLACK: u32 = 1 << 4;
/// Command status: the solver failed; the policy's fallback velocity was sent.
pub const STATUS_SOLVER_FAILED: u32 = 1 << 5;

/// Capacity of [`Command::later_bends_m`]: the bends after the first (a path has at most
/// `MAX_LATER_BENDS + 1` = 4 bends, the cap of `policy.max_bends`).
pub const MAX_LATER_BENDS: usize = 3;

/// One drone's velocity command for one tick.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("swarm.Command.v3")]
pub struct Command {
    /// The tick of the frame this answers; a command for another tick is never applied.
    pub tick: u64,
    /// Commanded velocity, in metres per second.
    pub velocity_mps: [f64; 3],
    /// The bend point S the drone is flying toward (the goal when flying straight), in metres.
    pub bend_m: [f64; 3],
    /// Id of the commanding drone.
    pub drone: u32,
    /// `STATUS_*` bits.
    pub status: u32,
    /// Monotonic clock (ns) when the agent took the frame.
    pub agent_receive_ns: u64,
    /// Monotonic clock (ns) when the agent finished computing.
    pub agent_done_ns: u64,
    /// Speed along the drone's own direction (ORCA-α and VR-ORCA), in m/s; NaN-free, 0 otherwise.
    pub alpha_mps: f64,
    /// Total slack used by the policy's optimisation (0 when none was needed).
    pub slack: f64,
    /// The agent's session token (from its stdin): the world applies a command only when
    /// this matches the token the orchestrator gave the drone's current agent.
    pub token: [u64; 2],
    /// The bends after `bend_m`, in flight order (a k-bend path); the first
    /// `bend_count - 1` are meaningful, the rest 0. Metres.
    pub later_bends_m: [[f64; 3]; MAX_LATER_BENDS],
    /// Bends of the planned path: 0 (straight, no path, or not reported), 1 (`bend_m` only)
    /// up to `MAX_LATER_BENDS + 1`.
    pub bend_count: u32,
    /// Explicit padding, always 0.
    pub _reserved: u32,
}

/// `Command::tick` of a HELLO: the agent announces itself (and its token) on its own cmd
/// channel right after attaching; never a flight command.
pub const HELLO_TICK: u64 = u64::MAX;

impl Command {
    /// A zero command for `drone` at `tick`.
    pub fn zero(drone: u32, tick: u64) -> Self {
        Command {
            tick,
            velocity_mps: [0.0; 3],
            bend_m: [0.0; 3],
            drone,
            status: 0,
            agent_receive_ns: 0,
            agent_done_ns: 0,
            alpha_mps: 0.0,
            slack: 0.0,
            token: [0; 2],
            later_bends_m: [[0.0; 3]; MAX_LATER_BENDS],
            bend_count: 0,
            _reserved: 0,
        }
    }

    /// The meaningful entries of `later_bends_m` (`bend_count - 1`, at most all of them).
    pub fn later_bends(&self) -> &[[f64; 3]] {
        let n = (self.bend_count as usize).saturating_sub(1);
        &self.later_bends_m[..n.min(MAX_LATER_BENDS)]
    }

    /// The HELLO drone `drone`'s agent sends with its session `token` (see [`HELLO_TICK`]).
    pub fn hello(drone: u32, token: [u64; 2]) -> Self {
        Command {
            token,
            ..Command::zero(drone, HELLO_TICK)
        }
    }

    /// True for a HELLO rather than a flight command.
    pub fn is_hello(&self) -> bool {
        self.tick == HELLO_TICK
    }
}

/// Kind of a [`TickReport`]: an ordinary tick.
pub const REPORT_TICK: u32 = 0;
/// Kind of a [`TickReport`]: the body is a world checkpoint.
pub const REPORT_CHECKPOINT: u32 = 1;
/// Kind of a [`TickReport`]: the run has ended; the body is the final summary.
pub const REPORT_DONE: u32 = 2;
/// Kind of a [`TickReport`]: all agents are connected; the world is about to fly tick 0.
pub const REPORT_READY: u32 = 3;
/// Kind of a [`TickReport`]: the world refused to run; the body is the error text.
pub const REPORT_FAILED: u32 = 4;
/// Kind of a [`TickReport`]: a paced world is about to fly `tick` and waits for
/// [`CONTROL_GO`] with that tick (the orchestrator injects process faults in between).
pub const REPORT_BARRIER: u32 = 5;
/// Kind of a [`TickReport`]: this world incarnation holds the single `world/control`
/// subscriber slot; the orchestrator sends control messages only after this report
/// carrying the incarnation's token, so no other process can ever read one.
pub const REPORT_LISTENING: u32 = 6;

/// Per-tick summary from the world to the orchestrator: the user header of every
/// `world/report` sample. The bincode body ([`super::ReportBody`]) carries the details.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[type_name("swarm.TickReport.v2")]
pub struct TickReport {
    /// Tick number.
    pub tick: u64,
    /// `REPORT_*` kind.
    pub kind: u32,
    /// Drones still flying.
    pub live: u32,
    /// Drones arrived so far.
    pub arrived: u32,
    /// Drones lost so far (agent dead or silent past the loss timeout).
    pub lost: u32,
    /// Drone–drone separation losses this tick.
    pub collisions_drone_drone: u32,
    /// Drone–obstacle separation losses this tick.
    pub collisions_drone_obstacle: u32,
    /// Smallest centre distance between two flying drones this tick, in metres (inf if < 2).
    pub min_separation_m: f64,
    /// Smallest drone–obstacle clearance this tick, in metres (inf without obstacles).
    pub min_obstacle_clearance_m: f64,
    /// Wall time from the first frame sent to the last command in, in ns.
    pub makespan_ns: u64,
    /// The world incarnation's session token: the orchestrator drops every report without it.
    pub token: [u64; 2],
}

/// Control kind: agent `drone` was spawned as process `pid`.
pub const CONTROL_AGENT_PID: u32 = 0;
/// Control kind: stop the run now (the world ends it cleanly and reports).
pub const CONTROL_STOP: u32 = 1;
/// Control kind: agent `drone` was killed by the orchestrator (fault injection).
pub const CONTROL_AGENT_KILLED: u32 = 2;
/// Control kind: a paced world may fly `tick` (the answer to [`REPORT_BARRIER`]).
pub const CONTROL_GO: u32 = 3;
/// Drone `drone`'s agent (`pid`, `agent_token`) lives but is stopped by a stall fault: a
/// restarted world knows it (the scan does not flag it) but does not wait for it; it is
/// re-admitted by a [`CONTROL_AGENT_PID`] when continued.
pub const CONTROL_AGENT_STOPPED: u32 = 4;

/// A message from the orchestrator to the world.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, ZeroCopySend)]
#[type_name("swarm.Control.v2")]
pub struct Control {
    /// `CONTROL_*` kind.
    pub kind: u32,
    /// Drone the message is about.
    pub drone: u32,
    /// Process id (for `CONTROL_AGENT_PID`).
    pub pid: u32,
    /// Explicit padding, always 0.
    pub _reserved: u32,
    /// Tick the message refers to.
    pub tick: u64,
    /// The current world incarnation's session token: the world ignores (and records) any
    /// control message without it.
    pub token: [u64; 2],
    /// `CONTROL_AGENT_PID`: the session token given to that agent (its HELLO and every
    /// command must carry it).
    pub agent_token: [u64; 2],
}
