//! The fault schedule and its execution: which faults of the plan are done, the continues
//! and restarts they left pending, and the barriers at which a paced world lets them land
//! between two ticks.
use std::time::{Duration, Instant};

use swarm_world::protocol::{Control, Event, FaultKind, CONTROL_GO, DRONE_FLYING, NO_DRONE};

use super::Supervisor;
use crate::error::RunError;
use crate::plan::{kill_draw, Fault};

/// One fault of the plan and whether it was executed.
struct Planned {
    fault: Fault,
    done: bool,
}

/// The fault plan's progress.
pub(super) struct FaultSchedule {
    faults: Vec<Planned>,
    /// Stalled drones to continue: (drone, tick).
    conts: Vec<(u32, u64)>,
    /// Randomly killed drones to restart: (drone, tick).
    restarts: Vec<(u32, u64)>,
    /// The world waits at a barrier before every tick (there are process faults).
    pub paced: bool,
    /// The highest barrier tick answered.
    last_barrier: Option<u64>,
}

impl FaultSchedule {
    pub fn new(faults: Vec<Fault>) -> Self {
        FaultSchedule {
            paced: faults.iter().any(Fault::is_process),
            faults: faults
                .into_iter()
                .map(|fault| Planned { fault, done: false })
                .collect(),
            conts: Vec::new(),
            restarts: Vec::new(),
            last_barrier: None,
        }
    }

    /// Fault k, unless it was executed already.
    fn open(&self, k: usize) -> Option<Fault> {
        let p = &self.faults[k];
        (!p.done).then(|| p.fault.clone())
    }

    fn finish(&mut self, k: usize) {
        self.faults[k].done = true;
    }
}

impl Supervisor<'_> {
    /// Executes the faults due after tick `t` (drone statuses as of tick `t`); returns their
    /// events and whether the world was killed.
    fn inject(&mut self, t: u64) -> Result<(Vec<Event>, bool), RunError> {
        let mut events = Vec::new();
        let mut kill_world = None;
        let seed = self.ctx.scenario.seed;
        for k in 0..self.schedule.faults.len() {
            let Some(fault) = self.schedule.open(k) else {
                continue;
            };
            match fault {
                Fault::Kill { drone, tick } if tick <= t => {
                    self.schedule.finish(k);
                    self.kill_agent(drone as usize, &format!("kill:{drone}@{tick}"), &mut events);
                }
                Fault::Stall { drone, tick, ticks } if tick <= t => {
                    self.schedule.finish(k);
                    let d = drone as usize;
                    if self.agents[d].alive() {
                        self.agents[d].process.signal(libc::SIGSTOP);
                        self.agents[d].stopped = true;
                        self.schedule.conts.push((drone, tick + ticks));
                        events.push(Self::fault_event(
                            FaultKind::Stall,
                            drone,
                            format!(
                                "SIGSTOP agent process {} until tick {} (stall:{drone}@{tick}+{ticks})",
                                self.agents[d].process.pid(),
                                tick + ticks
                            ),
                        ));
                    }
                }
                Fault::Restart { drone, tick } if tick <= t => {
                    self.schedule.finish(k);
                    self.restart_agent(
                        drone as usize,
                        &format!("restart:{drone}@{tick}"),
                        &mut events,
                    )?;
                }
                Fault::KillWorld { tick, down_s } if tick <= t => {
                    self.schedule.finish(k);
                    kill_world = Some(down_s);
                }
                Fault::RandomKill {
                    rate,
                    restart_after,
                } => {
                    for d in 0..self.agents.len() {
                        let flying = self.agents[d].last_status == DRONE_FLYING;
                        if flying
                            && !self.agents[d].stopped
                            && kill_draw(seed, d as u32, t) < rate
                            && self.agents[d].alive()
                        {
                            self.kill_agent(d, &format!("random-kill:{rate}"), &mut events);
                            if let Some(after) = restart_after {
                                self.schedule.restarts.push((d as u32, t + after));
                            }
                        }
                    }
                }
                Fault::Sensor(_) => self.schedule.finish(k),
                _ => {}
            }
        }
        let due = take_due(&mut self.schedule.conts, t);
        for (drone, _) in due {
            let d = drone as usize;
            if self.agents[d].stopped && self.agents[d].alive() {
                self.agents[d].process.signal(libc::SIGCONT);
                self.agents[d].stopped = false;
                let pid = self.agents[d].process.pid();
                // Re-admit it: the world re-verifies the (same) pid and resumes its frames.
                self.send_pid(drone, pid)?;
                events.push(Self::fault_event(
                    FaultKind::Continue,
                    drone,
                    format!("SIGCONT agent process {pid}"),
                ));
            }
        }
        let due = take_due(&mut self.schedule.restarts, t);
        for (drone, _) in due {
            if !self.agents[drone as usize].alive() {
                self.restart_agent(drone as usize, "random-kill restart-after", &mut events)?;
            }
        }
        if let Some(down_s) = kill_world {
            let pid = self.world.process.pid();
            self.world.process.kill();
            let _ = self.world.process.child.wait();
            self.world.down_until =
                (down_s > 0.0).then(|| Instant::now() + Duration::from_secs_f64(down_s));
            let down = match self.world.down_until {
                Some(_) => format!(", restarted after {down_s} s"),
                None => String::new(),
            };
            events.push(Self::fault_event(
                FaultKind::KillWorld,
                NO_DRONE,
                format!("SIGKILL world process {pid}{down}"),
            ));
        }
        Ok((events, kill_world.is_some()))
    }

    /// A paced world waits before tick `tick`: inject the faults due after tick `tick - 1`
    /// (once; a restarted world passes old barriers again), then let it go. False when the
    /// world was killed instead.
    pub(super) fn barrier(&mut self, tick: u64) -> Result<bool, RunError> {
        if self.schedule.last_barrier.is_none_or(|b| tick > b) {
            self.schedule.last_barrier = Some(tick);
            if let Some(t) = tick.checked_sub(1) {
                let (events, killed_world) = self.inject(t)?;
                self.pending.extend(events);
                if killed_world {
                    return Ok(false);
                }
            }
        }
        self.send_control(Control {
            kind: CONTROL_GO,
            tick,
            ..Control::default()
        })?;
        Ok(true)
    }
}

/// Removes and returns the (drone, tick) entries due at tick `t`, in their order.
fn take_due(pending: &mut Vec<(u32, u64)>, t: u64) -> Vec<(u32, u64)> {
    let due = pending.iter().copied().filter(|&(_, at)| at <= t).collect();
    pending.retain(|&(_, at)| at > t);
    due
}
