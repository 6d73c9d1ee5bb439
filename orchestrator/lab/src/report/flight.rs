//! The flight player's data, gathered in the report's one pass over the recording: every
//! drone's position and status at a bounded number of frames (every tick of an ordinary run),
//! and, for every event that names drones, those drones' legs at the event's tick (their
//! position, every bend of the path their command reported, the goal), as the recording
//! holds them in `/world/tick`. The page's script (`assets/player.js`) draws them; the JSON
//! is embedded in the page ([`Flight::json`]).
use serde_json::{json, Value};
use swarm_runtime::record::RecordedEvent;
use swarm_world::protocol::report::{TickRecord, NO_DRONE};

/// Most drone positions kept for the player (frames × drones): the frame stride grows
/// beyond it (a 1024-drone run keeps about 60 frames).
pub const MAX_FRAME_POINTS: u64 = 60_000;
/// Most events whose drones' legs are kept (the incidents first: `is_incident`).
pub const MAX_LEG_EVENTS: usize = 20_000;

/// The payload fields that name a drone an event concerns: `a` and `b` of a pair, `drone`
/// of one (a new event kind that names its drones so is shown with their legs unchanged).
const DRONE_FIELDS: [&str; 4] = ["a", "b", "drone", "other"];

/// An event a reader wants to click: losses, contacts, crashes, lost agents (the rings of the
/// trajectory views). Any kind naming a crash or collision counts, so a new kind of that
/// name is one without a change here.
pub fn is_incident(kind: &str) -> bool {
    matches!(kind, "separation_loss" | "obstacle_contact" | "agent_lost")
        || kind.contains("crash")
        || kind.contains("collision")
}

/// The drones an event names (its payload's [`DRONE_FIELDS`]).
pub fn event_drones(e: &RecordedEvent) -> Vec<u32> {
    let mut out = Vec::new();
    for k in DRONE_FIELDS {
        if let Some(d) = e.payload.get(k).and_then(Value::as_u64) {
            let d = d as u32;
            if d != NO_DRONE && !out.contains(&d) {
                out.push(d);
            }
        }
    }
    out
}

/// One drone's legs at an event's tick.
#[derive(Debug, Clone, PartialEq)]
pub struct DroneLegs {
    /// The drone.
    pub drone: u32,
    /// Its position, then every bend its command reported, then the goal; the position
    /// alone when it had no command at that tick.
    pub path_m: Vec<[f64; 3]>,
    /// Whether a command was applied at that tick.
    pub commanded: bool,
}

/// What the player shows.
#[derive(Debug, Default)]
pub struct Flight {
    /// Frame ticks, ascending.
    pub ticks: Vec<u64>,
    /// Simulated time at the start of each frame's tick, s.
    pub t_s: Vec<f64>,
    /// Per frame, every drone's position, m.
    pub positions: Vec<Vec<[f64; 3]>>,
    /// Per frame, every drone's status code.
    pub statuses: Vec<Vec<u8>>,
    /// Per kept event (index into the report's events): the legs of the drones it names.
    pub legs: Vec<Option<Vec<DroneLegs>>>,
    /// Events that name drones whose legs were not kept ([`MAX_LEG_EVENTS`]).
    pub legs_left_out: u64,
    /// The expected ticks until the first tick record, then the frame stride.
    stride: u64,
    goal_m: [f64; 3],
    last: Option<TickRecord>,
    /// Events whose tick has not been read yet (an orchestrator event before its tick):
    /// index, tick, drones.
    pending: Vec<(usize, u64, Vec<u32>)>,
    legs_kept: usize,
}

impl Flight {
    /// A collector for a run of about `expected_ticks` ticks toward `goal_m`.
    pub fn new(expected_ticks: u64, goal_m: [f64; 3]) -> Flight {
        Flight {
            stride: expected_ticks.max(1),
            goal_m,
            ..Flight::default()
        }
    }

    /// Takes one tick record (in file order).
    pub fn tick(&mut self, t: TickRecord) {
        if self.last.is_none() {
            let n = t.drones.len().max(1) as u64;
            self.stride = (self.stride * n).div_ceil(MAX_FRAME_POINTS).max(1);
        }
        if t.tick.is_multiple_of(self.stride) {
            self.push_frame(&t);
        }
        let tick = t.tick;
        let (due, later): (Vec<_>, Vec<_>) = std::mem::take(&mut self.pending)
            .into_iter()
            .filter(|(_, at, _)| *at >= tick)
            .partition(|(_, at, _)| *at == tick);
        self.pending = later;
        for (i, _, drones) in due {
            self.legs[i] = Some(self.legs_at(&t, &drones));
        }
        self.last = Some(t);
    }

    fn push_frame(&mut self, t: &TickRecord) {
        self.ticks.push(t.tick);
        self.t_s.push(t.sim_time_s);
        self.positions
            .push(t.drones.iter().map(|d| d.position_m).collect());
        self.statuses
            .push(t.drones.iter().map(|d| d.status).collect());
    }

    /// Takes the event kept at index `index` of the report's events.
    pub fn event(&mut self, index: usize, e: &RecordedEvent) {
        if self.legs.len() <= index {
            self.legs.resize(index + 1, None);
        }
        let drones = event_drones(e);
        if drones.is_empty() {
            return;
        }
        if self.legs_kept >= MAX_LEG_EVENTS && !is_incident(&e.kind) {
            self.legs_left_out += 1;
            return;
        }
        self.legs_kept += 1;
        match &self.last {
            Some(t) if t.tick == e.tick => {
                let legs = self.legs_at(t, &drones);
                self.legs[index] = Some(legs);
            }
            // Its tick was read before and is gone: the player shows the trajectories.
            Some(t) if t.tick > e.tick => {}
            _ => self.pending.push((index, e.tick, drones)),
        }
    }

    fn legs_at(&self, t: &TickRecord, drones: &[u32]) -> Vec<DroneLegs> {
        drones
            .iter()
            .filter_map(|&d| {
                let r = t.drones.get(d as usize)?;
                let mut path_m = vec![r.position_m];
                if let Some(c) = &r.command {
                    path_m.extend(c.bends());
                    path_m.push(self.goal_m);
                }
                Some(DroneLegs {
                    drone: d,
                    path_m,
                    commanded: r.command.is_some(),
                })
            })
            .collect()
    }

    /// Ends the pass: the last tick is always a frame.
    pub fn finish(&mut self) {
        if let Some(t) = self.last.take() {
            if self.ticks.last() != Some(&t.tick) {
                self.push_frame(&t);
            }
        }
        self.pending.clear();
    }

    /// The frames as JSON: `tick`, `t` (s), `pos` (per frame, x y z of every drone, mm
    /// resolution), `status` (per frame, one status code per drone).
    pub fn frames_json(&self) -> Value {
        let mm = |v: f64| (v * 1000.0).round() / 1000.0;
        let pos: Vec<Vec<f64>> = self
            .positions
            .iter()
            .map(|f| f.iter().flat_map(|p| p.map(mm)).collect())
            .collect();
        json!({
            "tick": self.ticks,
            "t": self.t_s.iter().map(|t| mm(*t)).collect::<Vec<_>>(),
            "pos": pos,
            "status": self.statuses,
        })
    }

    /// The legs of kept event `index` as JSON: `[[drone, commanded, [[x, y, z], …]], …]`
    /// (null when not kept or the event names no drone).
    pub fn legs_json(&self, index: usize) -> Value {
        let mm = |v: f64| (v * 1000.0).round() / 1000.0;
        match self.legs.get(index) {
            Some(Some(legs)) => Value::Array(
                legs.iter()
                    .map(|l| {
                        json!([
                            l.drone,
                            l.commanded,
                            l.path_m.iter().map(|p| p.map(mm)).collect::<Vec<_>>()
                        ])
                    })
                    .collect(),
            ),
            _ => Value::Null,
        }
    }
}
