//! Supervision of a multi-process run: read the world's reports, execute the fault plan at
//! the ticks it names, restart agents and the world, and keep the outputs free of gaps and
//! duplicates (a restarted world resumes after the last tick written). See docs/faults.md.
use std::path::PathBuf;
use std::sync::Arc;
use std::time::{Duration, Instant};

use iceoryx2::port::update_connections::UpdateConnections;
use iceoryx2::prelude::ipc;
use iceoryx2::sample::Sample;
use swarm_world::protocol::{
    codec, Control, Event, ReportBody, TickReport, CONTROL_AGENT_KILLED, CONTROL_AGENT_PID,
    CONTROL_GO, DRONE_FLYING, NO_DRONE,
};
use swarm_world::scenario::Scenario;

use crate::faults::{kill_draw, Fault};
use crate::run::{OrchestratorPorts, RunError};
use crate::rundir::RunDir;
use crate::sink::TickSink;
use crate::spawn::{self, Spawned};

mod agents;
mod resume;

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
            .map_err(|e| crate::run::ipc("send control", e))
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

    fn restart_world(&mut self) -> Result<(), RunError> {
        let status = self
            .world
            .child
            .try_wait()
            .ok()
            .flatten()
            .map(|s| s.to_string())
            .unwrap_or_else(|| "killed".into());
        let dead_log = crate::run::world_log(self.dir, self.world_restarts);
        let dead_log = dead_log.display().to_string();
        let Some(resumed) = self.resume.resume(&self.scenario, &dead_log)? else {
            return Err(RunError::WorldExited {
                status: format!("{status}; no checkpoint to restart from"),
                log: dead_log,
            });
        };
        if self.world_restarts >= MAX_WORLD_RESTARTS {
            return Err(RunError::WorldExited {
                status: format!("{status}; restarted {MAX_WORLD_RESTARTS} times already"),
                log: dead_log,
            });
        }
        self.world_restarts += 1;
        let path = self.dir.file("checkpoint.bin");
        std::fs::write(&path, &resumed.bytes).map_err(|source| RunError::Folder {
            path: path.clone(),
            source,
        })?;
        // The dead world's ports still count until its node is cleaned up.
        let started = Instant::now();
        let _ = self.ports.node.try_cleanup_dead_nodes();
        let cleanup_ms = started.elapsed().as_millis() as u64;
        let mut args = self.world_args.clone();
        args.push("--resume".into());
        args.push(path.to_string_lossy().to_string());
        let log = crate::run::world_log(self.dir, self.world_restarts);
        let world =
            spawn::spawn(&self.exe, &args, "world", &log).map_err(|source| RunError::Spawn {
                role: "world".into(),
                exe: self.exe.clone(),
                source,
            })?;
        self.pids.world.push(world.pid());
        self.world = world;
        crate::run::wait_for_control(
            self.ports,
            &mut self.world,
            &log,
            self.connect_timeout_s,
            &mut self.gate,
        )?;
        self.pending.extend(self.gate.take_events());
        let _ = self.ports.control.update_connections();
        for d in 0..self.agents.len() {
            let flying = resumed.status.get(d) == Some(&DRONE_FLYING);
            if self.stopped[d] && !flying {
                // Lost while stopped: known to the new world, re-admitted when continued, as
                // without the restart.
                self.send_control(Control {
                    kind: swarm_world::protocol::CONTROL_AGENT_STOPPED,
                    drone: d as u32,
                    pid: self.agents[d].pid(),
                    agent_token: self.agents[d].token,
                    ..Control::default()
                })?;
            } else if self.agent_alive(d) {
                self.send_pid(d as u32, self.agents[d].pid())?;
            } else {
                // Its drone is lost in the restarted world too: do not wait for it.
                self.send_control(Control {
                    kind: CONTROL_AGENT_KILLED,
                    drone: d as u32,
                    ..Control::default()
                })?;
            }
        }
        let checkpoint_tick = resumed.tick;
        tracing::warn!(
            checkpoint_tick,
            cleanup_ms,
            spawned_ms = started.elapsed().as_millis() as u64,
            "world restarted from its checkpoint"
        );
        self.pending.push(Event::WorldResumed { checkpoint_tick });
        Ok(())
    }

    /// Reads the world's reports until the run is done, executing the fault plan.
    pub fn pump(&mut self, sink: &mut TickSink) -> Result<(), RunError> {
        let mut started = false;
        let mut last_new = Instant::now();
        loop {
            let mut idle = true;
            while let Some(sample) = self
                .ports
                .report
                .receive()
                .map_err(|e| crate::run::ipc("receive report", e))?
            {
                idle = false;
                if !self.admit(&sample) {
                    continue;
                }
                let header_tick = sample.user_header().tick;
                let body: ReportBody = codec::decode("report", sample.payload())?;
                drop(sample);
                match body {
                    ReportBody::Ready => started = true,
                    ReportBody::Listening => {}
                    ReportBody::Barrier => {
                        if !self.barrier(header_tick)? {
                            break;
                        }
                    }
                    ReportBody::Checkpoint(bytes) => self.resume.checkpoint(header_tick, bytes),
                    ReportBody::Tick(mut record) => {
                        if self.last_tick.is_some_and(|t| record.tick <= t) {
                            // A restarted world resumes after the last tick written, so
                            // this cannot happen; never write a tick twice if it does.
                            tracing::warn!(tick = record.tick, "tick reported twice, ignored");
                            continue;
                        }
                        let now = Instant::now();
                        let gap = (now - last_new).as_secs_f64();
                        if std::mem::take(&mut self.restarting) {
                            self.longest_restart_s = self.longest_restart_s.max(gap);
                        } else if self.last_tick.is_some() && gap > self.longest_gap_s {
                            self.longest_gap_s = gap;
                            self.longest_gap_tick = record.tick;
                        }
                        last_new = now;
                        record.events.append(&mut self.pending);
                        for (status, d) in self.last_status.iter_mut().zip(&record.drones) {
                            *status = d.status;
                        }
                        // Process faults are injected at the barriers (the world is paced
                        // whenever the plan has any); records only carry their events.
                        self.resume.record(&record);
                        self.watch.record(&record);
                        sink.tick(&record)?;
                        self.last_tick = Some(record.tick);
                    }
                    ReportBody::Done(_) => return Ok(()),
                    ReportBody::Failed(msg) => {
                        let log = crate::run::world_log(self.dir, self.world_restarts);
                        return Err(RunError::World(msg, log.display().to_string()));
                    }
                }
            }
            if !idle {
                continue;
            }
            if let Ok(Some(_)) = self.world.child.try_wait() {
                // Take what the dead world still left in the buffer before restarting it.
                let mut more = false;
                while let Ok(Some(sample)) = self.ports.report.receive() {
                    if !self.admit(&sample) {
                        continue;
                    }
                    let header_tick = sample.user_header().tick;
                    let body: ReportBody = codec::decode("report", sample.payload())?;
                    drop(sample);
                    match body {
                        ReportBody::Checkpoint(bytes) => self.resume.checkpoint(header_tick, bytes),
                        ReportBody::Tick(mut record) => {
                            if self.last_tick.is_some_and(|t| record.tick <= t) {
                                continue;
                            }
                            record.events.append(&mut self.pending);
                            self.resume.record(&record);
                            self.watch.record(&record);
                            sink.tick(&record)?;
                            self.last_tick = Some(record.tick);
                        }
                        ReportBody::Done(_) => return Ok(()),
                        _ => more = true,
                    }
                }
                let _ = more;
                // A planned downtime: the reports that come meanwhile still pass the gate
                // (anything sent in the dead world's name is recorded and dropped).
                if self.world_down_until.is_some_and(|t| Instant::now() < t) {
                    std::thread::sleep(Duration::from_millis(1));
                    continue;
                }
                self.world_down_until = None;
                self.restart_world()?;
                self.restarting = true;
                continue;
            }
            if !started {
                // An agent that exits before the run starts: its drone is lost (the world
                // stops waiting for it); when every agent exits (a bad build), the run ends
                // at once instead of after the world's connect timeout.
                let mut exited = 0;
                let mut first_exit = None;
                for d in 0..self.agents.len() {
                    if let Ok(Some(status)) = self.agents[d].child.try_wait() {
                        exited += 1;
                        first_exit.get_or_insert((d, status.to_string()));
                        if !self.gone_told[d] {
                            self.gone_told[d] = true;
                            self.send_control(Control {
                                kind: CONTROL_AGENT_KILLED,
                                drone: d as u32,
                                ..Control::default()
                            })?;
                        }
                    }
                }
                if exited == self.agents.len() {
                    if let Some((d, status)) = first_exit {
                        let detail = format!(
                            "({}) exited ({status}); {}",
                            self.plan.launcher(d as u32).describe(),
                            crate::agents::log_tail_text(&self.dir.path, &self.logs[d])
                        );
                        return Err(RunError::AgentExited {
                            role: self.agents[d].name.clone(),
                            detail,
                        });
                    }
                }
            }
            // A paced world is waiting on us at every tick: answer fast.
            std::thread::sleep(Duration::from_micros(if self.paced { 20 } else { 500 }));
        }
    }
}

/// Removes and returns the (drone, tick) entries due at tick `t`, in their order.
fn take_due(pending: &mut Vec<(u32, u64)>, t: u64) -> Vec<(u32, u64)> {
    let due = pending.iter().copied().filter(|&(_, at)| at <= t).collect();
    pending.retain(|&(_, at)| at > t);
    due
}
