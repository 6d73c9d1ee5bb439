//! Fan-in: wait for this tick's command of every live agent, with a loss timeout. Wake-ups
//! come from each drone's own `drone/<i>/wake` event (one WaitSet over all of them, see
//! `wake_set`) or from the tick board (`board_wait`); an agent whose process died is declared lost at
//! once instead of after the timeout.
use std::time::{Duration, Instant};

use iceoryx2::identifiers::UniqueNodeId;

use crate::clock::monotonic_ns;
use crate::engine::Rejection;
use crate::protocol::Command;
use crate::session::Token;

use super::board_wait::{wait_on_board, ArrivalOrder, BoardWait, BOARD_SLICE};
use super::connect::dead_nodes;
use super::ports::DronePorts;
use super::wake_set::WakeSet;
use super::WorldError;
use crate::protocol::board::WorldBoard;

/// The commands of one tick.
#[derive(Debug, Default)]
pub struct Collected {
    /// This tick's command per drone (None = none arrived in time).
    pub commands: Vec<Option<Command>>,
    /// When the world took each command (monotonic ns, 0 = none).
    pub received_ns: Vec<u64>,
    /// Commands not applied: stale ones.
    pub rejections: Vec<(u32, Rejection)>,
    /// Drones whose agent was declared lost this tick, with the reason.
    pub lost: Vec<(usize, String)>,
    /// Realtime: drones whose command was not in by the deadline (not lost).
    pub missed: Vec<usize>,
    /// Commands without the drone's agent token, never applied: (drone, key, detail).
    pub forged: Vec<(u32, String, String)>,
}

/// Where the commands come in, the same every tick of the flight.
#[derive(Clone, Copy)]
pub struct Inbox<'a, 'w, 'l> {
    /// The flight's WaitSet over every drone's wake listener.
    pub wakes: &'a WakeSet<'w, 'l>,
    pub drones: &'a [DronePorts],
    /// The tick board, where the built-in agents answer.
    pub board: Option<&'a WorldBoard>,
}

/// What one tick waits for, and until when.
#[derive(Clone, Copy)]
pub struct TickWait<'a> {
    pub tick: u64,
    /// The drones whose command is due.
    pub expected: &'a [bool],
    /// Each drone's agent token: a command without it is refused.
    pub tokens: &'a [Token],
    /// Realtime: the tick's deadline; lockstep (None): the loss timeout.
    pub deadline: Option<Instant>,
    /// Sends drone i's frame again.
    pub resend: &'a dyn Fn(usize),
}

/// The commands due this tick, as the channel readers need them.
pub(super) struct Due<'a> {
    pub(super) drones: &'a [DronePorts],
    pub(super) expected: &'a [bool],
    pub(super) tick: u64,
    pub(super) tokens: &'a [Token],
}

/// Waits for commands on every drone's `cmd` channel.
pub struct CommandWaiter {
    agent_nodes: Vec<Vec<UniqueNodeId>>,
    yield_window: Option<Duration>,
    loss_timeout: Duration,
    order: ArrivalOrder,
}

/// At most this many samples are taken from one drone's channel per wake-up.
const DRAIN_LIMIT: usize = 4 * super::ports::CMD_BUFFER;

/// How long the world waits before it checks whether a silent agent's process still lives.
const LIVENESS_CHECK_AFTER: Duration = Duration::from_millis(100);

impl CommandWaiter {
    /// A waiter for `drones`' agents (the wake listener is attached to the caller's WaitSet)
    /// that declares a lockstep agent lost after `loss_timeout` of silence.
    pub fn new(drones: &[DronePorts], loss_timeout: Duration) -> Self {
        let agent_nodes = drones.iter().map(|d| d.agent_node_ids()).collect();
        CommandWaiter {
            agent_nodes,
            yield_window: None,
            loss_timeout,
            order: ArrivalOrder::default(),
        }
    }

    /// Wake-up strategy: poll the command channels with `sched_yield` for `us` microseconds
    /// before blocking on the WaitSet (0 = block at once). See docs/performance.md.
    pub fn set_yield_window_us(&mut self, us: u32) {
        self.yield_window = (us > 0).then(|| Duration::from_micros(u64::from(us)));
    }

    /// True when drone `i`'s agent died: its node is listed `Dead`, or its ports are gone
    /// from the drone's services (another process's node creation already cleaned the dead
    /// node up; a live agent's ports are never removed by anyone else).
    fn is_dead(&self, drones: &[DronePorts], i: usize) -> bool {
        let ids = &self.agent_nodes[i];
        if !ids.is_empty() {
            let dead = dead_nodes(drones[i].node.config());
            if ids.iter().any(|id| dead.contains(id)) {
                return true;
            }
        }
        let current = drones[i].agent_node_ids();
        !ids.is_empty() && ids.iter().any(|id| !current.contains(id))
    }

    /// Re-reads which nodes hold drone `i`'s agent-side ports (after a restart).
    pub fn refresh(&mut self, drones: &[DronePorts], i: usize) {
        self.agent_nodes[i] = drones[i].agent_node_ids();
    }

    /// Collects the commands of `wanted.tick` from every drone with `wanted.expected[i]`,
    /// until all are in or the loss timeout passed; silent or dead agents are reported in
    /// `lost`. With `wanted.deadline`, waits only until that instant: drones without a
    /// command are `missed` (dead ones are still `lost`); the caller decides when silence
    /// means loss.
    pub fn collect(&mut self, inbox: &Inbox, wanted: &TickWait) -> Result<Collected, WorldError> {
        let Inbox {
            wakes,
            drones,
            board,
        } = *inbox;
        let expected = wanted.expected;
        let realtime_deadline = wanted.deadline;
        let loss_timeout = self.loss_timeout;
        let due = Due {
            drones,
            expected,
            tick: wanted.tick,
            tokens: wanted.tokens,
        };
        let n = drones.len();
        let mut out = Collected {
            commands: vec![None; n],
            received_ns: vec![0; n],
            ..Collected::default()
        };
        let mut missing = expected.iter().filter(|&&e| e).count();
        // Commands may already be waiting (a fast agent answered before we started waiting).
        for i in 0..n {
            if expected[i] {
                missing -= due.drain(i, &mut out);
            }
        }
        if let Some(window) = self.yield_window {
            // Polling a few microseconds is far cheaper than a cross-core event wake-up. The
            // wake-ups that arrive meanwhile stay pending: the WaitSet fires on them once and
            // finds those channels already drained.
            let poll_start = Instant::now();
            while missing > 0 && poll_start.elapsed() < window {
                missing -= due.sweep(&mut out);
                if missing > 0 {
                    std::thread::yield_now();
                }
            }
        }
        let started = Instant::now();
        let deadline = realtime_deadline.unwrap_or(started + loss_timeout);
        // Lockstep: every LIVENESS_CHECK_AFTER the silent agents' processes are checked, so
        // an agent that dies while the world waits costs about that much, not the loss
        // timeout. Realtime: the deadline is the tick's; liveness is checked once it passed.
        let realtime = realtime_deadline.is_some();
        let mut next_check = started + LIVENESS_CHECK_AFTER;
        while missing > 0 {
            let now = Instant::now();
            if now >= deadline {
                break;
            }
            let mut slice = deadline - now;
            if !realtime {
                slice = slice.min(
                    next_check
                        .saturating_duration_since(now)
                        .max(Duration::from_millis(1)),
                );
            }
            let mut got = 0usize;
            let on_board = board.map_or(BoardWait::NoBoard, |b| {
                wait_on_board(b, &due, &mut out, slice, &mut self.order)
            });
            if let BoardWait::Done(k) = on_board {
                got = k;
            } else {
                if on_board == BoardWait::Mixed {
                    // A missing drone's agent answers on its wake event only, another on the
                    // board: wake up at least every BOARD_SLICE to look at the latter.
                    slice = slice.min(BOARD_SLICE);
                }
                wakes.wait(slice, |i| {
                    // A fired listener names a drone whose channel may hold a command (a
                    // repeated wake-up only costs a look).
                    if i < n && expected[i] && out.commands[i].is_none() {
                        got += due.drain(i, &mut out);
                    }
                })?;
                if on_board == BoardWait::Mixed {
                    got += due.sweep(&mut out);
                }
            }
            missing -= got;
            if missing > 0 && !realtime && Instant::now() >= next_check {
                next_check = Instant::now() + LIVENESS_CHECK_AFTER;
                // A command whose wake-up the WaitSet did not deliver (e.g. the world was
                // not scheduled for a while) is still in its channel: look before judging.
                missing -= due.sweep(&mut out);
                // A silent remote drone may have lost its frame or its command on the link:
                // its frame goes again (its agent answers a tick it answered with the same
                // command; node/remote.rs).
                for i in 0..n {
                    if expected[i] && out.commands[i].is_none() {
                        (wanted.resend)(i);
                    }
                }
                // Only an explicit Dead state counts: a node being listed while another
                // process creates or removes files must not look dead.
                for i in 0..n {
                    if due.pending(i, &out) && self.is_dead(drones, i) {
                        out.lost.push((i, "agent process died".to_string()));
                        let _ = drones[i].node.try_cleanup_dead_nodes();
                        missing -= 1;
                    }
                }
            }
        }
        if realtime_deadline.is_some() {
            let silent: Vec<usize> = (0..n)
                .filter(|&i| expected[i] && out.commands[i].is_none())
                .collect();
            for i in silent {
                if self.is_dead(drones, i) {
                    out.lost.push((i, "agent process died".to_string()));
                    let _ = drones[i].node.try_cleanup_dead_nodes();
                } else {
                    out.missed.push(i);
                }
            }
            return Ok(out);
        }
        // The same before declaring anyone silent: "no command" means none in the channel.
        due.sweep(&mut out);
        for i in 0..n {
            if due.pending(i, &out) {
                out.lost.push((
                    i,
                    format!(
                        "no command within the loss timeout of {:.2} s",
                        loss_timeout.as_secs_f64()
                    ),
                ));
            }
        }
        Ok(out)
    }
}

impl Due<'_> {
    /// True while drone `i`'s command is due, not in, and its agent not lost.
    pub(super) fn pending(&self, i: usize, out: &Collected) -> bool {
        self.expected[i] && out.commands[i].is_none() && !out.lost.iter().any(|(d, _)| *d == i)
    }

    /// Drains the channels of the pending drones that hold samples; returns how many of
    /// this tick's commands came.
    pub(super) fn sweep(&self, out: &mut Collected) -> usize {
        let mut got = 0;
        for i in 0..self.drones.len() {
            if self.pending(i, out) && self.drones[i].cmd.has_samples().unwrap_or(false) {
                got += self.drain(i, out);
            }
        }
        got
    }

    /// Takes every command waiting on drone `i`'s channel; returns 1 if this tick's arrived
    /// now. HELLOs (repeated by an idle agent) are skipped; a command without the agent's
    /// token is never applied.
    pub(super) fn drain(&self, i: usize, out: &mut Collected) -> usize {
        let drones = self.drones;
        let mut got = 0;
        // Bounded: an agent flooding its channel cannot keep the world in this loop.
        for _ in 0..DRAIN_LIMIT {
            let Ok(Some(sample)) = drones[i].cmd.receive() else {
                break;
            };
            let c = *sample.payload();
            if self.tokens.get(i) != Some(&c.token) {
                let node = drones[i].cmd_publisher_node();
                let node = super::connect::node_text(node.as_ref());
                out.forged.push((
                    i as u32,
                    format!("drone/{i}/{node}/token"),
                    format!(
                        "a command without drone {i}'s session token (node {node}) was refused"
                    ),
                ));
                continue;
            }
            if c.is_hello() {
                continue;
            }
            if c.tick == self.tick && out.commands[i].is_none() {
                out.commands[i] = Some(c);
                out.received_ns[i] = monotonic_ns();
                got = 1;
            } else {
                out.rejections.push((i as u32, Rejection::Stale));
            }
        }
        got
    }
}
