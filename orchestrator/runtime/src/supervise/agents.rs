//! The agent side of supervision: killing, signalling and restarting one drone's agent
//! (through the one launcher of `crate::agents`), and ending every agent at the end of the
//! run (recording how each ended, for the problems `swarm run` reports).
use std::time::{Duration, Instant};

use swarm_world::protocol::Event;

use super::Supervisor;
use crate::error::RunError;

impl Supervisor<'_> {
    pub(super) fn agent_alive(&mut self, d: usize) -> bool {
        matches!(self.agents[d].child.try_wait(), Ok(None))
    }

    pub(super) fn fault_event(fault: &str, drone: u32, detail: String) -> Event {
        Event::FaultInjected {
            fault: fault.to_string(),
            drone,
            detail,
        }
    }

    pub(super) fn kill_agent(&mut self, d: usize, why: &str, events: &mut Vec<Event>) {
        if !self.agent_alive(d) {
            return;
        }
        let pid = self.agents[d].pid();
        self.agents[d].kill();
        let _ = self.agents[d].child.wait();
        self.stopped[d] = false;
        events.push(Self::fault_event(
            "kill",
            d as u32,
            format!("SIGKILL agent process {pid} ({why})"),
        ));
    }

    /// Drone d's current agent log.
    pub fn agent_log(&self, d: usize) -> &std::path::Path {
        &self.logs[d]
    }

    /// Signals drone d's agent (its whole process group for a user command).
    pub(super) fn signal(&mut self, d: usize, sig: libc::c_int) {
        self.agents[d].signal(sig);
    }

    pub(super) fn restart_agent(
        &mut self,
        d: usize,
        why: &str,
        events: &mut Vec<Event>,
    ) -> Result<(), RunError> {
        self.kill_agent(d, why, events);
        crate::agents::clean_dead_agent_nodes(&self.plan, &self.dir.run_id, d as u32);
        self.spawned[d] += 1;
        let log = self
            .dir
            .file(&format!("logs/agent-{d}-restart{}.log", self.spawned[d]));
        let agent =
            crate::agents::spawn_agent(&self.plan, &self.exe, &self.dir.run_id, d as u32, &log)?;
        self.logs[d] = log;
        let pid = agent.pid();
        self.pids.agents.push(pid);
        self.agents[d] = agent;
        self.send_pid(d as u32, pid)?;
        events.push(Self::fault_event(
            "restart",
            d as u32,
            format!("spawned a fresh agent, process {pid} ({why})"),
        ));
        Ok(())
    }

    /// Continues stopped agents (so they can exit) and ends every process.
    pub fn end(&mut self) {
        for d in 0..self.agents.len() {
            if self.stopped[d] && self.agent_alive(d) {
                self.signal(d, libc::SIGCONT);
                self.stopped[d] = false;
            }
        }
        self.world.end(Duration::from_secs(10));
        // One grace period for all agents (an agent restarted for a drone that never flew
        // again gets no stop frame and is killed when it ends).
        let deadline = Instant::now() + Duration::from_secs(5);
        for (d, a) in self.agents.iter_mut().enumerate() {
            let own = a.child.try_wait().ok().flatten();
            let status = a.end(deadline.saturating_duration_since(Instant::now()));
            self.exits[d] = match (own, status) {
                (Some(s), _) => crate::agents::AgentExit::Own(s),
                // It exited on its own within the grace period, or was killed at its end.
                (None, Some(s))
                    if std::os::unix::process::ExitStatusExt::signal(&s) != Some(libc::SIGKILL) =>
                {
                    crate::agents::AgentExit::Own(s)
                }
                (None, Some(_)) => crate::agents::AgentExit::KilledAtTeardown,
                (None, None) => crate::agents::AgentExit::Unknown,
            };
        }
    }
}
