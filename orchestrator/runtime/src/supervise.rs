//! Supervision of a multi-process run: read the world's reports, execute the fault plan at
//! the ticks it names, restart agents and the world, and keep the outputs free of gaps and
//! duplicates (a restarted world resumes after the last tick written). See docs/faults.md.
//!
//! The supervisor's state is split by concern: the run's fixed [`RunContext`], one
//! `AgentSlot` per drone (`agents.rs`), the fault schedule (`schedule.rs`), the world
//! incarnation (`world_restart.rs`) and the gap statistics (`reports.rs`).
use std::path::{Path, PathBuf};
use std::sync::Arc;

use iceoryx2::prelude::ipc;
use iceoryx2::sample::Sample;
use swarm_world::protocol::{Control, Event, TickReport, CONTROL_AGENT_PID};
use swarm_world::scenario::Scenario;
use swarm_world::IpcContext;

use crate::agents::{AgentExit, AgentWatch};
use crate::error::RunError;
use crate::plan::{AgentPlan, Fault};
use crate::rundir::RunDir;
use crate::spawn::Spawned;
use crate::world_port::OrchestratorPorts;

mod agents;
mod reports;
mod resume;
mod schedule;
mod world_restart;

use agents::AgentSlot;
pub use reports::GapStats;
use schedule::FaultSchedule;
pub(crate) use world_restart::World;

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

/// What stays the same for the whole run: restarted processes are started from it.
pub(crate) struct RunContext<'a> {
    /// The `swarm` binary every process re-executes.
    pub exe: PathBuf,
    pub dir: &'a RunDir,
    pub scenario: Arc<Scenario>,
    pub ports: &'a OrchestratorPorts,
    /// How long a (restarted) world may take to open its control port.
    pub connect_timeout_s: f64,
    /// How each drone's agent is launched (a restarted one the same way).
    pub plan: AgentPlan,
}

/// The running processes of one multi-process run and the fault plan's progress.
pub struct Supervisor<'a> {
    ctx: RunContext<'a>,
    // Declared before the agents: dropped first, as the world ends before its agents.
    world: World,
    /// Indexed by drone.
    agents: Vec<AgentSlot>,
    schedule: FaultSchedule,
    /// What the records said about each agent (for the problems `swarm run` reports).
    pub watch: AgentWatch,
    /// Every pid started.
    pub pids: AllPids,
    /// The longest pauses between tick records.
    pub gaps: GapStats,
    /// The last tick written to the outputs.
    last_tick: Option<u64>,
    /// Events for the next tick record.
    pending: Vec<Event>,
}

impl<'a> Supervisor<'a> {
    /// A supervisor over a started world and agents (indexed by drone), executing `faults`.
    pub(crate) fn new(
        ctx: RunContext<'a>,
        world: World,
        agents: Vec<Spawned>,
        faults: Vec<Fault>,
    ) -> Self {
        let pids = AllPids {
            world: vec![world.process.pid()],
            agents: agents.iter().map(Spawned::pid).collect(),
        };
        let agents: Vec<AgentSlot> = agents
            .into_iter()
            .enumerate()
            .map(|(d, a)| AgentSlot::new(a, ctx.dir.file(&format!("logs/agent-{d}.log"))))
            .collect();
        Supervisor {
            watch: AgentWatch::new(agents.len()),
            schedule: FaultSchedule::new(faults),
            pids,
            gaps: GapStats::default(),
            last_tick: None,
            pending: Vec::new(),
            ctx,
            world,
            agents,
        }
    }

    /// Drone d's current agent log.
    pub fn agent_log(&self, d: usize) -> &Path {
        &self.agents[d].log
    }

    /// How each drone's last agent process ended (known after [`Supervisor::end`]).
    pub fn exits(&self) -> Vec<AgentExit> {
        self.agents.iter().map(|a| a.exit).collect()
    }

    /// Sends `c` with the current world incarnation's token (only ever after that world's
    /// authenticated LISTENING report, so only it can read the message).
    fn send_control(&self, c: Control) -> Result<(), RunError> {
        self.ctx
            .ports
            .control
            .send_copy(Control {
                token: self.world.process.token,
                ..c
            })
            .ipc("send control")?;
        Ok(())
    }

    fn send_pid(&self, drone: u32, pid: u32) -> Result<(), RunError> {
        self.send_control(Control {
            kind: CONTROL_AGENT_PID,
            drone,
            pid,
            tick: self.last_tick.unwrap_or(0),
            agent_token: self.agents[drone as usize].process.token,
            ..Control::default()
        })
    }

    /// Asks the world to end the run, if the world that authenticated itself still lives.
    pub fn send_stop(&mut self) {
        if matches!(self.world.process.child.try_wait(), Ok(None)) {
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
            .world
            .gate
            .admit(sample.user_header(), publisher, self.world.process.token);
        self.pending.extend(self.world.gate.take_events());
        ok
    }
}
