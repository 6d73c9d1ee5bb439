//! The tick board: one futex wake-up per tick for every built-in agent, and a futex per
//! drone for the answers, in small shared-memory files of the run root (tmpfs) beside
//! iceoryx2's. The frames and commands still travel over iceoryx2; the board only wakes.
//!
//! - `tick.board` holds the tick sequence. Only the world writes it: it is created with mode
//!   0444 in the run root, hard-linked into every drone folder, and agents map it
//!   read-only (a sandboxed agent sees it on a read-only bind mount, so it cannot even
//!   `chmod` it), so it is no channel between agents. The world bumps
//!   it once all frames of a tick are out and wakes every waiting agent with one
//!   `FUTEX_WAKE` (instead of one wake-up per agent); an agent sleeps in `FUTEX_WAIT` on it.
//! - `answer.board` in drone i's folder belongs to drone i's agent (mode 0600, in a folder
//!   no other agent sees):
//!   the agent bumps its answer sequence after it published the command and wakes the world
//!   only when the world sleeps on this word (`sleeping`, written by the world). The world
//!   sleeps on one missing drone's word at a time (see `node::wait`). Arming the word
//!   before looking at the channel makes a lost wake-up impossible: an answer after the arm
//!   changes the word, and `FUTEX_WAIT` returns at once.
//!
//! A restarted world opens the same files again (the agents keep them mapped), so a board
//! outlives the world incarnation that created it; the orchestrator removes it with the run
//! root. Agents that find no board (Python and `--agent-cmd` agents, which never look, and a
//! remote host without one) keep the iceoryx2 events (`drone/<i>/tick`, `drone/<i>/wake`).
#![allow(unsafe_code)]

use std::fs::{File, OpenOptions};
use std::io;
use std::os::unix::fs::{OpenOptionsExt, PermissionsExt};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU32, Ordering};
use std::time::Duration;

use memmap2::{MmapOptions, MmapRaw};

use crate as protocol;
use crate::folder::create_folder;
use crate::futex::futex;

/// Size of one board file: one page (the mapping's granularity anyway).
const BOARD_BYTES: usize = 4096;

/// Marks a board file as this layout; a file without it is refused, not used.
const BOARD_MAGIC: u32 = 0x5353_4231; // "SSB1"

/// The words of `tick.board` (the world writes, agents read).
#[repr(C)]
struct TickWords {
    magic: AtomicU32,
    /// Bumped once per tick after the frames are out (and after the stop frames).
    sequence: AtomicU32,
}

/// The words of `answer-<i>.board`.
#[repr(C)]
struct AnswerWords {
    magic: AtomicU32,
    /// Bumped by the agent after each command it published; the world's futex word.
    sequence: AtomicU32,
    /// 1 while the world sleeps on `sequence` (written by the world only).
    sleeping: AtomicU32,
    /// Set to 1 by the agent when it opens the board: the world may then wait on this
    /// drone's word instead of the `world/wake` event.
    attached: AtomicU32,
}

/// Path of the tick board of run `run_id` (the world's file; each drone folder holds a
/// hard link of it, [`TICK_FILE`]).
pub fn tick_path(run_id: &str) -> PathBuf {
    protocol::run_root(run_id).join(TICK_FILE)
}

/// The tick board's name in a drone folder.
pub const TICK_FILE: &str = "tick.board";

/// The answer board's name in a drone folder.
pub const ANSWER_FILE: &str = "answer.board";

/// Puts the tick board into a drone folder as a hard link (the same inode, so one
/// `FUTEX_WAKE` reaches every agent); an old link (a restarted world's) is replaced.
fn link_tick(tick_file: &Path, folder: &Path) -> io::Result<()> {
    let link = folder.join(TICK_FILE);
    match std::fs::hard_link(tick_file, &link) {
        Err(e) if e.kind() == io::ErrorKind::AlreadyExists => {
            std::fs::remove_file(&link)?;
            std::fs::hard_link(tick_file, &link)
        }
        other => other,
    }
}

/// Opens (creating it when missing) a board file for reading and writing, of `mode` when
/// created. A file of mode 0444 (the tick board of an earlier world incarnation) is made
/// writable for the open and read-only again.
fn open_rw(path: &Path, mode: u32) -> io::Result<File> {
    let open = || {
        OpenOptions::new()
            .read(true)
            .write(true)
            .create(true)
            .mode(mode)
            .custom_flags(libc::O_NOFOLLOW | libc::O_CLOEXEC)
            .open(path)
    };
    let file = match open() {
        Err(e) if e.kind() == io::ErrorKind::PermissionDenied => {
            std::fs::set_permissions(path, std::fs::Permissions::from_mode(0o600))?;
            open()?
        }
        other => other?,
    };
    if file.metadata()?.len() < BOARD_BYTES as u64 {
        file.set_len(BOARD_BYTES as u64)?;
    }
    file.set_permissions(std::fs::Permissions::from_mode(mode))?;
    Ok(file)
}

fn map_rw(path: &Path, mode: u32) -> io::Result<MmapRaw> {
    let file = open_rw(path, mode)?;
    // The mapping outlives the descriptor: the world keeps no descriptor per drone.
    MmapOptions::new().len(BOARD_BYTES).map_raw(&file)
}

fn check_magic(path: &Path, magic: &AtomicU32) -> io::Result<()> {
    match magic.load(Ordering::Acquire) {
        BOARD_MAGIC => Ok(()),
        other => Err(io::Error::other(format!(
            "{}: not a tick board (magic {other:#x})",
            path.display()
        ))),
    }
}

/// How a futex wait ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Woken {
    /// Woken, or the word had already moved (or a signal came): look again.
    Moved,
    /// The timeout passed.
    TimedOut,
}

/// A futex call's result as a [`Woken`]; errors other than the expected ones are returned.
fn woken(ret: libc::c_long) -> io::Result<Woken> {
    if ret >= 0 {
        return Ok(Woken::Moved);
    }
    let e = io::Error::last_os_error();
    match e.raw_os_error() {
        Some(libc::EAGAIN) | Some(libc::EINTR) => Ok(Woken::Moved),
        Some(libc::ETIMEDOUT) => Ok(Woken::TimedOut),
        _ => Err(e),
    }
}

/// The world's side of the boards of a run.
#[derive(Debug)]
pub struct WorldBoard {
    tick: MmapRaw,
    answers: Vec<MmapRaw>,
}

// SAFETY: the mappings are shared memory accessed only through atomics.
unsafe impl Send for WorldBoard {}

impl WorldBoard {
    /// Creates the run's boards, one answer board per drone folder of `layouts` (drone
    /// order) and a link of the tick board beside it, or opens them again (a restarted
    /// world).
    pub fn create(run_id: &str, layouts: &[protocol::DroneLayout]) -> io::Result<Self> {
        let drones = layouts.len();
        let tick_file = tick_path(run_id);
        let tick = map_rw(&tick_file, 0o444)?;
        let answers = layouts
            .iter()
            .map(|l| {
                let folder = l.folder();
                create_folder(&folder)?;
                link_tick(&tick_file, &folder)?;
                map_rw(&folder.join(ANSWER_FILE), 0o600)
            })
            .collect::<io::Result<Vec<_>>>()?;
        let board = WorldBoard { tick, answers };
        board
            .tick_words()
            .magic
            .store(BOARD_MAGIC, Ordering::Release);
        for i in 0..drones {
            let w = board.answer(i);
            w.magic.store(BOARD_MAGIC, Ordering::Release);
            // A world that died while it slept on this word left it armed.
            w.sleeping.store(0, Ordering::SeqCst);
        }
        Ok(board)
    }

    fn tick_words(&self) -> &TickWords {
        // SAFETY: the mapping is BOARD_BYTES long, page-aligned, and lives as long as self.
        unsafe { &*(self.tick.as_ptr() as *const TickWords) }
    }

    fn answer(&self, i: usize) -> &AnswerWords {
        // SAFETY: as for tick_words.
        unsafe { &*(self.answers[i].as_ptr() as *const AnswerWords) }
    }

    /// Wakes every agent waiting for a tick (one system call for all of them).
    pub fn publish_tick(&self) {
        let seq = &self.tick_words().sequence;
        seq.fetch_add(1, Ordering::SeqCst);
        futex(seq, libc::FUTEX_WAKE, i32::MAX as u32, None);
    }

    /// True when drone i's agent waits and answers through the board.
    pub fn attached(&self, i: usize) -> bool {
        i < self.answers.len() && self.answer(i).attached.load(Ordering::Acquire) != 0
    }

    /// Arms drone i's word for a wait: from now on its agent wakes the world; returns the
    /// answer sequence to wait on. Look at the channel only after this.
    pub fn arm(&self, i: usize) -> u32 {
        let w = self.answer(i);
        w.sleeping.store(1, Ordering::SeqCst);
        w.sequence.load(Ordering::SeqCst)
    }

    /// Drone i's answer sequence now (compare with the one [`Self::arm`] returned).
    pub fn sequence(&self, i: usize) -> u32 {
        self.answer(i).sequence.load(Ordering::SeqCst)
    }

    /// Ends the wait on drone i's word (its agent stops making the wake-up call).
    pub fn disarm(&self, i: usize) {
        self.answer(i).sleeping.store(0, Ordering::SeqCst);
    }

    /// Sleeps until drone i's answer sequence is no longer `armed` (from [`Self::arm`]) or
    /// `timeout` passes.
    pub fn wait_answer(&self, i: usize, armed: u32, timeout: Duration) -> io::Result<Woken> {
        woken(futex(
            &self.answer(i).sequence,
            libc::FUTEX_WAIT,
            armed,
            Some(timeout),
        ))
    }
}

/// An agent's side: the tick board read-only, its own answer board read-write.
#[derive(Debug)]
pub struct AgentBoard {
    tick: MmapRaw,
    answer: MmapRaw,
}

// SAFETY: as for WorldBoard.
unsafe impl Send for AgentBoard {}

impl AgentBoard {
    /// Opens the boards in drone folder `folder` (`DroneLayout::folder`, the agent's view);
    /// `Ok(None)` when it has none (a remote host without boards): the agent then uses the
    /// iceoryx2 events.
    pub fn open(folder: &Path) -> io::Result<Option<Self>> {
        let tick_file = folder.join(TICK_FILE);
        let answer_file = folder.join(ANSWER_FILE);
        let tick = match OpenOptions::new()
            .read(true)
            .custom_flags(libc::O_NOFOLLOW | libc::O_CLOEXEC)
            .open(&tick_file)
        {
            Ok(f) => MmapOptions::new().len(BOARD_BYTES).map_raw_read_only(&f)?,
            Err(e) if e.kind() == io::ErrorKind::NotFound => return Ok(None),
            Err(e) => return Err(e),
        };
        let answer = match OpenOptions::new()
            .read(true)
            .write(true)
            .custom_flags(libc::O_NOFOLLOW | libc::O_CLOEXEC)
            .open(&answer_file)
        {
            Ok(f) => MmapOptions::new().len(BOARD_BYTES).map_raw(&f)?,
            Err(e) if e.kind() == io::ErrorKind::NotFound => return Ok(None),
            Err(e) => return Err(e),
        };
        let board = AgentBoard { tick, answer };
        check_magic(&tick_file, &board.tick_words().magic)?;
        check_magic(&answer_file, &board.answer_words().magic)?;
        board.answer_words().attached.store(1, Ordering::Release);
        Ok(Some(board))
    }

    fn tick_words(&self) -> &TickWords {
        // SAFETY: as for WorldBoard::tick_words (read-only mapping: loads only).
        unsafe { &*(self.tick.as_ptr() as *const TickWords) }
    }

    fn answer_words(&self) -> &AnswerWords {
        // SAFETY: as for WorldBoard::tick_words.
        unsafe { &*(self.answer.as_ptr() as *const AnswerWords) }
    }

    /// The tick sequence now: read it before looking for a frame, wait on it after.
    pub fn tick_sequence(&self) -> u32 {
        self.tick_words().sequence.load(Ordering::SeqCst)
    }

    /// Sleeps until the tick sequence is no longer `seen` or `timeout` passes; with
    /// `spin`, first polls it with `sched_yield` for that long.
    pub fn wait_tick(
        &self,
        seen: u32,
        spin: Option<Duration>,
        timeout: Duration,
    ) -> io::Result<Woken> {
        let seq = &self.tick_words().sequence;
        if let Some(window) = spin {
            let start = std::time::Instant::now();
            while start.elapsed() < window {
                if seq.load(Ordering::Acquire) != seen {
                    return Ok(Woken::Moved);
                }
                std::thread::yield_now();
            }
        }
        woken(futex(seq, libc::FUTEX_WAIT, seen, Some(timeout)))
    }

    /// Says a command was published: bumps the answer word and wakes the world if it sleeps
    /// on it. Call after the command's `send`.
    pub fn answered(&self) {
        let w = self.answer_words();
        // SeqCst on both sides (see WorldBoard::arm): either the world's arm sees the new
        // sequence, or this load sees `sleeping`.
        w.sequence.fetch_add(1, Ordering::SeqCst);
        if w.sleeping.load(Ordering::SeqCst) != 0 {
            futex(&w.sequence, libc::FUTEX_WAKE, 1, None);
        }
    }
}

impl Drop for AgentBoard {
    fn drop(&mut self) {
        self.answer_words().attached.store(0, Ordering::Release);
    }
}

#[cfg(test)]
mod tests;
