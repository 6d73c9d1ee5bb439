//! The world incarnation, and a world restarted from its last checkpoint: spawned with
//! `--resume`, authenticated, and told each drone's agent (alive, stopped or gone) so that it
//! flies on as the dead world would have.
use std::time::Instant;

use iceoryx2::port::update_connections::UpdateConnections;
use swarm_world::node::WorldArgs;
use swarm_world::protocol::{
    Control, Event, CONTROL_AGENT_KILLED, CONTROL_AGENT_STOPPED, DRONE_FLYING,
};

use super::resume::ResumePoint;
use super::{Supervisor, MAX_WORLD_RESTARTS};
use crate::error::RunError;
use crate::gate::ReportGate;
use crate::spawn::Spawned;

/// The current world process and what restarting it needs.
pub(crate) struct World {
    /// The first incarnation's arguments (a restart adds its checkpoint).
    args: WorldArgs,
    /// The current incarnation.
    pub(super) process: Spawned,
    /// Restarts so far (they number the world's logs).
    pub(super) restarts: u32,
    /// What a restarted world resumes from.
    pub(super) resume: ResumePoint,
    /// The world was restarted since the last new tick record (the gap is a restart's).
    pub(super) restarting: bool,
    /// A killed world with a downtime (`kill-world@T+Ds`) is restarted only after this.
    pub(super) down_until: Option<Instant>,
    /// Admits only the current incarnation's reports.
    pub(super) gate: ReportGate,
}

impl World {
    /// The first incarnation, started with `args` and authenticated through `gate`.
    pub(crate) fn new(args: WorldArgs, process: Spawned, gate: ReportGate) -> Self {
        World {
            args,
            process,
            restarts: 0,
            resume: ResumePoint::default(),
            restarting: false,
            down_until: None,
            gate,
        }
    }
}

impl Supervisor<'_> {
    /// Restarts the dead world from the last checkpoint, or fails the run when there is
    /// none or it was restarted too often.
    pub(super) fn restart_world(&mut self) -> Result<(), RunError> {
        let status = self
            .world
            .process
            .child
            .try_wait()
            .ok()
            .flatten()
            .map(|s| s.to_string())
            .unwrap_or_else(|| "killed".into());
        let dead_log = crate::world_port::world_log(self.ctx.dir, self.world.restarts);
        let dead_log = dead_log.display().to_string();
        let Some(resumed) = self.world.resume.resume(&self.ctx.scenario, &dead_log)? else {
            return Err(RunError::WorldExited {
                status: format!("{status}; no checkpoint to restart from"),
                log: dead_log,
            });
        };
        if self.world.restarts >= MAX_WORLD_RESTARTS {
            return Err(RunError::WorldExited {
                status: format!("{status}; restarted {MAX_WORLD_RESTARTS} times already"),
                log: dead_log,
            });
        }
        self.world.restarts += 1;
        let path = self.ctx.dir.file("checkpoint.bin");
        std::fs::write(&path, &resumed.bytes).map_err(|source| RunError::Folder {
            path: path.clone(),
            source,
        })?;
        // The dead world's ports still count until its node is cleaned up.
        let started = Instant::now();
        let _ = self.ctx.ports.node.try_cleanup_dead_nodes();
        let cleanup_ms = started.elapsed().as_millis() as u64;
        let args = WorldArgs {
            resume: Some(path),
            ..self.world.args.clone()
        };
        let ctx = &self.ctx;
        let log = crate::world_port::world_log(ctx.dir, self.world.restarts);
        let world = crate::world_port::spawn_world(&ctx.exe, ctx.dir, self.world.restarts, &args)?;
        self.pids.world.push(world.pid());
        self.world.process = world;
        crate::world_port::wait_for_control(
            ctx.ports,
            &mut self.world.process,
            &log,
            ctx.connect_timeout_s,
            &mut self.world.gate,
        )?;
        self.pending.extend(self.world.gate.take_events());
        let _ = ctx.ports.control.update_connections();
        for d in 0..self.agents.len() {
            let flying = resumed.status.get(d) == Some(&DRONE_FLYING);
            if self.agents[d].stopped && !flying {
                // Lost while stopped: known to the new world, re-admitted when continued, as
                // without the restart.
                self.send_control(Control {
                    kind: CONTROL_AGENT_STOPPED,
                    drone: d as u32,
                    pid: self.agents[d].process.pid(),
                    agent_token: self.agents[d].process.token,
                    ..Control::default()
                })?;
            } else if self.agents[d].alive() {
                self.send_pid(d as u32, self.agents[d].process.pid())?;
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
}
