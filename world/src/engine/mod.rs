//! The tick core shared by the world node and the in-process twin: build the sense frames,
//! take one command per drone, sanitise, step, and describe the tick as a [`TickRecord`].
//! Pure: no I/O, no clocks (timestamps are passed in), so both modes are bit-identical.
use std::sync::Arc;

use nalgebra::Vector3;

use crate::geometry::ObstacleField;
use crate::protocol::{
    Command, DroneRecord, Event, SenseFrame, TickRecord, DRONE_FLYING, FRAME_ARRIVED, FRAME_STOP,
    MAX_NEIGHBOURS,
};
use crate::scenario::Scenario;
use crate::sensing::{
    distort_frame, fill_frame_rows, max_delay, SenseGrid, SenseScratch, SensorFault,
    SensorFaultKind, SensorModel,
};
use crate::sim::{sanitize_command, step_with, Applied, SimState, StepReport, StepScratch};

mod checkpoint;
mod watch;

use watch::{check_bends, command_record, WatchScratch};

pub use crate::protocol::Rejection;

/// Latency stamps of one drone for one tick (monotonic ns, 0 = none).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Stamps {
    /// World published the frame.
    pub world_send_ns: u64,
    /// Agent took the frame.
    pub agent_receive_ns: u64,
    /// Agent finished computing.
    pub agent_done_ns: u64,
    /// World took the command.
    pub world_receive_ns: u64,
}

/// The ground truth and the per-tick bookkeeping of one run.
#[derive(Debug, Clone)]
pub struct Engine {
    scenario: Arc<Scenario>,
    field: Arc<ObstacleField>,
    state: SimState,
    frames: Vec<SenseFrame>,
    last_velocity: Vec<Option<Vector3<f64>>>,
    pending_events: Vec<Event>,
    record_frames: bool,
    /// Sensor fault bursts (noise, dropout, delay) applied when building frames.
    sensor_faults: Vec<SensorFault>,
    /// Past positions, newest first (`[0]` = one tick ago), kept for sensor delay.
    history: std::collections::VecDeque<Vec<[f64; 3]>>,
    /// Buffers reused every tick, so a steady-state tick allocates nothing.
    scratch: TickScratch,
    /// Whether [`Engine::apply`] runs the Section VI monitor on the reported bends (its
    /// events feed the metrics, never the flight: off, the digest is the same).
    monitor: bool,
    /// Rows per frame: [`MAX_NEIGHBOURS`], or the nearest K for a learner's environment.
    frame_rows: usize,
    /// Drones sensed per frame as a full frame counts them (a record's `sensed`).
    sensed: Vec<u32>,
}

/// The per-tick working memory of an [`Engine`]: no state, only capacity.
#[derive(Debug, Clone, Default)]
struct TickScratch {
    grid: SenseGrid,
    sense: SenseScratch,
    applied: Vec<Applied>,
    monitor: WatchScratch,
    step: StepScratch,
    /// The drone records of the last record handed back through [`Engine::recycle`].
    drones: Vec<DroneRecord>,
}

impl Engine {
    /// A fresh engine at tick 0.
    pub fn new(scenario: Arc<Scenario>, record_frames: bool) -> Self {
        let state = SimState::new(&scenario);
        Self::from_state(scenario, state, record_frames)
    }

    /// An engine resumed from a checkpointed state.
    pub fn from_state(scenario: Arc<Scenario>, state: SimState, record_frames: bool) -> Self {
        let field = Arc::new(ObstacleField::new(&scenario.obstacles));
        let n = scenario.drones();
        Engine {
            frames: (0..n as u32).map(SenseFrame::empty).collect(),
            last_velocity: vec![None; n],
            pending_events: Vec::new(),
            scenario,
            field,
            state,
            record_frames,
            sensor_faults: Vec::new(),
            history: std::collections::VecDeque::new(),
            scratch: TickScratch {
                monitor: WatchScratch::with_capacity(n),
                ..TickScratch::default()
            },
            monitor: true,
            frame_rows: MAX_NEIGHBOURS,
            sensed: vec![0; n],
        }
    }

    /// Turns the Section VI monitor of the reported bends on (the default) or off. It only
    /// adds events to the tick records; a learner's environment that reports no real bends
    /// turns it off (most of a tick's cost at 64 drones: segment–obstacle queries per pair).
    pub fn set_monitor(&mut self, on: bool) {
        self.monitor = on;
    }

    /// Builds frames of only the nearest `rows` neighbours (at most [`MAX_NEIGHBOURS`], the
    /// default): each frame is the full frame's first `rows` rows, bit for bit, with the rest
    /// counted in `neighbours_dropped`, and the records' `sensed` counts are a full frame's.
    /// For a learner's environment that observes K neighbours (sorting every drone in range
    /// was most of its tick); the flight is the same (frames do not move drones). While a
    /// dropout fault is active the frames are full (dropping rows changes which are nearest).
    /// Not for a node: its agents receive what [`Engine::frame`] holds.
    pub fn set_frame_rows(&mut self, rows: usize) {
        self.frame_rows = rows.clamp(1, MAX_NEIGHBOURS);
    }

    pub fn scenario(&self) -> &Arc<Scenario> {
        &self.scenario
    }

    /// The obstacle field.
    pub fn field(&self) -> &Arc<ObstacleField> {
        &self.field
    }

    /// The ground truth.
    pub fn state(&self) -> &SimState {
        &self.state
    }

    /// The current tick (the one the next frames belong to).
    pub fn tick(&self) -> u64 {
        self.state.tick
    }

    /// Number of drones.
    pub fn drones(&self) -> usize {
        self.frames.len()
    }

    /// True once no drone flies under its agent's command or `max_ticks` is reached.
    pub fn is_finished(&self) -> bool {
        self.state.tick >= self.scenario.max_ticks
            || !(0..self.drones()).any(|i| self.expects_command(i))
    }

    /// True when drone `i` is flying under its agent's command this tick.
    pub fn expects_command(&self, i: usize) -> bool {
        self.state.status[i] == DRONE_FLYING
    }

    /// Marks drone `i` as lost (its agent died or went silent); it behaves per `on_agent_loss`.
    pub fn mark_lost(&mut self, i: usize, reason: &str) {
        if self.state.mark_lost(i) {
            self.pending_events.push(Event::AgentLost {
                drone: i as u32,
                reason: reason.to_string(),
            });
        }
    }

    /// Adds an event to this tick's record (e.g. a refused intruder).
    pub fn push_event(&mut self, event: Event) {
        self.pending_events.push(event);
    }

    /// Builds every drone's frame for the current tick. Drones that no longer fly get a
    /// frame with `FRAME_STOP` (and `FRAME_ARRIVED` when they arrived).
    pub fn build_frames(&mut self) -> &[SenseFrame] {
        self.sensor_fault_events();
        // The grid pays off once the linear scan (N² per tick) costs more than building it.
        let grid = if self.frames.len() > 64 {
            self.scratch.grid.rebuild(&self.state, &self.scenario);
            Some(&self.scratch.grid)
        } else {
            None
        };
        let tick = self.state.tick;
        let dropping = self
            .sensor_faults
            .iter()
            .any(|f| f.active(tick) && matches!(f.kind, SensorFaultKind::Dropout(p) if p > 0.0));
        let rows = if dropping {
            MAX_NEIGHBOURS
        } else {
            self.frame_rows
        };
        for i in 0..self.frames.len() {
            let frame = &mut self.frames[i];
            if self.state.status[i] == DRONE_FLYING {
                fill_frame_rows(
                    &self.state,
                    &self.scenario,
                    &SensorModel::Perfect,
                    grid,
                    i,
                    frame,
                    &mut self.scratch.sense,
                    rows,
                );
                frame.flags = 0;
                if !self.sensor_faults.is_empty() {
                    distort_frame(
                        &self.sensor_faults,
                        self.scenario.seed,
                        &self.history,
                        i,
                        frame,
                    );
                }
                // A partial frame drops no row after selection: in range = rows + dropped.
                self.sensed[i] = if rows < MAX_NEIGHBOURS {
                    (frame.neighbour_count + frame.neighbours_dropped).min(MAX_NEIGHBOURS as u32)
                } else {
                    frame.neighbour_count
                };
            } else {
                frame.tick = self.state.tick;
                frame.neighbour_count = 0;
                frame.neighbours_dropped = 0;
                frame.flags = FRAME_STOP
                    | if self.state.status[i] == crate::protocol::DRONE_ARRIVED {
                        FRAME_ARRIVED
                    } else {
                        0
                    };
                self.sensed[i] = 0;
            }
        }
        let keep = max_delay(&self.sensor_faults);
        if keep > 0 {
            // The oldest snapshot's buffer becomes the newest: no allocation once full.
            let mut past = if self.history.len() >= keep {
                self.history.pop_back().unwrap_or_default()
            } else {
                Vec::new()
            };
            past.clear();
            past.extend(self.state.positions_m.iter().map(|p| [p.x, p.y, p.z]));
            self.history.push_front(past);
            self.history.truncate(keep);
        }
        &self.frames
    }

    /// The frame of drone `i` built by the last [`Engine::build_frames`].
    pub fn frame(&self, i: usize) -> &SenseFrame {
        &self.frames[i]
    }

    /// Mutable access to drone `i`'s frame (the node stamps the send time).
    pub fn frame_mut(&mut self, i: usize) -> &mut SenseFrame {
        &mut self.frames[i]
    }

    /// Applies one command (or none) per drone, steps the world by `dt` and describes the
    /// tick. `commands[i]` must already be for the current tick (the node drops stale ones
    /// and reports them through `rejections`).
    pub fn apply(
        &mut self,
        commands: &[Option<Command>],
        stamps: &[Stamps],
        rejections: &[(u32, Rejection)],
        world_step_ns: u64,
    ) -> (TickRecord, StepReport) {
        let tick = self.state.tick;
        let sim_time_s = self.state.sim_time_s;
        let n = self.drones();
        let mut events = std::mem::take(&mut self.pending_events);
        for &(drone, why) in rejections {
            events.push(rejected(drone, why));
        }
        let mut applied = std::mem::take(&mut self.scratch.applied);
        applied.clear();
        let mut drones = std::mem::take(&mut self.scratch.drones);
        drones.truncate(n);
        drones.reserve(n - drones.len());
        for i in 0..n {
            // A command in another drone's name is never applied nor recorded as this drone's.
            let command = match commands.get(i).copied().flatten() {
                Some(c) if c.drone as usize != i => {
                    events.push(rejected(i as u32, Rejection::WrongDrone));
                    None
                }
                other => other,
            };
            let mut act = Applied::Missing;
            if let (Some(c), true) = (command, self.expects_command(i)) {
                let checked = check_bends(&c).and_then(|()| {
                    sanitize_command(c.velocity_mps, self.scenario.v_max_mps)
                        .map_err(|_| Rejection::NonFinite)
                });
                match checked {
                    Ok((v, clamped)) => {
                        if clamped.is_some() {
                            events.push(rejected(i as u32, Rejection::OverLimit));
                        }
                        act = Applied::Command(v);
                        self.last_velocity[i] = Some(v);
                    }
                    Err(why) => events.push(rejected(i as u32, why)),
                }
            }
            applied.push(act);
            let frame = &self.frames[i];
            let s = stamps.get(i).copied().unwrap_or_default();
            // A recycled record's neighbour list is refilled in place.
            let mut neighbours = drones
                .get_mut(i)
                .map(|d| std::mem::take(&mut d.neighbours))
                .unwrap_or_default();
            neighbours.clear();
            if self.record_frames && self.state.status[i] == DRONE_FLYING {
                neighbours.extend(
                    frame
                        .neighbours()
                        .iter()
                        .map(|nb| (nb.id, nb.relative_position_m)),
                );
            }
            let record = DroneRecord {
                position_m: self.state.positions_m[i].into(),
                velocity_mps: [0.0; 3],
                status: self.state.status[i],
                command: command.as_ref().map(command_record),
                sensed: self.sensed[i],
                neighbours,
                timestamps_ns: [
                    s.world_send_ns,
                    s.agent_receive_ns,
                    s.agent_done_ns,
                    s.world_receive_ns,
                ],
            };
            match drones.get_mut(i) {
                Some(d) => *d = record,
                None => drones.push(record),
            }
        }
        // The safety monitor: positions at the start of the tick, the bends just reported.
        let mut monitor_scratch = std::mem::take(&mut self.scratch.monitor);
        if self.monitor {
            self.watch(commands, &mut monitor_scratch);
        } else {
            monitor_scratch.events.clear();
        }
        let mut step_scratch = std::mem::take(&mut self.scratch.step);
        let report = step_with(
            &mut self.state,
            &self.scenario,
            &self.field,
            &applied,
            &mut step_scratch,
        );
        for (i, d) in drones.iter_mut().enumerate() {
            d.velocity_mps = self.state.velocities_mps[i].into();
        }
        events.extend(report.events.iter().cloned());
        events.append(&mut monitor_scratch.events);
        self.scratch.monitor = monitor_scratch;
        self.scratch.step = step_scratch;
        self.scratch.applied = applied;
        let record = TickRecord {
            tick,
            sim_time_s,
            drones,
            events,
            world_step_ns,
            makespan_ns: 0,
            min_separation_m: report.min_separation_m,
            min_obstacle_clearance_m: report.min_obstacle_clearance_m,
        };
        (record, report)
    }
}

impl Engine {
    /// Hands back a record of [`Engine::apply`] once it has been consumed, so the next tick
    /// refills its buffers instead of allocating new ones (without it, each tick allocates
    /// the record's drone list).
    pub fn recycle(&mut self, record: TickRecord) {
        self.scratch.drones = record.drones;
        let mut events = record.events;
        events.clear();
        events.append(&mut self.pending_events);
        self.pending_events = events;
    }
}

fn rejected(drone: u32, reason: Rejection) -> Event {
    Event::CommandRejected { drone, reason }
}
