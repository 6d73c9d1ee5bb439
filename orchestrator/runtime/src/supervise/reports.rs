//! The supervisor's report loop: every authenticated report of the world, in order, until
//! the run is done; a dead world's last reports are taken before it is restarted.
use std::time::{Duration, Instant};

use iceoryx2::prelude::ipc;
use iceoryx2::sample::Sample;
use swarm_world::protocol::CONTROL_AGENT_KILLED;
use swarm_world::protocol::{codec, Control, ReportBody, TickRecord, TickReport};
use swarm_world::IpcContext;

use super::Supervisor;
use crate::error::RunError;
use crate::sink::TickSink;

/// The longest pauses between new tick records, for `supervision.json`.
#[derive(Debug, Clone, Copy, Default)]
pub struct GapStats {
    /// Longest wall time between two consecutive new tick records while the world lived,
    /// seconds.
    pub longest_gap_s: f64,
    /// The tick that ended the longest gap.
    pub longest_gap_tick: u64,
    /// Longest wall time from a world's death to the restarted world's first new tick.
    pub longest_restart_s: f64,
}

impl GapStats {
    /// The record of `tick` came `gap` seconds after the previous new one (`after_tick`:
    /// there was one); `restarted`: the world was restarted in between.
    fn observe(&mut self, gap: f64, tick: u64, restarted: bool, after_tick: bool) {
        if restarted {
            self.longest_restart_s = self.longest_restart_s.max(gap);
        } else if after_tick && gap > self.longest_gap_s {
            self.longest_gap_s = gap;
            self.longest_gap_tick = tick;
        }
    }
}

impl Supervisor<'_> {
    /// Reads the world's reports until the run is done, executing the fault plan.
    pub fn pump(&mut self, sink: &mut TickSink) -> Result<(), RunError> {
        let mut started = false;
        let mut last_new = Instant::now();
        let mut next_exit_check = Instant::now();
        loop {
            let mut idle = true;
            while let Some(sample) = self.ctx.ports.report.receive().ipc("receive report")? {
                idle = false;
                let Some((header_tick, body)) = self.open(sample)? else {
                    continue;
                };
                match body {
                    ReportBody::Ready => started = true,
                    ReportBody::Listening => {}
                    ReportBody::Barrier => {
                        if !self.barrier(header_tick)? {
                            break;
                        }
                    }
                    ReportBody::Checkpoint(bytes) => {
                        self.world.resume.checkpoint(header_tick, bytes)
                    }
                    ReportBody::Tick(record) => {
                        self.write_tick(record, sink, Some(&mut last_new))?
                    }
                    ReportBody::Done(_) => return Ok(()),
                    ReportBody::Failed(msg) => {
                        let log = crate::world_port::world_log(self.ctx.dir, self.world.restarts);
                        return Err(RunError::World(msg, log.display().to_string()));
                    }
                }
            }
            if !idle {
                continue;
            }
            if let Ok(Some(_)) = self.world.process.child.try_wait() {
                // Take the ticks and checkpoints the dead world still left in the buffer
                // before restarting it; its other reports (a barrier) are moot now.
                while let Ok(Some(sample)) = self.ctx.ports.report.receive() {
                    match self.open(sample)? {
                        Some((tick, ReportBody::Checkpoint(bytes))) => {
                            self.world.resume.checkpoint(tick, bytes)
                        }
                        Some((_, ReportBody::Tick(record))) => {
                            self.write_tick(record, sink, None)?
                        }
                        Some((_, ReportBody::Done(_))) => return Ok(()),
                        _ => {}
                    }
                }
                // A planned downtime: the reports that come meanwhile still pass the gate
                // (anything sent in the dead world's name is recorded and dropped).
                if self.world.down_until.is_some_and(|t| Instant::now() < t) {
                    std::thread::sleep(Duration::from_millis(1));
                    continue;
                }
                self.world.down_until = None;
                self.restart_world()?;
                self.world.restarting = true;
                continue;
            }
            // A waitpid per agent every 10 ms, not at every pass: at 1024 agents the checks
            // alone took a core while the world admitted them.
            if !started && Instant::now() >= next_exit_check {
                self.agents_exited_before_start()?;
                next_exit_check = Instant::now() + Duration::from_millis(10);
            }
            // A paced world is waiting on us at every tick: answer fast.
            let pause_us = if self.schedule.paced { 20 } else { 500 };
            std::thread::sleep(Duration::from_micros(pause_us));
        }
    }

    /// The header tick and body of an authenticated report; None for a foreign one (it is
    /// recorded and dropped).
    fn open(
        &mut self,
        sample: Sample<ipc::Service, [u8], TickReport>,
    ) -> Result<Option<(u64, ReportBody)>, RunError> {
        if !self.admit(&sample) {
            return Ok(None);
        }
        let tick = sample.user_header().tick;
        Ok(Some((tick, codec::decode("report", sample.payload())?)))
    }

    /// Writes a new tick record with the events pending since the last one. `last_new`:
    /// the time of the previous new record while the world lives (the gap statistics);
    /// None for what a dead world left behind.
    fn write_tick(
        &mut self,
        mut record: TickRecord,
        sink: &mut TickSink,
        last_new: Option<&mut Instant>,
    ) -> Result<(), RunError> {
        if self.last_tick.is_some_and(|t| record.tick <= t) {
            // A restarted world resumes after the last tick written, so this cannot
            // happen; never write a tick twice if it does.
            tracing::warn!(tick = record.tick, "tick reported twice, ignored");
            return Ok(());
        }
        if let Some(last_new) = last_new {
            let now = Instant::now();
            let gap = (now - *last_new).as_secs_f64();
            let restarted = std::mem::take(&mut self.world.restarting);
            self.gaps
                .observe(gap, record.tick, restarted, self.last_tick.is_some());
            *last_new = now;
        }
        record.events.append(&mut self.pending);
        for (slot, d) in self.agents.iter_mut().zip(&record.drones) {
            slot.last_status = d.status;
        }
        // Process faults are injected at the barriers (the world is paced whenever the
        // plan has any); records only carry their events.
        self.world.resume.record(&record);
        self.watch.record(&record);
        sink.tick(&record)?;
        self.last_tick = Some(record.tick);
        Ok(())
    }

    /// An agent that exits before the run starts: its drone is lost (the world stops
    /// waiting for it); when every agent exits (a bad build), the run ends at once instead
    /// of after the world's connect timeout.
    fn agents_exited_before_start(&mut self) -> Result<(), RunError> {
        let mut exited = 0;
        let mut first_exit = None;
        for d in 0..self.agents.len() {
            if let Ok(Some(status)) = self.agents[d].process.child.try_wait() {
                exited += 1;
                first_exit.get_or_insert((d, status.to_string()));
                if !self.agents[d].gone_told {
                    self.agents[d].gone_told = true;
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
                    self.ctx.plan.launcher(d as u32).describe(),
                    crate::agents::log_tail_text(&self.ctx.dir.path, &self.agents[d].log)
                );
                return Err(RunError::AgentExited {
                    role: self.agents[d].process.name.clone(),
                    detail,
                });
            }
        }
        Ok(())
    }
}
