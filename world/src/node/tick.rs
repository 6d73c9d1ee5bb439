//! The world's tick loop, one phase a function: housekeeping (control, re-admissions, the
//! scan), checkpoint, the paced barrier, frames out, gather the commands, apply and report;
//! then the end of the run.
use std::time::{Duration, Instant};

use iceoryx2::port::update_connections::UpdateConnections;
use iceoryx2::prelude::*;

use super::wake_set::WakeSet;
use super::{connect, realtime, scan, wait, AgentRoster, DronePorts, RunPorts, WorldArgs};
use super::{reattach, WorldError};
use crate::clock::monotonic_ns;
use crate::engine::{Engine, Stamps};
use crate::protocol::{
    codec, ReportBody, TickReport, FRAME_STOP, REPORT_CHECKPOINT, REPORT_DONE, REPORT_TICK,
};
use crate::IpcContext;

/// Everything the tick loop carries from one tick to the next.
pub(super) struct Flight<'a> {
    node: &'a Node<ipc::Service>,
    run: &'a RunPorts,
    args: &'a WorldArgs,
    drones: Vec<DronePorts>,
    pub(super) engine: Engine,
    pub(super) roster: AgentRoster,
    waiter: wait::CommandWaiter,
    schedule: Option<realtime::Schedule>,
    /// Drones being re-admitted (a restarted or continued agent).
    restoring: Vec<bool>,
    /// Paced runs: until when the barrier waits for each drone being restored.
    restore_until: Vec<Option<Instant>>,
    restore_wait: Duration,
    /// A resumed world's drones whose agent is gone: lost in the first tick, after frames.
    lose_after_frames: Vec<(usize, &'static str)>,
    // Per-tick lists refilled in place (allocated once, before the loop).
    stamps: Vec<Stamps>,
    expected: Vec<bool>,
    scanner: scan::Scanner,
    first_tick: bool,
    loss_timeout: Duration,
    hold_on_miss: bool,
    /// The descriptor count was logged once every map was left (a test reads it).
    descriptors_logged: bool,
}

/// The world's open descriptors (`/proc/self/fd`; 0 where there is no procfs).
pub(super) fn open_descriptors() -> usize {
    std::fs::read_dir("/proc/self/fd").map_or(0, |d| d.count())
}

impl<'a> Flight<'a> {
    /// The loop's state once every agent is admitted and READY is sent.
    pub(super) fn new(
        node: &'a Node<ipc::Service>,
        run: &'a RunPorts,
        args: &'a WorldArgs,
        drones: Vec<DronePorts>,
        engine: Engine,
        roster: AgentRoster,
        lose_after_frames: Vec<(usize, &'static str)>,
    ) -> Self {
        let n = drones.len();
        let scenario = engine.scenario().clone();
        let resume = args.resume.is_some();
        let loss_timeout = Duration::from_secs_f64(scenario.run.loss_timeout_s);
        let mut waiter = wait::CommandWaiter::new(&drones, loss_timeout);
        waiter.set_yield_window_us(scenario.run.wake_yield_us);
        let schedule = args
            .realtime_hz
            .filter(|hz| hz.is_finite() && *hz > 0.0)
            .map(|hz| {
                // This thread paces the ticks: it alone gets the realtime priorities,
                // before the schedule starts (locking memory takes a while).
                super::priority::raise_and_record(&args.run_dir);
                realtime::Schedule::new(hz, engine.tick(), n)
            });
        // A resumed world re-admits lost drones whose live agent the orchestrator named (a
        // restart not yet re-admitted when the old world died), as the old world would have.
        let restoring = (0..n)
            .map(|i| {
                resume
                    && engine.state().status[i] == crate::protocol::DRONE_LOST
                    && roster.expected_pid[i] != 0
            })
            .collect();
        Flight {
            waiter,
            schedule,
            restoring,
            restore_until: vec![None; n],
            restore_wait: loss_timeout.max(Duration::from_secs(5)),
            lose_after_frames,
            stamps: vec![Stamps::default(); n],
            expected: Vec::with_capacity(n),
            scanner: scan::Scanner::new(run, &drones),
            first_tick: true,
            loss_timeout,
            hold_on_miss: scenario.run.on_miss == crate::scenario::OnMiss::Hold,
            descriptors_logged: false,
            node,
            run,
            args,
            drones,
            engine,
            roster,
        }
    }

    /// One tick; false when the orchestrator stopped the run at the barrier.
    pub(super) fn tick(&mut self, wakes: &WakeSet) -> Result<bool, WorldError> {
        self.housekeeping()?;
        let tick = self.engine.tick();
        self.checkpoint(tick)?;
        if self.args.paced && !self.barrier(tick)? {
            return Ok(false);
        }
        if let Some(s) = &self.schedule {
            s.sleep_until_start(tick);
        }
        let first_send_ns = self.frames_out()?;
        let (outcome, last_in_ns) = self.gather(wakes, tick)?;
        self.apply_and_report(tick, outcome, first_send_ns, last_in_ns)?;
        Ok(true)
    }

    /// Control messages, re-admissions, the scan, late map subscribers.
    fn housekeeping(&mut self) -> Result<(), WorldError> {
        for i in connect::drain_control(self.run, &mut self.roster)? {
            // A new pid for a drone whose agent was lost: a restarted (or continued) agent.
            if self.engine.state().status[i] == crate::protocol::DRONE_LOST {
                self.restoring[i] = true;
            }
        }
        self.reattach();
        self.scanner
            .maybe_scan(self.node, self.run, &self.drones, &mut self.roster);
        for e in self.roster.intruders.take_events() {
            self.engine.push_event(e);
        }
        // A restarted agent subscribes its map late: history reaches it at the next update.
        super::ports::refresh_all(&self.drones);
        Ok(())
    }

    fn reattach(&mut self) {
        reattach(
            self.run,
            &self.drones,
            &mut self.roster,
            &mut self.restoring,
            &mut self.engine,
            &mut self.waiter,
        );
    }

    /// Every `checkpoint_every_ticks`, the engine's state for a restarted world (not again
    /// at a resumed world's first tick: it is the checkpoint it started from).
    fn checkpoint(&mut self, tick: u64) -> Result<(), WorldError> {
        let every = self.engine.scenario().run.checkpoint_every_ticks;
        let resume = self.args.resume.is_some();
        if every > 0 && tick.is_multiple_of(every) && !(resume && self.first_tick) {
            let header = TickReport {
                tick,
                kind: REPORT_CHECKPOINT,
                ..TickReport::default()
            };
            let body = ReportBody::Checkpoint(self.engine.to_checkpoint()?);
            self.run
                .send_report(header, &codec::encode("report", &body)?)?;
        }
        self.first_tick = false;
        Ok(())
    }

    /// Paced: report the barrier and wait for the orchestrator's go; false when it stopped
    /// the run instead.
    fn barrier(&mut self, tick: u64) -> Result<bool, WorldError> {
        let header = TickReport {
            tick,
            kind: crate::protocol::REPORT_BARRIER,
            ..TickReport::default()
        };
        self.run
            .send_report(header, &codec::encode("report", &ReportBody::Barrier)?)?;
        for i in connect::wait_for_go(self.run, &mut self.roster, tick)? {
            if self.engine.state().status[i] == crate::protocol::DRONE_LOST {
                self.restoring[i] = true;
            }
        }
        if self.roster.stop_requested {
            return Ok(false);
        }
        // Paced runs are deterministic: a drone being restored (a restarted or continued
        // agent) is waited for here, so it is re-admitted at this tick whatever the
        // machine's timing, once per restoration and for a bounded time.
        let now = Instant::now();
        for i in 0..self.restoring.len() {
            self.restore_until[i] = match (self.restoring[i], self.restore_until[i]) {
                (true, None) => Some(now + self.restore_wait),
                (true, until) => until,
                (false, _) => None,
            };
        }
        while (0..self.restoring.len())
            .any(|i| self.restoring[i] && self.restore_until[i].is_some_and(|t| Instant::now() < t))
        {
            self.reattach();
            std::thread::sleep(Duration::from_millis(1));
        }
        Ok(true)
    }

    /// Builds the frames and sends each flying drone its own; returns when the first left.
    fn frames_out(&mut self) -> Result<u64, WorldError> {
        self.engine.build_frames();
        for (i, why) in self.lose_after_frames.drain(..) {
            self.engine.mark_lost(i, why);
        }
        self.stamps.fill(Stamps::default());
        let first_send_ns = monotonic_ns();
        for (i, ports) in self.drones.iter().enumerate() {
            if !self.engine.expects_command(i) {
                continue;
            }
            let frame = self.engine.frame_mut(i);
            frame.world_send_ns = monotonic_ns();
            self.stamps[i].world_send_ns = frame.world_send_ns;
            // Written once, straight into the shared-memory sample the agent will read.
            let sample = ports.sense.loan_uninit().ipc_for(i as u32, "loan frame")?;
            sample
                .write_payload(*self.engine.frame(i))
                .send()
                .ipc_for(i as u32, "send frame")?;
        }
        // The wake-ups once all frames are out: one futex wake for the board, one event per
        // other agent.
        self.run.notify_tick(&self.drones);
        Ok(first_send_ns)
    }

    /// Waits for this tick's commands (or the loss timeout / the realtime deadline) and
    /// sorts the realtime misses into held commands, zero commands and losses; returns
    /// them and when the last came in.
    fn gather(&mut self, wakes: &WakeSet, tick: u64) -> Result<(wait::Collected, u64), WorldError> {
        let n = self.drones.len();
        self.expected.clear();
        self.expected
            .extend((0..n).map(|i| self.engine.expects_command(i)));
        let deadline = self.schedule.as_ref().map(|s| s.deadline(tick));
        let (drones, engine) = (&self.drones, &self.engine);
        let resend = |i: usize| super::remote::resend_frame(&drones[i], engine.frame(i));
        let inbox = wait::Inbox {
            wakes,
            drones: &self.drones,
            board: self.run.board.as_ref(),
        };
        let wanted = wait::TickWait {
            tick,
            expected: &self.expected,
            tokens: &self.roster.flying_token,
            deadline,
            // A silent remote drone may have lost its frame on the link.
            resend: &resend,
        };
        let mut outcome = self.waiter.collect(&inbox, &wanted)?;
        for (d, key, detail) in std::mem::take(&mut outcome.forged) {
            self.roster.intruders.record(key, d, detail);
        }
        let last_in_ns = monotonic_ns();
        if let Some(s) = &mut self.schedule {
            // Any command, even a late one, shows the agent alive: only silence is loss.
            for (i, c) in outcome.commands.iter().enumerate() {
                if c.is_some() {
                    s.answered(i);
                }
            }
            for (d, _) in &outcome.rejections {
                s.answered(*d as usize);
            }
            for &i in &outcome.missed {
                self.engine
                    .push_event(crate::protocol::Event::DeadlineMiss { drone: i as u32 });
                if s.silent_for(i) >= self.loss_timeout {
                    outcome.lost.push((
                        i,
                        format!(
                            "no command within the loss timeout of {:.2} s",
                            self.loss_timeout.as_secs_f64()
                        ),
                    ));
                } else if !self.hold_on_miss {
                    outcome.commands[i] = Some(crate::protocol::Command::zero(i as u32, tick));
                }
            }
        }
        Ok((outcome, last_in_ns))
    }

    /// Declares the lost drones, steps the engine with the commands and reports the tick.
    fn apply_and_report(
        &mut self,
        tick: u64,
        outcome: wait::Collected,
        first_send_ns: u64,
        last_in_ns: u64,
    ) -> Result<(), WorldError> {
        for (i, reason) in &outcome.lost {
            self.engine.mark_lost(*i, reason);
            // The next agent needs the map: publish it while the lost agent's node still
            // holds the service's other slot (world/src/node/map.rs).
            let map =
                crate::scenario::drone_map(self.engine.scenario(), &self.args.run_id, *i as u32);
            if let Err(e) = self.drones[*i].map.rejoin(&map) {
                tracing::warn!(drone = i, "cannot publish the map again: {e}");
            }
            self.roster.verified[*i] = false;
            // A replacement announced before the old agent was found dead (a restart of a
            // live agent): admit it as soon as it attaches.
            if self.roster.expected_pid[*i] != self.roster.flying_pid[*i] {
                self.restoring[*i] = true;
            }
        }
        for (i, c) in outcome.commands.iter().enumerate() {
            if let Some(c) = c {
                self.stamps[i].agent_receive_ns = c.agent_receive_ns;
                self.stamps[i].agent_done_ns = c.agent_done_ns;
                self.stamps[i].world_receive_ns = outcome.received_ns[i];
                // An admitted agent answers frames only after it read its map: the world
                // drops its map publisher (four descriptors per drone; world/src/node/map.rs).
                // A realtime miss's stand-in command proves nothing.
                if self.roster.verified[i] && !outcome.missed.contains(&i) {
                    self.drones[i].map.leave();
                }
            }
        }
        if !self.descriptors_logged && self.drones.iter().all(|d| d.map.has_left()) {
            self.descriptors_logged = true;
            tracing::info!(
                fds = open_descriptors(),
                drones = self.drones.len(),
                "descriptors while flying (every map left)"
            );
        }
        let step_start = monotonic_ns();
        let (record, report) =
            self.engine
                .apply(&outcome.commands, &self.stamps, &outcome.rejections, 0);
        let world_step_ns = monotonic_ns() - step_start;
        let record = crate::protocol::TickRecord {
            world_step_ns,
            makespan_ns: last_in_ns.saturating_sub(first_send_ns),
            ..record
        };
        let header = TickReport {
            tick,
            kind: REPORT_TICK,
            live: report.live,
            arrived: self.engine.state().arrived,
            lost: self.engine.state().lost,
            collisions_drone_drone: report.collisions_drone_drone,
            collisions_drone_obstacle: report.collisions_drone_obstacle,
            min_separation_m: report.min_separation_m,
            min_obstacle_clearance_m: report.min_obstacle_clearance_m,
            makespan_ns: last_in_ns.saturating_sub(first_send_ns),
            // Stamped by send_report.
            token: [0; 2],
        };
        self.run
            .send_report(header, &codec::encode("report", &ReportBody::Tick(record))?)
    }

    /// The end: every attached agent gets a stop frame, the orchestrator DONE; the report
    /// service lives until the orchestrator has read everything and says so.
    pub(super) fn end(mut self) -> Result<(), WorldError> {
        for (i, ports) in self.drones.iter().enumerate() {
            // Reach agents attached since the last connection update too (a late restart).
            let _ = ports.sense.update_connections();
            let mut frame = *self.engine.frame(i);
            frame.tick = self.engine.tick();
            frame.flags |= FRAME_STOP;
            let _ = ports.sense.send_copy(frame);
        }
        self.run.notify_tick(&self.drones);
        let done = TickReport {
            tick: self.engine.tick(),
            kind: REPORT_DONE,
            arrived: self.engine.state().arrived,
            lost: self.engine.state().lost,
            ..TickReport::default()
        };
        self.run.send_report(
            done,
            &codec::encode("report", &ReportBody::Done(String::new()))?,
        )?;
        let deadline = Instant::now() + Duration::from_secs(10);
        while !self.roster.stop_requested && Instant::now() < deadline {
            connect::drain_control(self.run, &mut self.roster)?;
            std::thread::sleep(Duration::from_millis(2));
        }
        Ok(())
    }
}
