//! The ground-truth step: apply one command (or none) per drone, integrate `dt` with the
//! scenario's dynamics, check separations, record arrivals. Pure: no I/O, no clock, no
//! randomness but a quadrotor's gusts (draws keyed by seed, drone and tick, no RNG state), so
//! the world node and the in-process mode produce bit-identical runs.
mod arena;
mod crash;
mod dynamics;
pub mod quadrotor;
mod separation;
mod state;

use nalgebra::Vector3;

pub use dynamics::integrate;
pub use quadrotor::QuadState;
pub use state::{CheckpointError, SimState};

use crate::geometry::{segment_point_distance_m, ObstacleField};
use crate::protocol::{
    Event, DRONE_ARRIVED, DRONE_CRASHED, DRONE_FLYING, DRONE_LOST, DRONE_REMOVED,
};
use crate::scenario::{DynamicsModel, OnAgentLoss, OnContact, Scenario};

/// What the world applies to one drone this tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Applied {
    /// A sanitized velocity command, m/s.
    Command(Vector3<f64>),
    /// No usable command: a flying drone holds its last command; a lost drone behaves per
    /// `on_agent_loss`. (On a realtime miss with `on_miss = "zero"` the node passes
    /// `Command(0)` instead.)
    Missing,
}

/// What one step found.
#[derive(Debug, Clone, PartialEq)]
pub struct StepReport {
    /// Events of this tick: crashes (by drone), separation losses (by pair), obstacle
    /// contacts (by drone, then obstacle), arena contacts and arrivals (by drone).
    pub events: Vec<Event>,
    /// Drone–drone separation losses that began this tick.
    pub collisions_drone_drone: u32,
    /// Drone–obstacle contacts that began this tick.
    pub collisions_drone_obstacle: u32,
    /// Drone–arena contacts (held at a wall, the ground or the ceiling) that began this tick.
    pub collisions_drone_arena: u32,
    /// Smallest centre distance between two airborne drones during this tick, metres
    /// (+inf with fewer than two).
    pub min_separation_m: f64,
    /// Smallest drone–obstacle clearance during this tick, metres (+inf without obstacles).
    pub min_obstacle_clearance_m: f64,
    /// Drones that arrived this tick.
    pub arrived: u32,
    /// Drones that crashed this tick (`run.on_contact = "crash"`).
    pub crashed: u32,
    /// Drones flying under their agents' commands after this tick.
    pub live: u32,
}

/// Checks an agent's velocity command before it is applied: a non-finite one is refused
/// (never applied), one over `v_max_mps` is scaled down to it, keeping its direction.
pub fn sanitize_command(
    v: [f64; 3],
    v_max_mps: f64,
) -> Result<(Vector3<f64>, Option<&'static str>), &'static str> {
    if !v.iter().all(|x| x.is_finite()) {
        return Err("non-finite velocity");
    }
    let v = Vector3::from(v);
    let speed = v.norm();
    // A command exactly at the limit may come out a few ulps over it after normalising;
    // that is not a violation worth clamping or counting.
    if speed <= v_max_mps * (1.0 + 1e-12) {
        return Ok((v, None));
    }
    // Normalise through the largest component first: the norm of a huge finite vector can
    // overflow to infinity and would lose the direction.
    let biggest = v.amax();
    let unit = (v / biggest).normalize();
    let limit = if v_max_mps.is_finite() && v_max_mps > 0.0 {
        v_max_mps
    } else {
        0.0
    };
    Ok((unit * limit, Some("over speed limit, clamped")))
}

/// The buffers of [`step_with`], kept across ticks so that a steady-state step allocates
/// nothing.
#[derive(Debug, Clone, Default)]
pub struct StepScratch {
    prev: Vec<Vector3<f64>>,
    airborne: Vec<usize>,
    sweep: Vec<(f64, f64, usize)>,
    /// (lower bound of the obstacle clearance, drone) of the obstacle check.
    clearance_order: Vec<(f64, usize)>,
}

/// [`step_with`] with fresh buffers.
pub fn step(
    state: &mut SimState,
    scenario: &Scenario,
    field: &ObstacleField,
    applied: &[Applied],
) -> StepReport {
    step_with(state, scenario, field, applied, &mut StepScratch::default())
}

/// Advances `state` by one tick of `scenario.dt_s`. `applied[i]` is drone i's input (missing
/// entries count as [`Applied::Missing`]). Separation is checked along each drone's motion
/// during the tick (straight segments), among the drones in the airspace at its start;
/// with `run.on_contact = "crash"` a drone whose body touches an obstacle or another drone's
/// body stops there and crashes (`crash`), and separation is checked on the segments as
/// clipped; arrival is the segment coming within the goal radius of the goal centre (a drone
/// that crashed in the tick does not arrive in it).
pub fn step_with(
    state: &mut SimState,
    scenario: &Scenario,
    field: &ObstacleField,
    applied: &[Applied],
    scratch: &mut StepScratch,
) -> StepReport {
    let n = state.drones();
    let dt = scenario.dt_s;
    let StepScratch {
        prev,
        airborne,
        sweep,
        clearance_order,
    } = scratch;
    prev.clear();
    prev.extend_from_slice(&state.positions_m);
    let lost_land = scenario.run.on_agent_loss == OnAgentLoss::Land;
    let mut held_at: Vec<(u32, &'static str)> = Vec::new();
    // Ideal and lag: the model itself. A quadrotor needs its states, which `SimState::new` and
    // `from_checkpoint` always give it (a state of another scenario flies its envelope).
    let velocity_model = scenario.dynamics.planning();
    let quad = match &scenario.dynamics {
        DynamicsModel::Quadrotor(q) if state.quadrotor.len() == n => Some(q),
        _ => None,
    };
    for i in 0..n {
        if state.status[i] == DRONE_LOST && lost_land {
            state.status[i] = DRONE_REMOVED;
            state.in_airspace[i] = false;
        }
        let v_old = state.velocities_mps[i];
        // What the drone flies toward: its command; a lost quadrotor's controller goes on
        // (hover: toward rest, drift: its last command). None: it does not move.
        let target = match state.status[i] {
            DRONE_FLYING => {
                let cmd = match applied.get(i) {
                    Some(Applied::Command(c)) => {
                        match sanitize_command([c.x, c.y, c.z], scenario.v_max_mps) {
                            Ok((c, _)) => Some(c),
                            Err(_) => None,
                        }
                    }
                    _ => None,
                };
                let cmd = cmd.unwrap_or_else(|| {
                    state.held_commands += 1;
                    state.last_command_mps[i]
                });
                state.last_command_mps[i] = cmd;
                Some(cmd)
            }
            DRONE_LOST if quad.is_some() => Some(match scenario.run.on_agent_loss {
                OnAgentLoss::Drift => state.last_command_mps[i],
                OnAgentLoss::Hover | OnAgentLoss::Land => Vector3::zeros(),
            }),
            _ => None,
        };
        let (v, dp) = match (target, quad) {
            (Some(cmd), Some(q)) => {
                let key = quadrotor::GustKey {
                    seed: scenario.seed,
                    drone: i,
                    tick: state.tick,
                };
                quadrotor::fly(q, &mut state.quadrotor[i], v_old, cmd, dt, key)
            }
            (Some(cmd), None) => integrate(&velocity_model, dt, v_old, cmd),
            (None, _) => match (state.status[i], scenario.run.on_agent_loss) {
                (DRONE_LOST, OnAgentLoss::Drift) => (v_old, v_old * dt),
                _ => (Vector3::zeros(), Vector3::zeros()),
            },
        };
        let mut v = v;
        let mut p = state.positions_m[i] + dp;
        let moved_m = match arena::contain(&scenario.arena, &mut p, &mut v) {
            Some(face) => {
                held_at.push((i as u32, face));
                (p - state.positions_m[i]).norm()
            }
            None => dp.norm(),
        };
        state.path_length_m[i] += moved_m;
        state.velocities_mps[i] = v;
        state.positions_m[i] = p;
    }

    airborne.clear();
    airborne.extend((0..n).filter(|&i| state.in_airspace[i]));
    let r_min = scenario.r_min_m;
    let next = &state.positions_m;
    // Pairs within the hysteresis band stay in contact; only a pair below r_min that was not
    // in contact is a new loss (an episode ends above r_min + hysteresis).
    let hold_m = r_min + crate::monitor::LOSS_HYSTERESIS_M;
    let (mut pairs, mut min_sep) =
        separation::drone_pairs_with(prev, next, airborne, hold_m, sweep);
    let (mut contacts, mut min_clear) =
        separation::obstacle_contacts(prev, next, airborne, field, r_min, clearance_order);

    let mut events = Vec::new();
    let mut crashed = 0;
    if scenario.run.on_contact == OnContact::Crash {
        let bodies = crash::Bodies {
            prev,
            next,
            airborne,
            status: &state.status,
            radius_m: scenario.body_radius_m,
        };
        let crashes = crash::find(&bodies, field, &pairs, &contacts);
        if !crashes.is_empty() {
            let stops: Vec<Vector3<f64>> =
                crashes.iter().map(|c| bodies.at(c.drone, c.t)).collect();
            for (c, stop) in crashes.iter().zip(stops) {
                let i = c.drone;
                let p0 = prev[i];
                state.path_length_m[i] += (stop - p0).norm() - (state.positions_m[i] - p0).norm();
                state.positions_m[i] = stop;
                state.velocities_mps[i] = Vector3::zeros();
                state.status[i] = DRONE_CRASHED;
                events.push(Event::Crashed {
                    drone: i as u32,
                    hit: c.hit,
                    position_m: [stop.x, stop.y, stop.z],
                });
            }
            crashed = crashes.len() as u32;
            state.crashed += crashed;
            // Separation as flown: the crashed drones' segments end where they stopped.
            let next = &state.positions_m;
            (pairs, min_sep) = separation::drone_pairs_with(prev, next, airborne, hold_m, sweep);
            (contacts, min_clear) =
                separation::obstacle_contacts(prev, next, airborne, field, r_min, clearance_order);
        }
    }
    let mut new_pairs = 0;
    for &(a, b, d) in &pairs {
        if d < r_min && state.drone_contacts.binary_search(&(a, b)).is_err() {
            new_pairs += 1;
            events.push(Event::SeparationLoss {
                a,
                b,
                distance_m: d,
            });
        }
    }
    let mut new_contacts = 0;
    for &(drone, obstacle, d) in &contacts {
        if state
            .obstacle_contacts
            .binary_search(&(drone, obstacle))
            .is_err()
        {
            new_contacts += 1;
            events.push(Event::ObstacleContact {
                drone,
                obstacle,
                clearance_m: d,
            });
        }
    }
    let mut new_arena = 0;
    for &(drone, face) in &held_at {
        if state.arena_contacts.binary_search(&drone).is_err() {
            new_arena += 1;
            events.push(Event::ArenaContact {
                drone,
                face: face.to_string(),
            });
        }
    }
    state.arena_contacts.clear();
    state.arena_contacts.extend(held_at.iter().map(|&(d, _)| d));
    state.arena_contact_count += new_arena as u64;
    // Refilled in place: contacts that last many ticks cost no allocation per tick.
    pairs.retain(|&(a, b, d)| d < r_min || state.drone_contacts.binary_search(&(a, b)).is_ok());
    state.drone_contacts.clear();
    state
        .drone_contacts
        .extend(pairs.iter().map(|&(a, b, _)| (a, b)));
    state.obstacle_contacts.clear();
    state
        .obstacle_contacts
        .extend(contacts.iter().map(|&(a, b, _)| (a, b)));
    state.separation_losses += new_pairs as u64;
    state.obstacle_contact_count += new_contacts as u64;
    state.min_separation_m = state.min_separation_m.min(min_sep);
    state.min_obstacle_clearance_m = state.min_obstacle_clearance_m.min(min_clear);

    let goal = Vector3::from(scenario.goal.centre_m);
    let mut arrived = 0;
    for (i, from) in prev.iter().enumerate() {
        let to = &state.positions_m[i];
        if state.status[i] == DRONE_FLYING
            && segment_point_distance_m(from, to, &goal) <= scenario.goal.radius_m
        {
            state.status[i] = DRONE_ARRIVED;
            state.arrival_tick[i] = Some(state.tick);
            if scenario.goal.land_on_arrival {
                state.in_airspace[i] = false;
            }
            arrived += 1;
            events.push(Event::Arrived { drone: i as u32 });
        }
    }
    state.arrived += arrived;
    state.tick += 1;
    state.sim_time_s = state.tick as f64 * dt;
    StepReport {
        events,
        collisions_drone_drone: new_pairs,
        collisions_drone_obstacle: new_contacts,
        collisions_drone_arena: new_arena,
        min_separation_m: min_sep,
        min_obstacle_clearance_m: min_clear,
        arrived,
        crashed,
        live: state.live(),
    }
}
