//! The world's wait on the tick board (`crate::protocol::board`): when every missing drone's
//! agent answers there, the world sleeps on one futex word at a time instead of its
//! WaitSet (see [`wait_on_board`]).
use std::time::{Duration, Instant};

use super::wait::{Collected, Due};
use crate::protocol::board::WorldBoard;

/// While a board drone's command is missing along with one answering on its wake event, the
/// world looks at the channels at least this often.
pub(super) const BOARD_SLICE: Duration = Duration::from_micros(500);

/// How a wait for commands went on the tick board.
#[derive(Debug, PartialEq, Eq)]
pub(super) enum BoardWait {
    /// Every missing drone's agent is on the board: waited there; this many came.
    Done(usize),
    /// Some missing drones are on the board, others answer on its wake event.
    Mixed,
    /// No missing drone is on the board.
    NoBoard,
}

/// Waits on the board when every missing drone's agent answers there. The world needs a
/// wake-up only when the last command is in, so it sleeps on one word at a time: that of
/// the missing drone which answered last before (the agents are woken in the order they
/// went to sleep, so the order repeats from tick to tick), and after each wake-up it looks
/// at the channel of every drone whose word moved. Only the drone slept on is armed: the
/// others' answers cost no wake-up call. Until all are in or `slice` passed.
pub(super) fn wait_on_board(
    board: &WorldBoard,
    due: &Due,
    out: &mut Collected,
    slice: Duration,
    order: &mut ArrivalOrder,
) -> BoardWait {
    let n = due.drones.len();
    let (mut on_board, mut off_board) = (0usize, 0usize);
    for i in 0..n {
        if due.pending(i, out) {
            if board.attached(i) {
                on_board += 1;
            } else {
                off_board += 1;
            }
        }
    }
    if on_board == 0 {
        return BoardWait::NoBoard;
    }
    if off_board > 0 {
        return BoardWait::Mixed;
    }
    let end = Instant::now() + slice;
    // Each missing drone's word as last read: its channel is looked at when the word moved.
    // Kept across ticks: no allocation per wait once it has grown to the swarm's size.
    let mut seen = std::mem::take(&mut order.seen);
    seen.clear();
    seen.extend(
        (0..n)
            .filter(|&i| due.pending(i, out))
            .map(|i| (i, board.sequence(i))),
    );
    let mut got = 0;
    for &(i, _) in &seen {
        got += order.drained(i, due.drain(i, out));
    }
    loop {
        seen.retain(|&(i, _)| due.pending(i, out));
        let now = Instant::now();
        let Some(&(target, last)) = seen.iter().max_by_key(|&&(i, _)| order.rank(i)) else {
            break;
        };
        if now >= end {
            break;
        }
        // Arm, then look at its channel: an answer after the arm moves the word.
        let armed = board.arm(target);
        if armed != last {
            got += order.drained(target, due.drain(target, out));
        }
        if due.pending(target, out) {
            if let Err(e) = board.wait_answer(target, armed, end - now) {
                // Not expected; looking again after a short sleep still collects every answer.
                static WARNED: std::sync::Once = std::sync::Once::new();
                WARNED.call_once(|| tracing::warn!("futex wait on the answer board failed: {e}"));
                std::thread::sleep(slice.min(BOARD_SLICE));
            }
        }
        board.disarm(target);
        got += take_moved(board, due, &mut seen, out, order);
    }
    order.seen = seen;
    BoardWait::Done(got)
}

/// Drains the channel of every pending drone whose word moved since `seen`; returns how
/// many of this tick's commands came. The word is read before the channel: an answer after
/// the read moves it again.
fn take_moved(
    board: &WorldBoard,
    due: &Due,
    seen: &mut [(usize, u32)],
    out: &mut Collected,
    order: &mut ArrivalOrder,
) -> usize {
    let mut got = 0;
    for entry in seen.iter_mut() {
        let (i, last) = *entry;
        if !due.pending(i, out) {
            continue;
        }
        let now_seq = board.sequence(i);
        if now_seq != last {
            entry.1 = now_seq;
            got += order.drained(i, due.drain(i, out));
        }
    }
    got
}

/// The order in which commands came, tick after tick: the world sleeps on the drone that
/// came last before.
#[derive(Debug, Default)]
pub struct ArrivalOrder {
    rank: Vec<u64>,
    next: u64,
    /// The board wait's (drone, last word) buffer.
    seen: Vec<(usize, u32)>,
}

impl ArrivalOrder {
    fn rank(&self, i: usize) -> u64 {
        self.rank.get(i).copied().unwrap_or(0)
    }

    /// Notes drone i's command as the latest when `got` is 1; returns `got`.
    fn drained(&mut self, i: usize, got: usize) -> usize {
        if got > 0 {
            if self.rank.len() <= i {
                self.rank.resize(i + 1, 0);
            }
            self.next += 1;
            self.rank[i] = self.next;
        }
        got
    }
}
