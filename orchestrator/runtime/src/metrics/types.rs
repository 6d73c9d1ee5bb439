//! The keys of `metrics.json` ([`Metrics`]) and the records it lists; their units and
//! meanings are in [`super::defs`] (and docs/metrics.md).
use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};
use swarm_world::protocol::{Collider, FaultKind};

use super::outcome;

/// Percentiles of one latency stage, microseconds.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
pub struct Percentiles {
    /// Samples.
    pub count: u64,
    /// Median.
    pub p50: f64,
    /// 90th percentile.
    pub p90: f64,
    /// 99th percentile.
    pub p99: f64,
    /// 99.9th percentile.
    pub p999: f64,
    /// Maximum.
    pub max: f64,
}

/// One drone's latency summary, microseconds.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
pub struct DroneLatency {
    /// Drone id.
    pub drone: u32,
    /// Compute p50.
    pub compute_p50_us: f64,
    /// Compute p99.
    pub compute_p99_us: f64,
    /// Round trip (world send → world receive) p99.
    pub round_trip_p99_us: f64,
}

/// The metrics of one run (`metrics.json`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
pub struct Metrics {
    /// `completed`, or `agents_lost` when an agent was lost for a reason the fault plan did
    /// not inject ([`outcome`]).
    #[serde(default)]
    pub outcome: outcome::Outcome,
    /// The agents lost without an injected fault, in tick order.
    #[serde(default)]
    pub agents_failed: Vec<outcome::AgentFailure>,
    /// Number of drones.
    pub drones: usize,
    /// Ticks flown.
    pub ticks: u64,
    /// Drones arrived.
    pub arrived: usize,
    /// Drones crashed (`run.on_contact = "crash"`: a body touched an obstacle or another
    /// drone's body); never counted in `arrived`.
    #[serde(default)]
    pub crashed: usize,
    /// Drones crashed into an obstacle.
    #[serde(default)]
    pub crashed_into_obstacle: usize,
    /// Drones crashed into another drone (a contact of two flying drones crashes both).
    #[serde(default)]
    pub crashed_into_drone: usize,
    /// Every crash, in tick order.
    #[serde(default)]
    pub crashes: Vec<CrashEntry>,
    /// Drone–drone separation losses (a pair coming closer than r_min; once per episode).
    pub collisions_drone_drone: u64,
    /// Drone–obstacle separation losses (once per episode).
    pub collisions_drone_obstacle: u64,
    /// Drones held at the arena's boundary (a wall, the ground, the ceiling; once per episode).
    #[serde(default)]
    pub collisions_drone_arena: u64,
    /// Smallest centre distance between two airborne drones, metres (null if never two).
    pub min_separation_m: Option<f64>,
    /// Smallest drone–obstacle clearance, metres (null without obstacles).
    pub min_obstacle_clearance_m: Option<f64>,
    /// The scenario's `r_min`: the separation a loss counts, metres (null in files before it).
    #[serde(default)]
    pub r_min_m: Option<f64>,
    /// Commands for another tick (never applied).
    pub stale_commands: u64,
    /// Commands not applied as sent (non-finite dropped, over-limit clamped) plus stale ones.
    pub rejected_commands: u64,
    /// Agents declared lost.
    pub lost_agents: u64,
    /// Flying drones without a command at a tick (realtime deadline misses; in lockstep only
    /// at the tick an agent is lost).
    pub deadline_misses: u64,
    /// Sim time of the last arrival, seconds (null if none arrived).
    pub makespan_s: Option<f64>,
    /// Mean flown path length of arrived drones divided by their straight start–goal distance.
    pub path_length_ratio: Option<f64>,
    /// Commands whose avoidance problem was infeasible (fallback used).
    pub infeasible_commands: u64,
    /// Commands that needed slack (VR-ORCA).
    pub slack_commands: u64,
    /// Commands after a solver failure.
    pub solver_failures: u64,
    /// Commands whose planner found no path (within `policy.max_bends` bends).
    pub no_path_commands: u64,
    /// Per-drone rejected commands (drone → count), only drones with any.
    pub rejected_by_drone: BTreeMap<u32, u64>,
    /// Hex digest over every tick's positions (f64 bits).
    pub digest: String,
    /// Latency percentiles per stage, microseconds (absent when not profiled).
    pub latency_us: BTreeMap<String, Percentiles>,
    /// Per-drone latency summaries.
    pub latency_per_drone_us: Vec<DroneLatency>,
    /// Every injected fault and every consequence the world detected (lost, restored,
    /// resumed), in tick order.
    #[serde(default)]
    pub faults: Vec<FaultEntry>,
    /// Lost drones whose agent came back (restarted or continued) and flew again.
    #[serde(default)]
    pub restarts: u64,
    /// World restarts from a checkpoint.
    #[serde(default)]
    pub world_restarts: u64,
    /// Realtime deadline misses per drone (drone → count), only drones with any.
    #[serde(default)]
    pub deadline_misses_by_drone: BTreeMap<u32, u64>,
    /// Realtime runs: the world's pacing thread's `sched_fifo`, `cpu_affinity` and
    /// `mlockall`, each `applied` or `refused (reason)` (empty in lockstep).
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub realtime_priorities: BTreeMap<String, String>,
    /// Multi-process runs: the agent sandbox's mode and each layer's state (as in run.json;
    /// docs/isolation.md).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub isolation: Option<crate::sandbox::IsolationReport>,
    /// Each tick with deadline misses and when it was flown (for `swarm bench`'s host/emulator
    /// classification; not written to `metrics.json`).
    #[serde(skip)]
    pub miss_ticks: Vec<MissTick>,
    /// Foreign participants recorded (each once; also listed in `faults` as
    /// `intruder_refused`): see docs/ARCHITECTURE.md, Channels.
    #[serde(default)]
    pub intruders: u64,
    /// Safety monitor and intention consistency (top-level keys of `metrics.json`).
    #[serde(flatten)]
    pub monitor: crate::metrics::monitor::MonitorMetrics,
    /// Which code, command, scenario (hash), policy and seed produced this run.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub provenance: Option<crate::provenance::Provenance>,
}

/// One entry of [`Metrics::crashes`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CrashEntry {
    /// Tick of the record the crash is in (the drone stopped during that tick's step).
    pub tick: u64,
    /// The drone that crashed.
    pub drone: u32,
    /// What it hit (`{"obstacle": k}` or `{"drone": id}`).
    pub hit: Collider,
    /// Where it stopped, metres.
    pub position_m: [f64; 3],
}

impl std::fmt::Display for CrashEntry {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let [x, y, z] = self.position_m;
        write!(
            f,
            "drone {} crashed into {} at tick {} ({x:.2}, {y:.2}, {z:.2}) m",
            self.drone, self.hit, self.tick
        )
    }
}

/// A tick with deadline misses, on the machine's CLOCK_MONOTONIC.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize)]
pub struct MissTick {
    /// Tick.
    pub tick: u64,
    /// Misses counted in it.
    pub misses: u64,
    /// When the world sent the tick's first frame, ns (0 if unknown).
    pub first_send_ns: u64,
    /// When the world gave up waiting for commands (the tick's deadline when it missed), ns.
    pub gave_up_ns: u64,
}

/// The events [`Metrics::faults`] lists (JSON: the event's own tag).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FaultLogEvent {
    /// [`Event::FaultInjected`].
    FaultInjected,
    /// [`Event::AgentLost`].
    AgentLost,
    /// [`Event::AgentRestored`].
    AgentRestored,
    /// [`Event::WorldResumed`].
    WorldResumed,
    /// [`Event::IntruderRefused`].
    IntruderRefused,
}

/// [`FaultEntry::kind`]: JSON a plain name (`kill`, `agent_lost`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum FaultEntryKind {
    /// The fault injected.
    Fault(FaultKind),
    /// The event, for entries that are no injection.
    Event(FaultLogEvent),
}

/// One entry of [`Metrics::faults`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FaultEntry {
    /// Tick of the record the event is in.
    pub tick: u64,
    /// Which event.
    pub event: FaultLogEvent,
    /// The fault kind for `fault_injected`, else the event again.
    pub kind: FaultEntryKind,
    /// The drone it concerns (None for world-wide ones).
    pub drone: Option<u32>,
    /// What happened.
    pub detail: String,
}
