//! What went wrong with each drone's agent, in words a user can act on: the drone, the
//! command and the last lines of its log. Built from the tick records (losses, rejected
//! commands, injected faults) and the agents' exit statuses; printed by `swarm run` and kept
//! in `supervision.json` (`agent_problems`).
use std::os::unix::process::ExitStatusExt;
use std::path::{Path, PathBuf};
use std::process::ExitStatus;

use swarm_world::protocol::{Event, FaultKind, Rejection, TickRecord};

use crate::plan::AgentPlan;

/// How the last agent process of a drone ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum AgentExit {
    /// It exited on its own (during the run, or at its end before the teardown kill).
    Own(ExitStatus),
    /// It was still running at the end and was killed.
    KilledAtTeardown,
    /// Unknown (e.g. not reaped).
    Unknown,
}

/// Per drone, what the records said about its agent.
#[derive(Debug, Clone, Default)]
pub struct AgentWatch {
    /// A command of it was applied at least once (by the current incarnation).
    answered: Vec<bool>,
    /// The last tick with its command.
    last_answer: Vec<Option<u64>>,
    /// Lost and not restored: (tick, reason).
    lost: Vec<Option<(u64, String)>>,
    /// The loss came from an injected fault (kill, stall, random kill): not the agent's fault.
    by_fault: Vec<bool>,
    /// Rejected commands: count and the first reason.
    rejected: Vec<(u64, Option<Rejection>)>,
}

impl AgentWatch {
    /// A watch over `n` drones.
    pub fn new(n: usize) -> Self {
        AgentWatch {
            answered: vec![false; n],
            last_answer: vec![None; n],
            lost: vec![None; n],
            by_fault: vec![false; n],
            rejected: vec![(0, None); n],
        }
    }

    /// Takes in one tick record (with the orchestrator's fault events already in it).
    pub fn record(&mut self, r: &TickRecord) {
        for (d, rec) in r.drones.iter().enumerate().take(self.answered.len()) {
            if rec.command.is_some() {
                self.answered[d] = true;
                self.last_answer[d] = Some(r.tick);
            }
        }
        for e in &r.events {
            match e {
                Event::FaultInjected { fault, drone, .. } => {
                    if let Some(f) = self.by_fault.get_mut(*drone as usize) {
                        match fault {
                            // A fresh process: its own record starts now.
                            FaultKind::Restart => {
                                *f = false;
                                self.answered[*drone as usize] = false;
                            }
                            k if k.takes_the_agent() => *f = true,
                            _ => {}
                        }
                    }
                }
                Event::AgentLost { drone, reason } => {
                    if let Some(l) = self.lost.get_mut(*drone as usize) {
                        *l = Some((r.tick, reason.clone()));
                    }
                }
                Event::AgentRestored { drone, .. } => {
                    if let Some(l) = self.lost.get_mut(*drone as usize) {
                        *l = None;
                    }
                }
                Event::CommandRejected { drone, reason } => {
                    if let Some((n, first)) = self.rejected.get_mut(*drone as usize) {
                        if *n == 0 {
                            *first = Some(*reason);
                        }
                        *n += 1;
                    }
                }
                _ => {}
            }
        }
    }

    /// One message per drone whose agent misbehaved: it exited with a failure (or before
    /// the run ended), stopped answering, or sent rejected commands. Drones hit only by
    /// injected faults are not listed. `logs[d]` is the log of drone d's last agent process.
    pub fn problems(
        &self,
        plan: &AgentPlan,
        exits: &[AgentExit],
        dir: &Path,
        logs: &[PathBuf],
    ) -> Vec<String> {
        let mut out = Vec::new();
        for d in 0..self.answered.len() {
            let who = format!("drone {d}'s agent {}", plan.launcher(d as u32).describe());
            let when = match self.last_answer[d] {
                _ if !self.answered[d] => "before it answered its first frame".to_string(),
                Some(t) => format!("after its answer to tick {t}"),
                None => String::new(),
            };
            let exit = exits.get(d).copied().unwrap_or(AgentExit::Unknown);
            let lost = self.lost[d].as_ref().filter(|_| !self.by_fault[d]);
            // The world says whether the process died or only went silent.
            let died = |reason: &str| reason.contains("died") || reason.contains("exited");
            let what = match (exit, lost) {
                // Killed or stopped by the fault plan: not the agent's doing.
                _ if self.by_fault[d] => None,
                (AgentExit::Own(s), Some((t, reason))) if died(reason) => Some(format!(
                    "{} {when} (drone lost at tick {t})",
                    status_text(s)
                )),
                (_, Some((t, reason))) if died(reason) => Some(format!(
                    "lost its agent process {when} (drone lost at tick {t}: {reason})"
                )),
                (_, Some((t, reason))) => Some(format!(
                    "stopped answering {when}: drone lost at tick {t} ({reason})"
                )),
                (AgentExit::Own(s), None) if !s.success() => Some(status_text(s)),
                _ => None,
            };
            let rejected = match &self.rejected[d] {
                (0, _) => None,
                (n, Some(first)) => Some(format!("had {n} command(s) rejected (first: {first})")),
                (n, None) => Some(format!("had {n} command(s) rejected")),
            };
            let parts: Vec<String> = what.into_iter().chain(rejected).collect();
            if parts.is_empty() {
                continue;
            }
            let tail = logs
                .get(d)
                .map(|l| super::log_tail_text(dir, l))
                .unwrap_or_default();
            out.push(format!("{who} {}; {tail}", parts.join(", and ")));
        }
        out
    }
}

/// "exited with status 1" / "was killed by signal 11".
pub fn status_text(s: ExitStatus) -> String {
    match (s.code(), s.signal()) {
        (Some(c), _) => format!("exited with status {c}"),
        (None, Some(sig)) => format!("was killed by signal {sig}"),
        _ => format!("ended ({s})"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use swarm_world::protocol::{DroneRecord, DRONE_FLYING};

    fn record(tick: u64, answered: bool, events: Vec<Event>) -> TickRecord {
        TickRecord {
            tick,
            sim_time_s: 0.0,
            drones: vec![DroneRecord {
                position_m: [0.0; 3],
                velocity_mps: [0.0; 3],
                status: DRONE_FLYING,
                command: answered.then_some(swarm_world::protocol::CommandRecord {
                    velocity_mps: [0.0; 3],
                    bend_m: [0.0; 3],
                    status: 0,
                    alpha_mps: 0.0,
                    slack: 0.0,
                    later_bends_m: [[0.0; 3]; 3],
                    bend_count: 0,
                }),
                sensed: 0,
                neighbours: Vec::new(),
                timestamps_ns: [0; 4],
            }],
            events,
            world_step_ns: 0,
            makespan_ns: 0,
            min_separation_m: f64::INFINITY,
            min_obstacle_clearance_m: f64::INFINITY,
        }
    }

    #[test]
    fn a_crash_before_the_first_frame_names_drone_command_and_log() {
        let dir = tempfile::tempdir().expect("tempdir");
        let log = dir.path().join("logs/agent-0.log");
        std::fs::create_dir_all(log.parent().expect("parent")).expect("mkdir");
        std::fs::write(&log, "a\nb\nc\nd\ne\nboom\n").expect("write");
        let mut plan = AgentPlan::default();
        plan.launchers
            .insert(0, super::super::AgentLauncher::command("a.sh", "./a.sh"));
        let mut w = AgentWatch::new(1);
        w.record(&record(
            0,
            false,
            vec![Event::AgentLost {
                drone: 0,
                reason: "agent process exited before the run started".into(),
            }],
        ));
        let p = w.problems(
            &plan,
            &[AgentExit::Own(ExitStatus::from_raw(1 << 8))],
            dir.path(),
            &[log],
        );
        assert_eq!(
            p,
            vec!["drone 0's agent `sh -c ./a.sh` exited with status 1 before it answered its first frame (drone lost at tick 0); last lines of logs/agent-0.log:\n    b\n    c\n    d\n    e\n    boom".to_string()]
        );
        // A kill fault is not the agent's problem.
        let mut w = AgentWatch::new(1);
        w.record(&record(3, true, vec![]));
        w.record(&record(
            4,
            false,
            vec![
                Event::FaultInjected {
                    fault: FaultKind::Kill,
                    drone: 0,
                    detail: String::new(),
                },
                Event::AgentLost {
                    drone: 0,
                    reason: "dead".into(),
                },
            ],
        ));
        let exits = [AgentExit::Own(ExitStatus::from_raw(9))];
        assert!(w.problems(&plan, &exits, dir.path(), &[]).is_empty());
    }
}
