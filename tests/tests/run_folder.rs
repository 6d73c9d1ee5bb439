//! A run folder belongs to one run at a time: a second run on a busy `--out` is refused
//! (exit 2, naming the folder) without touching it, and the first run's recording still
//! replays. Its logs are plain text.
use crate::common;

use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use common::*;

fn signal(pid: u32, sig: &str) {
    let ok = Command::new("kill")
        .args([sig, &pid.to_string()])
        .status()
        .expect("kill")
        .success();
    assert!(ok, "kill {sig} {pid}");
}

#[test]
fn a_second_run_on_a_busy_out_folder_exits_2_and_the_first_still_replays() {
    let _shared = common::run_shared();
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("run");
    let s = scenario("default.toml");
    let s = s.to_str().unwrap();
    let args = [s, "--agents", "8", "--max-ticks", "80"];
    let mut first = spawn_run(&args, &out);
    let pid = first.id();
    // The lock is taken (and our pid written) before anything else of the run: stopping
    // the first run there keeps it busy for as long as the test needs, with no race.
    let lock = out.join("run.lock");
    let deadline = Instant::now() + Duration::from_secs(60);
    while std::fs::read_to_string(&lock).ok().as_deref() != Some(pid.to_string().as_str()) {
        assert!(
            Instant::now() < deadline,
            "the first run did not lock {lock:?}"
        );
        std::thread::sleep(Duration::from_millis(5));
    }
    signal(pid, "-STOP");
    let scenario_before = std::fs::read(out.join("scenario.toml")).ok();

    let second = wait_bounded(
        spawn_run(&[s, "--agents", "4", "--max-ticks", "20"], &out),
        Duration::from_secs(60),
        "second swarm run",
    );
    let still_running = first.try_wait().expect("try_wait").is_none();
    signal(pid, "-CONT");
    assert!(
        still_running,
        "the first run ended before the second started"
    );
    let err = String::from_utf8_lossy(&second.stderr);
    assert_eq!(
        second.status.code(),
        Some(2),
        "a busy folder exits 2: {err}"
    );
    assert!(
        err.contains(&out.display().to_string()) && err.contains("in use by another run"),
        "the error names the folder: {err}"
    );
    assert!(
        err.contains(&format!("pid {pid}")),
        "and the run holding it: {err}"
    );

    let done = wait_bounded(first, Duration::from_secs(240), "first swarm run");
    assert!(
        done.status.success(),
        "the first run: {}\n{}",
        String::from_utf8_lossy(&done.stderr),
        logs_of(&out)
    );
    if let Some(before) = scenario_before {
        assert_eq!(std::fs::read(out.join("scenario.toml")).unwrap(), before);
    }
    let replay = wait_bounded(
        swarm()
            .arg("replay")
            .arg(&out)
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap(),
        Duration::from_secs(120),
        "swarm replay",
    );
    assert!(
        replay.status.success(),
        "the first run's recording replays: {}{}",
        String::from_utf8_lossy(&replay.stdout),
        String::from_utf8_lossy(&replay.stderr)
    );
    assert_nothing_left(&out);
}

/// The world's and the agents' logs are files in the run folder: tracing writes no colour
/// codes there (only a terminal gets them), even with colour allowed (no `NO_COLOR`).
#[test]
fn the_run_s_log_files_hold_no_colour_codes() {
    let _shared = common::run_shared();
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("run");
    let s = scenario("default.toml");
    let child = swarm()
        .arg("run")
        .args([s.to_str().unwrap(), "--agents", "4", "--max-ticks", "20"])
        .arg("--out")
        .arg(&out)
        .arg("--quiet")
        .env_remove("NO_COLOR")
        .env("RUST_LOG", "info")
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn swarm run");
    let o = wait_bounded(child, Duration::from_secs(240), "swarm run");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let mut logs = Vec::new();
    let mut info_lines = 0;
    for e in std::fs::read_dir(out.join("logs"))
        .expect("logs/")
        .flatten()
    {
        let bytes = std::fs::read(e.path()).expect("read a log");
        let text = String::from_utf8_lossy(&bytes);
        assert!(
            !bytes.contains(&0x1b),
            "{} holds an ESC byte:\n{text}",
            e.path().display()
        );
        info_lines += text.lines().filter(|l| l.contains("INFO")).count();
        logs.push(e.file_name().to_string_lossy().into_owned());
    }
    assert!(logs.len() >= 5, "the world's and 4 agents' logs: {logs:?}");
    // Tracing lines were written (the ones colour codes would mark).
    assert!(info_lines > 0, "no INFO line in {logs:?}");
}
