//! One episode: an engine stepped with the learner's velocity commands, its run metrics
//! and digest accumulated from the same tick records `swarm run` writes.
use std::sync::Arc;

use swarm_runtime::metrics::{Metrics, MetricsAccumulator};
use swarm_runtime::plan::{kill_draw, Fault};
use swarm_world::engine::{Engine, Stamps};
use swarm_world::protocol::{Command, DRONE_FLYING};

use crate::error::EnvError;
use crate::obs::EnvObs;
use crate::reward::{events_of, reward, DroneEvents};
use crate::spec::EnvSpec;
use crate::summary::EpisodeSummary;

/// What an episode accumulates from its tick records.
enum Outcome {
    /// The run's metrics, as `swarm run` computes them (monitor on).
    Full(Box<MetricsAccumulator>),
    /// Counts and the digest (monitor off).
    Summary(Box<EpisodeSummary>),
}

/// An episode's outcome once it is over.
#[derive(Debug, Clone)]
pub enum Finished {
    Full(Box<Metrics>),
    Summary(Box<EpisodeSummary>),
}

impl Finished {
    /// The digest of the flight.
    pub fn digest(&self) -> &str {
        match self {
            Finished::Full(m) => &m.digest,
            Finished::Summary(s) => &s.digest,
        }
    }

    /// As JSON: metrics.json's text, or the summary's.
    pub fn to_json(&self) -> String {
        let text = match self {
            Finished::Full(m) => serde_json::to_string(m),
            Finished::Summary(s) => serde_json::to_string(s),
        };
        text.unwrap_or_else(|e| format!("{{\"error\": \"{e}\"}}"))
    }
}

/// One environment's episode.
pub struct Episode {
    engine: Engine,
    outcome: Outcome,
    seed: u64,
    goal_m: [f64; 3],
    distance_m: Vec<f64>,
    events: Vec<DroneEvents>,
    commands: Vec<Option<Command>>,
    stamps: Vec<Stamps>,
    was_active: Vec<bool>,
    finished: Option<Finished>,
}

impl Episode {
    /// A fresh episode of `spec` at `seed`, at tick 0 (its frames built).
    pub fn new(spec: &EnvSpec, seed: u64) -> Result<Self, EnvError> {
        let scenario = Arc::new(spec.scenario(seed)?);
        let n = scenario.drones();
        let mut engine = Engine::new(scenario.clone(), false);
        engine.set_sensor_faults(spec.faults.iter().filter_map(Fault::sensor).collect());
        engine.set_monitor(spec.full_metrics);
        // The observation holds the nearest K: frames of K rows are its rows, bit for bit.
        engine.set_frame_rows(spec.max_neighbours);
        let goal_m = scenario.goal.centre_m;
        let distance_m = scenario
            .starts_m
            .iter()
            .map(|p| distance(*p, goal_m))
            .collect();
        let outcome = if spec.full_metrics {
            Outcome::Full(Box::new(MetricsAccumulator::new(&scenario)))
        } else {
            Outcome::Summary(Box::new(EpisodeSummary::new(n, scenario.dt_s)))
        };
        let mut episode = Episode {
            engine,
            outcome,
            seed,
            goal_m,
            distance_m,
            events: vec![DroneEvents::default(); n],
            commands: vec![None; n],
            stamps: vec![Stamps::default(); n],
            was_active: vec![false; n],
            finished: None,
        };
        episode.engine.build_frames();
        Ok(episode)
    }

    /// The seed it flies.
    pub fn seed(&self) -> u64 {
        self.seed
    }

    /// True once no drone flies under command or the tick limit is reached.
    pub fn is_done(&self) -> bool {
        self.finished.is_some()
    }

    /// The current tick (the one the observation belongs to).
    pub fn tick(&self) -> u64 {
        self.engine.tick()
    }

    /// The engine (ground truth, scenario, frames), read-only.
    pub fn engine(&self) -> &Engine {
        &self.engine
    }

    /// The outcome once done: the run's metrics (as `swarm run` writes metrics.json) with
    /// `full_metrics`, else the summary.
    pub fn finished(&self) -> Option<&Finished> {
        self.finished.as_ref()
    }

    /// The run's metrics once done (`full_metrics` only).
    pub fn metrics(&self) -> Option<&Metrics> {
        match &self.finished {
            Some(Finished::Full(m)) => Some(m),
            _ => None,
        }
    }

    /// The digest so far (the run's digest once done).
    pub fn digest(&self) -> String {
        match (&self.finished, &self.outcome) {
            (Some(f), _) => f.digest().to_string(),
            (None, Outcome::Full(acc)) => acc.finish().digest,
            (None, Outcome::Summary(s)) => s.digest.clone(),
        }
    }

    /// Drone i's events of the last step.
    pub fn events(&self) -> &[DroneEvents] {
        &self.events
    }

    /// Writes the current observation of every drone.
    pub fn observe(&self, obs: &mut EnvObs<'_>) {
        for i in 0..self.engine.drones() {
            let active = !self.is_done() && self.engine.expects_command(i);
            obs.write(i, self.engine.frame(i), self.goal_m, active);
        }
    }

    /// Applies `actions_mps` (N × 3 velocities; a drone that does not fly ignores its row)
    /// for one tick, writes each drone's reward, and builds the next frames. A done episode
    /// gives zero rewards and stays as it is.
    pub fn step(&mut self, spec: &EnvSpec, actions_mps: &[f64], rewards: &mut [f64]) {
        rewards.fill(0.0);
        if self.is_done() {
            self.events.fill(DroneEvents::default());
            return;
        }
        let n = self.engine.drones();
        for i in 0..n {
            let active = self.engine.expects_command(i);
            self.was_active[i] = active;
            self.commands[i] = active.then(|| {
                let frame = self.engine.frame(i);
                let v = &actions_mps[i * 3..i * 3 + 3];
                // What the Python SDK sends for a bare velocity (`bend_m` defaults to the
                // goal centre), so the run's metrics match too, not only its digest.
                Command {
                    velocity_mps: [v[0], v[1], v[2]],
                    bend_m: self.goal_m,
                    ..Command::zero(i as u32, frame.tick)
                }
            });
        }
        let (record, _) = self.engine.apply(&self.commands, &self.stamps, &[], 0);
        match &mut self.outcome {
            Outcome::Full(acc) => acc.absorb(&record),
            Outcome::Summary(s) => s.absorb(&record),
        }
        events_of(&record, &mut self.events);
        for i in 0..n {
            // The record holds the positions at the start of the tick; the state, the new ones.
            let after = distance(self.engine.state().positions_m[i].into(), self.goal_m);
            rewards[i] = reward(
                &spec.rewards,
                self.was_active[i],
                self.distance_m[i],
                after,
                &self.events[i],
            );
            self.distance_m[i] = after;
        }
        let tick = record.tick;
        self.engine.recycle(record);
        self.inject_kills(spec, tick);
        if self.engine.is_finished() {
            self.finished = Some(match &self.outcome {
                Outcome::Full(acc) => Finished::Full(Box::new(acc.finish())),
                Outcome::Summary(s) => Finished::Summary(s.clone()),
            });
        } else {
            self.engine.build_frames();
        }
    }

    /// The fault plan's kills after `tick`: the drone is lost at once (a world that detects
    /// a dead agent does so a few ticks later, depending on its loss timeout).
    fn inject_kills(&mut self, spec: &EnvSpec, tick: u64) {
        for f in &spec.faults {
            match *f {
                Fault::Kill { drone, tick: t } if t == tick => {
                    self.engine
                        .mark_lost(drone as usize, &format!("killed by fault {f}"));
                }
                Fault::RandomKill { rate, .. } => {
                    for i in 0..self.engine.drones() {
                        if self.engine.state().status[i] == DRONE_FLYING
                            && kill_draw(self.engine.scenario().seed, i as u32, tick) < rate
                        {
                            self.engine.mark_lost(i, &format!("killed by fault {f}"));
                        }
                    }
                }
                _ => {}
            }
        }
    }
}

fn distance(a: [f64; 3], b: [f64; 3]) -> f64 {
    let d = [a[0] - b[0], a[1] - b[1], a[2] - b[2]];
    (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt()
}
