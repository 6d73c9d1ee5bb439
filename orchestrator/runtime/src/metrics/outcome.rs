//! Whether a run's figures are results: a drone whose agent was lost for a reason the fault
//! plan did not inject (it crashed, exited, answered badly or went silent) makes the run
//! `agents_lost`, which `swarm run` and `swarm sweep` report as a failure unless the study
//! allows it (`--allow-lost-agents`). Made from the tick records alone, so a replay agrees.
use serde::{Deserialize, Serialize};
#[cfg(test)]
use swarm_world::protocol::FaultKind;
use swarm_world::protocol::{Event, TickRecord};

/// How a run ended (`metrics.json`'s `outcome`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Outcome {
    /// Every agent the fault plan did not take flew to the end.
    #[default]
    Completed,
    /// At least one agent was lost for a reason the fault plan did not inject.
    AgentsLost,
}

impl Outcome {
    /// Its `metrics.json` name.
    pub fn name(self) -> &'static str {
        match self {
            Outcome::Completed => "completed",
            Outcome::AgentsLost => "agents_lost",
        }
    }
}

/// An agent lost without an injected fault (`metrics.json`'s `agents_failed`).
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct AgentFailure {
    /// The drone whose agent it was.
    pub drone: u32,
    /// The tick at which the world declared it lost.
    pub tick: u64,
    /// The world's reason (the agent's own error is in its log; `swarm run` prints it).
    pub reason: String,
}

impl std::fmt::Display for AgentFailure {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "drone {}: agent lost at tick {}: {}",
            self.drone, self.tick, self.reason
        )
    }
}

/// Follows each drone's agent through the records.
#[derive(Debug, Clone, Default)]
pub struct OutcomeAccumulator {
    /// The fault plan took the drone's current agent (killed or stopped it) and no agent
    /// of it has been verified since.
    taken: Vec<bool>,
    failures: Vec<AgentFailure>,
}

impl OutcomeAccumulator {
    /// Over `n` drones.
    pub fn new(n: usize) -> Self {
        OutcomeAccumulator {
            taken: vec![false; n],
            failures: Vec::new(),
        }
    }

    /// Takes one record's events. The orchestrator appends the faults it injected before
    /// a tick after the world's events of that tick, so a record is read in three passes:
    /// verified agents first, then the injections, then the losses they explain.
    pub fn record(&mut self, r: &TickRecord) {
        for e in &r.events {
            if let Event::AgentRestored { drone, .. } = e {
                if let Some(t) = self.taken.get_mut(*drone as usize) {
                    *t = false;
                }
            }
        }
        for e in &r.events {
            // A restart kills the old agent first (its own `kill` event).
            if let Event::FaultInjected { fault, drone, .. } = e {
                if let (true, Some(t)) =
                    (fault.takes_the_agent(), self.taken.get_mut(*drone as usize))
                {
                    *t = true;
                }
            }
        }
        for e in &r.events {
            if let Event::AgentLost { drone, reason } = e {
                if !self.taken.get(*drone as usize).copied().unwrap_or(false) {
                    self.failures.push(AgentFailure {
                        drone: *drone,
                        tick: r.tick,
                        reason: reason.clone(),
                    });
                }
            }
        }
    }

    /// The outcome so far and the failures, in tick order.
    pub fn finish(&self) -> (Outcome, Vec<AgentFailure>) {
        let outcome = if self.failures.is_empty() {
            Outcome::Completed
        } else {
            Outcome::AgentsLost
        };
        (outcome, self.failures.clone())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn record(tick: u64, events: Vec<Event>) -> TickRecord {
        TickRecord {
            tick,
            sim_time_s: tick as f64 * 0.1,
            drones: Vec::new(),
            events,
            world_step_ns: 0,
            makespan_ns: 0,
            min_separation_m: f64::INFINITY,
            min_obstacle_clearance_m: f64::INFINITY,
        }
    }

    fn lost(drone: u32) -> Event {
        Event::AgentLost {
            drone,
            reason: "agent process died".into(),
        }
    }

    fn fault(fault: FaultKind, drone: u32) -> Event {
        Event::FaultInjected {
            fault,
            drone,
            detail: String::new(),
        }
    }

    #[test]
    fn a_loss_the_plan_did_not_inject_fails_the_run_and_an_injected_one_does_not() {
        let mut a = OutcomeAccumulator::new(3);
        // The world's loss comes before the orchestrator's kill in the kill's record.
        a.record(&record(5, vec![lost(0), fault(FaultKind::Kill, 0)]));
        a.record(&record(6, vec![lost(2)]));
        let (outcome, failures) = a.finish();
        assert_eq!(outcome, Outcome::AgentsLost);
        assert_eq!(failures.len(), 1, "{failures:?}");
        assert_eq!(
            failures[0].to_string(),
            "drone 2: agent lost at tick 6: agent process died"
        );
        let mut b = OutcomeAccumulator::new(3);
        b.record(&record(5, vec![fault(FaultKind::Stall, 1)]));
        b.record(&record(7, vec![lost(1)]));
        assert_eq!(b.finish(), (Outcome::Completed, vec![]));
    }

    #[test]
    fn a_restored_agent_answers_for_itself_again() {
        let mut a = OutcomeAccumulator::new(1);
        a.record(&record(
            5,
            vec![fault(FaultKind::Kill, 0), fault(FaultKind::Restart, 0)],
        ));
        a.record(&record(6, vec![lost(0)]));
        a.record(&record(9, vec![Event::AgentRestored { drone: 0, pid: 7 }]));
        assert_eq!(a.finish().0, Outcome::Completed);
        a.record(&record(20, vec![lost(0)]));
        let (outcome, failures) = a.finish();
        assert_eq!((outcome, failures[0].tick), (Outcome::AgentsLost, 20));
    }
}
