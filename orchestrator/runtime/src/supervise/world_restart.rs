//! A world restarted from its last checkpoint: spawned with `--resume`, authenticated, and
//! told each drone's agent (alive, stopped or gone) so that it flies on as the dead world
//! would have.
use std::time::Instant;

use iceoryx2::port::update_connections::UpdateConnections;
use swarm_world::protocol::{
    Control, Event, CONTROL_AGENT_KILLED, CONTROL_AGENT_STOPPED, DRONE_FLYING,
};

use super::{Supervisor, MAX_WORLD_RESTARTS};
use crate::error::RunError;
use crate::spawn;

impl Supervisor<'_> {
    /// Restarts the dead world from the last checkpoint, or fails the run when there is
    /// none or it was restarted too often.
    pub(super) fn restart_world(&mut self) -> Result<(), RunError> {
        let status = self
            .world
            .child
            .try_wait()
            .ok()
            .flatten()
            .map(|s| s.to_string())
            .unwrap_or_else(|| "killed".into());
        let dead_log = crate::world_port::world_log(self.dir, self.world_restarts);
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
        let log = crate::world_port::world_log(self.dir, self.world_restarts);
        let world =
            spawn::spawn(&self.exe, &args, "world", &log).map_err(|source| RunError::Spawn {
                role: "world".into(),
                exe: self.exe.clone(),
                source,
            })?;
        self.pids.world.push(world.pid());
        self.world = world;
        crate::world_port::wait_for_control(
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
                    kind: CONTROL_AGENT_STOPPED,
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
}
