//! The agent side of supervision: one slot per drone (its current process and what
//! supervision knows about it), killing and restarting one drone's agent (through the one
//! launcher of `crate::agents`), and ending every agent at the end of the run (recording how
//! each ended, for the problems `swarm run` reports).
use std::path::PathBuf;
use std::time::{Duration, Instant};

use swarm_world::protocol::{Event, FaultKind, DRONE_FLYING};

use super::Supervisor;
use crate::agents::AgentExit;
use crate::error::RunError;
use crate::spawn::Spawned;

/// One drone's agent.
pub(super) struct AgentSlot {
    /// Its current process (a restart replaces it).
    pub process: Spawned,
    /// The current process's log (a restart writes a new one).
    pub log: PathBuf,
    /// SIGSTOPped by a stall and not continued yet.
    pub stopped: bool,
    /// The world was told its drone is lost (the agent exited before the run started).
    pub gone_told: bool,
    /// Restarts so far (they number the restarted agents' logs).
    pub restarts: u32,
    /// Its drone's status in the last tick record (random kills spare landed drones).
    pub last_status: u8,
    /// How its last process ended (filled by [`Supervisor::end`]).
    pub exit: AgentExit,
}

impl AgentSlot {
    pub fn new(process: Spawned, log: PathBuf) -> Self {
        AgentSlot {
            process,
            log,
            stopped: false,
            gone_told: false,
            restarts: 0,
            last_status: DRONE_FLYING,
            exit: AgentExit::Unknown,
        }
    }

    pub fn alive(&mut self) -> bool {
        matches!(self.process.child.try_wait(), Ok(None))
    }
}

impl Supervisor<'_> {
    pub(super) fn fault_event(fault: FaultKind, drone: u32, detail: String) -> Event {
        Event::FaultInjected {
            fault,
            drone,
            detail,
        }
    }

    pub(super) fn kill_agent(&mut self, d: usize, why: &str, events: &mut Vec<Event>) {
        let slot = &mut self.agents[d];
        if !slot.alive() {
            return;
        }
        let pid = slot.process.pid();
        slot.process.kill();
        let _ = slot.process.child.wait();
        slot.stopped = false;
        events.push(Self::fault_event(
            FaultKind::Kill,
            d as u32,
            format!("SIGKILL agent process {pid} ({why})"),
        ));
    }

    pub(super) fn restart_agent(
        &mut self,
        d: usize,
        why: &str,
        events: &mut Vec<Event>,
    ) -> Result<(), RunError> {
        self.kill_agent(d, why, events);
        let ctx = &self.ctx;
        crate::agents::clean_dead_agent_nodes(&ctx.plan, &ctx.dir.run_id, d as u32);
        let slot = &mut self.agents[d];
        slot.restarts += 1;
        let log = ctx
            .dir
            .file(&format!("logs/agent-{d}-restart{}.log", slot.restarts));
        let agent =
            crate::agents::spawn_agent(&ctx.plan, &ctx.exe, &ctx.dir.run_id, d as u32, &log)?;
        slot.log = log;
        let pid = agent.pid();
        self.pids.agents.push(pid);
        slot.process = agent;
        self.send_pid(d as u32, pid)?;
        events.push(Self::fault_event(
            FaultKind::Restart,
            d as u32,
            format!("spawned a fresh agent, process {pid} ({why})"),
        ));
        Ok(())
    }

    /// Continues stopped agents (so they can exit) and ends every process.
    pub fn end(&mut self) {
        for slot in &mut self.agents {
            if slot.stopped && slot.alive() {
                slot.process.signal(libc::SIGCONT);
                slot.stopped = false;
            }
        }
        self.world.process.end(Duration::from_secs(10));
        // One grace period for all agents (an agent restarted for a drone that never flew
        // again gets no stop frame and is killed when it ends).
        let deadline = Instant::now() + Duration::from_secs(5);
        for slot in &mut self.agents {
            let own = slot.process.child.try_wait().ok().flatten();
            let status = slot
                .process
                .end(deadline.saturating_duration_since(Instant::now()));
            slot.exit = match (own, status) {
                (Some(s), _) => AgentExit::Own(s),
                // It exited on its own within the grace period, or was killed at its end.
                (None, Some(s))
                    if std::os::unix::process::ExitStatusExt::signal(&s) != Some(libc::SIGKILL) =>
                {
                    AgentExit::Own(s)
                }
                (None, Some(_)) => AgentExit::KilledAtTeardown,
                (None, None) => AgentExit::Unknown,
            };
        }
    }
}
