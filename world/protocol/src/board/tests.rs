use std::os::unix::fs::PermissionsExt;
use std::sync::mpsc;
use std::time::Duration;

use super::*;

/// A run root of its own for one test, removed at the end.
struct Root(String);

impl Root {
    fn new(tag: &str) -> Self {
        let id = format!("t-board-{tag}-{}", std::process::id());
        std::fs::create_dir_all(protocol::run_root(&id)).expect("run root");
        Root(id)
    }

    /// The first `n` drones' (confined) layouts.
    fn layouts(&self, n: u32) -> Vec<protocol::DroneLayout> {
        (0..n)
            .map(|i| protocol::DroneLayout::world(&self.0, i, true).expect("layout"))
            .collect()
    }

    /// Drone `i`'s folder (as the world sees it).
    fn folder(&self, i: u32) -> PathBuf {
        self.layouts(i + 1)[i as usize].folder()
    }
}

impl Drop for Root {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(protocol::run_root(&self.0));
    }
}

/// Generous: only a lost wake-up (a bug) gets near it.
const HANG: Duration = Duration::from_secs(20);

#[test]
fn an_agent_wakes_on_the_tick_and_the_world_on_its_answer() {
    let root = Root::new("wake");
    let world = WorldBoard::create(&root.0, &root.layouts(3)).expect("world board");
    let agent = AgentBoard::open(&root.folder(2))
        .expect("open")
        .expect("the run has a board");
    assert!(world.attached(2));
    assert!(!world.attached(0), "drone 0's agent never opened its board");

    let seen = agent.tick_sequence();
    let (tx, rx) = mpsc::channel();
    let waiter = std::thread::spawn(move || {
        let woken = agent.wait_tick(seen, None, HANG).expect("futex wait");
        tx.send((woken, agent.tick_sequence())).expect("send");
        agent
    });
    std::thread::sleep(Duration::from_millis(20));
    world.publish_tick();
    let (woken, after) = rx.recv_timeout(HANG).expect("the agent woke");
    assert_eq!(woken, Woken::Moved);
    assert_eq!(after, seen.wrapping_add(1));
    let agent = waiter.join().expect("join");

    // The world sleeps on drone 2's word; the agent's answer wakes it.
    let armed = world.arm(2);
    let (tx, rx) = mpsc::channel();
    let answerer = std::thread::spawn(move || {
        std::thread::sleep(Duration::from_millis(20));
        agent.answered();
        tx.send(()).expect("send");
        agent
    });
    let woken = world.wait_answer(2, armed, HANG).expect("futex wait");
    assert_eq!(woken, Woken::Moved);
    rx.recv_timeout(HANG).expect("the agent answered");
    world.disarm(2);
    let agent = answerer.join().expect("join");
    assert_ne!(world.arm(2), armed, "the answer moved the word");
    world.disarm(2);
    drop(agent);
    assert!(!world.attached(2), "a closed agent board detaches");
}

#[test]
fn an_answer_between_arm_and_wait_is_not_lost() {
    let root = Root::new("race");
    let world = WorldBoard::create(&root.0, &root.layouts(1)).expect("world board");
    let agent = AgentBoard::open(&root.folder(0))
        .expect("open")
        .expect("board");
    let armed = world.arm(0);
    // The answer lands after the world armed the word but before it sleeps: the wait must
    // return at once (the word moved), not after its timeout.
    agent.answered();
    let (tx, rx) = mpsc::channel();
    std::thread::spawn(move || {
        let woken = world.wait_answer(0, armed, Duration::from_secs(3600));
        tx.send(woken.expect("futex wait")).expect("send");
    });
    let woken = rx
        .recv_timeout(HANG)
        .expect("the wait returned although the answer came before it");
    assert_eq!(woken, Woken::Moved);
}

#[test]
fn the_tick_board_is_read_only_and_outlives_a_world() {
    let root = Root::new("reopen");
    let world = WorldBoard::create(&root.0, &root.layouts(1)).expect("world board");
    world.publish_tick();
    world.publish_tick();
    let mode = std::fs::metadata(tick_path(&root.0))
        .expect("tick board")
        .permissions()
        .mode();
    assert_eq!(mode & 0o777, 0o444, "agents can only read the tick board");
    let agent = AgentBoard::open(&root.folder(0))
        .expect("open")
        .expect("board");
    let seen = agent.tick_sequence();
    drop(world);
    // A restarted world opens the same files: the agent's mapping stays the live one.
    let restarted = WorldBoard::create(&root.0, &root.layouts(1)).expect("reopened");
    assert!(restarted.attached(0), "the agent's attachment survives");
    restarted.publish_tick();
    assert_eq!(agent.tick_sequence(), seen.wrapping_add(1));
    let mode = std::fs::metadata(tick_path(&root.0))
        .expect("tick board")
        .permissions()
        .mode();
    assert_eq!(mode & 0o777, 0o444);
}

#[test]
fn no_board_means_none_and_a_foreign_file_is_refused() {
    let root = Root::new("foreign");
    assert!(AgentBoard::open(&root.folder(0)).expect("open").is_none());
    std::fs::write(tick_path(&root.0), vec![0u8; BOARD_BYTES]).expect("write");
    create_folder(&root.folder(0)).expect("folder");
    std::fs::write(root.folder(0).join(TICK_FILE), vec![0u8; BOARD_BYTES]).expect("write");
    std::fs::write(root.folder(0).join(ANSWER_FILE), vec![0u8; BOARD_BYTES]).expect("write");
    let err = AgentBoard::open(&root.folder(0)).expect_err("no magic");
    assert!(err.to_string().contains("not a tick board"), "{err}");
}

#[test]
fn a_wait_without_an_answer_times_out() {
    let root = Root::new("timeout");
    let world = WorldBoard::create(&root.0, &root.layouts(2)).expect("world board");
    let _agent = AgentBoard::open(&root.folder(1))
        .expect("open")
        .expect("board");
    let armed = world.arm(1);
    let woken = world
        .wait_answer(1, armed, Duration::from_millis(5))
        .expect("futex wait");
    assert_eq!(woken, Woken::TimedOut);
}
