//! The supervisor's report loop: every authenticated report of the world, in order, until
//! the run is done; a dead world's last reports are taken before it is restarted.
use std::time::{Duration, Instant};

use iceoryx2::prelude::ipc;
use iceoryx2::sample::Sample;
use swarm_world::protocol::CONTROL_AGENT_KILLED;
use swarm_world::protocol::{codec, Control, ReportBody, TickRecord, TickReport};

use super::Supervisor;
use crate::error::RunError;
use crate::sink::TickSink;

impl Supervisor<'_> {
    /// Reads the world's reports until the run is done, executing the fault plan.
    pub fn pump(&mut self, sink: &mut TickSink) -> Result<(), RunError> {
        let mut started = false;
        let mut last_new = Instant::now();
        let mut next_exit_check = Instant::now();
        loop {
            let mut idle = true;
            while let Some(sample) = self
                .ports
                .report
                .receive()
                .map_err(|e| crate::error::ipc("receive report", e))?
            {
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
                    ReportBody::Checkpoint(bytes) => self.resume.checkpoint(header_tick, bytes),
                    ReportBody::Tick(record) => {
                        self.write_tick(record, sink, Some(&mut last_new))?
                    }
                    ReportBody::Done(_) => return Ok(()),
                    ReportBody::Failed(msg) => {
                        let log = crate::world_port::world_log(self.dir, self.world_restarts);
                        return Err(RunError::World(msg, log.display().to_string()));
                    }
                }
            }
            if !idle {
                continue;
            }
            if let Ok(Some(_)) = self.world.child.try_wait() {
                // Take the ticks and checkpoints the dead world still left in the buffer
                // before restarting it; its other reports (a barrier) are moot now.
                while let Ok(Some(sample)) = self.ports.report.receive() {
                    match self.open(sample)? {
                        Some((tick, ReportBody::Checkpoint(bytes))) => {
                            self.resume.checkpoint(tick, bytes)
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
                if self.world_down_until.is_some_and(|t| Instant::now() < t) {
                    std::thread::sleep(Duration::from_millis(1));
                    continue;
                }
                self.world_down_until = None;
                self.restart_world()?;
                self.restarting = true;
                continue;
            }
            // A waitpid per agent every 10 ms, not at every pass: at 1024 agents the checks
            // alone took a core while the world admitted them.
            if !started && Instant::now() >= next_exit_check {
                self.agents_exited_before_start()?;
                next_exit_check = Instant::now() + Duration::from_millis(10);
            }
            // A paced world is waiting on us at every tick: answer fast.
            std::thread::sleep(Duration::from_micros(if self.paced { 20 } else { 500 }));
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
            if std::mem::take(&mut self.restarting) {
                self.longest_restart_s = self.longest_restart_s.max(gap);
            } else if self.last_tick.is_some() && gap > self.longest_gap_s {
                self.longest_gap_s = gap;
                self.longest_gap_tick = record.tick;
            }
            *last_new = now;
        }
        record.events.append(&mut self.pending);
        for (status, d) in self.last_status.iter_mut().zip(&record.drones) {
            *status = d.status;
        }
        // Process faults are injected at the barriers (the world is paced whenever the
        // plan has any); records only carry their events.
        self.resume.record(&record);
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
        Ok(())
    }
}
