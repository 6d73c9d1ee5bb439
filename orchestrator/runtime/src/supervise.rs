//! Supervision of a multi-process run: read the world's reports, execute the fault plan at
//! the ticks it names, restart agents and the world, and keep the outputs free of gaps and
//! duplicates (a restarted world resumes after the last tick written). See docs/faults.md.
use std::path::PathBuf;
use std::sync::Arc;
use std::time::{Duration, Instant};

use iceoryx2::prelude::ipc;
use iceoryx2::sample::Sample;
use swarm_world::protocol::{
    Control, Event, TickReport, CONTROL_AGENT_PID, CONTROL_GO, DRONE_FLYING, NO_DRONE,
};
use swarm_world::scenario::Scenario;

use crate::error::RunError;
use crate::faults::{kill_draw, Fault};
use crate::rundir::RunDir;
use crate::spawn::Spawned;
use crate::world_port::OrchestratorPorts;

mod agents;
mod reports;
mod resume;
mod world_restart;

/// A restarted world gives up after this many restarts in one run.
pub const MAX_WORLD_RESTARTS: u32 = 8;

/// Every process a run has started, for `pids.json` (the no-orphan check).
#[derive(Debug, Clone, Default, serde::Serialize)]
pub struct AllPids {
    /// Every world process.
    pub world: Vec<u32>,
    /// Every agent process (restarted ones included).
    pub agents: Vec<u32>,
}

/// The running processes of one multi-process run and the fault plan's progress.
pub struct Supervisor<'a> {
    pub(crate) exe: PathBuf,
    pub(crate) dir: &'a RunDir,
    pub(crate) scenario: Arc<Scenario>,
    pub(crate) ports: &'a OrchestratorPorts,
    pub(crate) world_args: Vec<String>,
    pub(crate) world: Spawned,
    pub(crate) agents: Vec<Spawned>,
    pub(crate) plan: crate::agents::AgentPlan,
    /// Each drone's current agent log (a restart writes a new one).
    logs: Vec<PathBuf>,
    /// What the records said about each agent (for the problems `swarm run` reports).
    pub watch: crate::agents::AgentWatch,
    /// How each drone's last agent process ended (filled by [`Supervisor::end`]).
    pub exits: Vec<crate::agents::AgentExit>,
    pub(crate) faults: Vec<Fault>,
    pub(crate) connect_timeout_s: f64,
    done: Vec<bool>,
    stopped: Vec<bool>,
    gone_told: Vec<bool>,
    conts: Vec<(u32, u64)>,
    restarts: Vec<(u32, u64)>,
    spawned: Vec<u32>,
    resume: resume::ResumePoint,
    last_tick: Option<u64>,
    pending: Vec<Event>,
    world_restarts: u32,
    /// The world waits at a barrier before every tick (there are process faults).
    paced: bool,
    /// The highest barrier tick answered.
    last_barrier: Option<u64>,
    /// Each drone's status in the last tick record (random kills spare landed drones).
    last_status: Vec<u8>,
    /// Every pid started.
    pub pids: AllPids,
    /// Longest wall time between two consecutive new tick records while the world lived,
    /// seconds, and the tick after it.
    pub longest_gap_s: f64,
    /// The tick that ended the longest gap.
    pub longest_gap_tick: u64,
    /// Longest wall time from a world's death to the restarted world's first new tick.
    pub longest_restart_s: f64,
    restarting: bool,
    /// A killed world with a downtime (`kill-world@T+Ds`) is restarted only after this.
    world_down_until: Option<Instant>,
    gate: crate::gate::ReportGate,
}

impl<'a> Supervisor<'a> {
    /// A supervisor over a started world and agents.
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn new(
        exe: PathBuf,
        dir: &'a RunDir,
        scenario: Arc<Scenario>,
        ports: &'a OrchestratorPorts,
        world_args: Vec<String>,
        world: Spawned,
        agents: Vec<Spawned>,
        plan: crate::agents::AgentPlan,
        faults: Vec<Fault>,
        connect_timeout_s: f64,
        gate: crate::gate::ReportGate,
    ) -> Self {
        let n = agents.len();
        let pids = AllPids {
            world: vec![world.pid()],
            agents: agents.iter().map(Spawned::pid).collect(),
        };
        Supervisor {
            logs: (0..n)
                .map(|d| dir.file(&format!("logs/agent-{d}.log")))
                .collect(),
            watch: crate::agents::AgentWatch::new(n),
            exits: vec![crate::agents::AgentExit::Unknown; n],
            done: vec![false; faults.len()],
            stopped: vec![false; n],
            gone_told: vec![false; n],
            conts: Vec::new(),
            restarts: Vec::new(),
            spawned: vec![0; n],
            resume: resume::ResumePoint::default(),
            last_tick: None,
            pending: Vec::new(),
            world_restarts: 0,
            paced: faults.iter().any(Fault::is_process),
            last_barrier: None,
            last_status: vec![DRONE_FLYING; n],
            pids,
            longest_gap_s: 0.0,
            longest_gap_tick: 0,
            longest_restart_s: 0.0,
            restarting: false,
            world_down_until: None,
            gate,
            exe,
            dir,
            scenario,
            ports,
            world_args,
            world,
            agents,
            plan,
            faults,
            connect_timeout_s,
        }
    }

    /// Sends `c` with the current world incarnation's token (only ever after that world's
    /// authenticated LISTENING report, so only it can read the message).
    fn send_control(&self, c: Control) -> Result<(), RunError> {
        self.ports
            .control
            .send_copy(Control {
                token: self.world.token,
                ..c
            })
            .map(|_| ())
            .map_err(|e| crate::error::ipc("send control", e))
    }

    fn send_pid(&self, drone: u32, pid: u32) -> Result<(), RunError> {
        self.send_control(Control {
            kind: CONTROL_AGENT_PID,
            drone,
            pid,
            tick: self.last_tick.unwrap_or(0),
            agent_token: self.agents[drone as usize].token,
            ..Control::default()
        })
    }

    /// Asks the world to end the run, if the world that authenticated itself still lives.
    pub fn send_stop(&mut self) {
        if matches!(self.world.child.try_wait(), Ok(None)) {
            let _ = self.send_control(Control {
                kind: swarm_world::protocol::CONTROL_STOP,
                ..Control::default()
            });
        }
    }

    /// True when the report is the current world's; otherwise it is recorded and dropped.
    fn admit(&mut self, sample: &Sample<ipc::Service, [u8], TickReport>) -> bool {
        let publisher = format!("{:?}", sample.header().publisher_id());
        let ok = self
            .gate
            .admit(sample.user_header(), publisher, self.world.token);
        self.pending.extend(self.gate.take_events());
        ok
    }

    /// Executes the faults due after tick `t` (drone statuses as of tick `t`); returns their
    /// events and whether the world was killed.
    fn inject(&mut self, t: u64) -> Result<(Vec<Event>, bool), RunError> {
        let mut events = Vec::new();
        let mut kill_world = None;
        let seed = self.scenario.seed;
        for k in 0..self.faults.len() {
            if self.done[k] {
                continue;
            }
            match self.faults[k].clone() {
                Fault::Kill { drone, tick } if tick <= t => {
                    self.done[k] = true;
                    self.kill_agent(drone as usize, &format!("kill:{drone}@{tick}"), &mut events);
                }
                Fault::Stall { drone, tick, ticks } if tick <= t => {
                    self.done[k] = true;
                    let d = drone as usize;
                    if self.agent_alive(d) {
                        self.signal(d, libc::SIGSTOP);
                        self.stopped[d] = true;
                        self.conts.push((drone, tick + ticks));
                        events.push(Self::fault_event(
                            "stall",
                            drone,
                            format!(
                                "SIGSTOP agent process {} until tick {} (stall:{drone}@{tick}+{ticks})",
                                self.agents[d].pid(),
                                tick + ticks
                            ),
                        ));
                    }
                }
                Fault::Restart { drone, tick } if tick <= t => {
                    self.done[k] = true;
                    self.restart_agent(
                        drone as usize,
                        &format!("restart:{drone}@{tick}"),
                        &mut events,
                    )?;
                }
                Fault::KillWorld { tick, down_s } if tick <= t => {
                    self.done[k] = true;
                    kill_world = Some(down_s);
                }
                Fault::RandomKill {
                    rate,
                    restart_after,
                } => {
                    for d in 0..self.agents.len() {
                        let flying = self.last_status.get(d) == Some(&DRONE_FLYING);
                        if flying
                            && !self.stopped[d]
                            && kill_draw(seed, d as u32, t) < rate
                            && self.agent_alive(d)
                        {
                            self.kill_agent(d, &format!("random-kill:{rate}"), &mut events);
                            if let Some(after) = restart_after {
                                self.restarts.push((d as u32, t + after));
                            }
                        }
                    }
                }
                Fault::Sensor(_) => self.done[k] = true,
                _ => {}
            }
        }
        let due = take_due(&mut self.conts, t);
        for (drone, _) in due {
            let d = drone as usize;
            if self.stopped[d] && self.agent_alive(d) {
                self.signal(d, libc::SIGCONT);
                self.stopped[d] = false;
                let pid = self.agents[d].pid();
                // Re-admit it: the world re-verifies the (same) pid and resumes its frames.
                self.send_pid(drone, pid)?;
                events.push(Self::fault_event(
                    "continue",
                    drone,
                    format!("SIGCONT agent process {pid}"),
                ));
            }
        }
        let due = take_due(&mut self.restarts, t);
        for (drone, _) in due {
            if !self.agent_alive(drone as usize) {
                self.restart_agent(drone as usize, "random-kill restart-after", &mut events)?;
            }
        }
        if let Some(down_s) = kill_world {
            let pid = self.world.pid();
            self.world.kill();
            let _ = self.world.child.wait();
            self.world_down_until =
                (down_s > 0.0).then(|| Instant::now() + Duration::from_secs_f64(down_s));
            let down = match self.world_down_until {
                Some(_) => format!(", restarted after {down_s} s"),
                None => String::new(),
            };
            events.push(Self::fault_event(
                "kill_world",
                NO_DRONE,
                format!("SIGKILL world process {pid}{down}"),
            ));
        }
        Ok((events, kill_world.is_some()))
    }

    /// A paced world waits before tick `tick`: inject the faults due after tick `tick - 1`
    /// (once; a restarted world passes old barriers again), then let it go. False when the
    /// world was killed instead.
    fn barrier(&mut self, tick: u64) -> Result<bool, RunError> {
        if self.last_barrier.is_none_or(|b| tick > b) {
            self.last_barrier = Some(tick);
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
