//! Trust, proved with real processes (docs/ARCHITECTURE.md, Channels): a rogue that forges
//! the world's reports after the world's death cannot end or shape the run; a rogue that
//! takes a dead agent's slots and rewrites its node details to the restarted agent's pid is
//! never admitted; lurkers on the run's services are recorded once each.
use crate::common;

use std::path::Path;
use std::process::{Child, Stdio};
use std::time::Duration;

use common::*;
use serde_json::Value;

fn rogue(mode: &str, args: &[&str]) -> Child {
    std::process::Command::new(env!("CARGO_BIN_EXE_rogue-agent"))
        .env("SWARM_FIXTURE", mode)
        .args(args)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
}

fn verdict(child: Child, what: &str) -> Value {
    let out = wait_bounded(child, Duration::from_secs(120), what);
    let line = String::from_utf8_lossy(&out.stdout);
    serde_json::from_str(line.trim()).unwrap_or_else(|e| {
        panic!(
            "{what} said {line:?} ({e}); stderr: {}",
            String::from_utf8_lossy(&out.stderr)
        )
    })
}

fn finished(run: Child, out: &Path) -> Value {
    let run = wait_bounded(run, Duration::from_secs(240), "attacked run");
    assert!(
        run.status.success(),
        "{}\n{}",
        String::from_utf8_lossy(&run.stderr),
        logs_of(out)
    );
    read_json(&out.join("metrics.json"))
}

fn intruder_entries(m: &Value) -> Vec<Value> {
    m["faults"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|f| f["event"] == "intruder_refused")
        .cloned()
        .collect()
}

const BASE: [&str; 6] = [
    "--agents",
    "6",
    "--policy",
    "fixed-compute",
    "--fixed-compute-us",
    "5000",
];

#[test]
#[ignore = "races a restarting world or agent (the rogue must win a slot in a short window); run by .ci/run with --ignored, up to 3 attempts"]
fn forged_reports_after_the_worlds_death_neither_end_nor_shape_the_run() {
    // A race against the restarting world: it runs with no other run on the machine.
    let _alone = common::run_alone();
    let tmp = tempfile::tempdir().unwrap();
    let s = scenario("open.toml");
    let s = s.to_str().unwrap();
    let mut args = vec![s, "--max-ticks", "120"];
    args.extend(BASE);
    let alone = run_swarm(
        &[&args[..], &["--in-process"]].concat(),
        &tmp.path().join("alone"),
    );

    let out = tmp.path().join("forged");
    let run = spawn_run(&[&args[..], &["--fault", "kill-world@60"]].concat(), &out);
    let run_id = run_id_of(&out);
    let forger = rogue("forge-report", &[&run_id]);
    let attacked = finished(run, &out);
    let v = verdict(forger, "forger");
    assert!(
        v["forged_reports"].as_u64().unwrap_or(0) > 0,
        "the forger sent nothing, so the test proves nothing: {v}"
    );
    assert_eq!(
        attacked["digest"], alone["digest"],
        "forged reports changed the run"
    );
    assert_eq!(attacked["ticks"], alone["ticks"]);
    assert_eq!(attacked["arrived"], alone["arrived"]);
    assert_eq!(attacked["world_restarts"], 1);
    assert!(
        attacked["intruders"].as_u64().unwrap_or(0) >= 1,
        "the forger is not recorded: {}",
        attacked["faults"]
    );
    assert_nothing_left(&out);
}

#[test]
#[ignore = "races a restarting world or agent (the rogue must win a slot in a short window); run by .ci/run with --ignored, up to 3 attempts"]
fn a_rogue_spoofing_the_restarted_agents_pid_is_never_admitted() {
    let _shared = common::run_shared();
    let tmp = tempfile::tempdir().unwrap();
    let s = scenario("open.toml");
    let s = s.to_str().unwrap();
    let out = tmp.path().join("spoofed");
    let mut args = vec![s, "--max-ticks", "100"];
    args.extend(BASE);
    args.extend(["--fault", "kill:3@10", "--fault", "restart:3@60"]);
    let run = spawn_run(&args, &out);
    let run_id = run_id_of(&out);
    let spoofer = rogue("spoof-owner", &[&run_id, "3", out.to_str().unwrap()]);
    let m = finished(run, &out);
    let v = verdict(spoofer, "spoofer");
    assert_eq!(v["took_slots"], true, "{v}");
    assert!(
        v["spoofed_pid"].as_u64().unwrap_or(0) > 0
            && v["details_rewritten"].as_u64().unwrap_or(0) > 0,
        "the spoof did not happen, so the test proves nothing: {v}"
    );
    assert_eq!(
        v["listed_pid"], v["spoofed_pid"],
        "iceoryx2 does not list the spoofed pid, so the test proves nothing: {v}"
    );
    let faults = m["faults"].as_array().unwrap();
    // Drone 3 is either flown by the restarted agent or stays lost; the rogue's commands
    // (5 m/s, over the limit, so any applied one would be counted as clamped) never are.
    assert!(
        m["rejected_by_drone"].get("3").is_none(),
        "a command of the rogue was applied to drone 3: {faults:?}"
    );
    let intruders = intruder_entries(&m);
    assert!(
        intruders.iter().any(|f| f["drone"] == 3),
        "the spoofer is not recorded: {faults:?}"
    );
    assert!(m["intruders"].as_u64().unwrap() >= 1);
    // The spoofer holds drone 3's slots at every re-attach attempt (each tick): it is
    // logged once, not once per tick.
    let warnings = intruder_warnings(&out);
    assert!(
        warnings.len() <= intruders.len(),
        "{} WARN lines for {} intruders: {warnings:#?}",
        warnings.len(),
        intruders.len()
    );
    assert_nothing_left(&out);
}

/// The world log's WARN lines about intruders.
fn intruder_warnings(out: &Path) -> Vec<String> {
    let mut lines = Vec::new();
    for entry in std::fs::read_dir(out.join("logs")).unwrap().flatten() {
        if !entry.file_name().to_string_lossy().starts_with("world") {
            continue;
        }
        let text = std::fs::read_to_string(entry.path()).unwrap_or_default();
        lines.extend(
            text.lines()
                .filter(|l| l.contains("WARN") && l.contains("intruder"))
                .map(str::to_string),
        );
    }
    lines
}

#[test]
fn lurkers_on_the_runs_services_are_recorded_once_each() {
    let _shared = common::run_shared();
    let tmp = tempfile::tempdir().unwrap();
    let s = scenario("open.toml");
    let s = s.to_str().unwrap();
    // Long enough that the lurker (3 s) overlaps several once-a-second scans: 50 ms of
    // compute per tick keeps the 6 drones flying for about 3.5 s (they arrive at tick ~68).
    let args = vec![
        s,
        "--max-ticks",
        "700",
        "--agents",
        "6",
        "--policy",
        "fixed-compute",
        "--fixed-compute-us",
        "50000",
    ];
    let alone = run_swarm(
        &[&args[..], &["--in-process"]].concat(),
        &tmp.path().join("alone"),
    );
    let out = tmp.path().join("lurked");
    let run = spawn_run(&args, &out);
    let run_id = run_id_of(&out);
    let lurker = rogue("lurk", &[&run_id]);
    let v = verdict(lurker, "lurker");
    // Drone 0's map has one agent slot, its agent's: a lurker cannot even read it.
    assert_eq!(v["map_subscriber"], false, "{v}");
    assert!(
        v["map_refusal"]
            .as_str()
            .unwrap_or("")
            .contains("ExceedsMax"),
        "{v}"
    );
    assert_eq!(v["created_service"], true, "{v}");
    assert!(v["notified"].as_u64().unwrap_or(0) > 0, "{v}");
    let m = finished(run, &out);
    let intruders = intruder_entries(&m);
    let count = |needle: &str| {
        intruders
            .iter()
            .filter(|f| f["detail"].as_str().unwrap_or("").contains(needle))
            .count()
    };
    assert_eq!(count("world/wake notifier"), 1, "{intruders:?}");
    assert_eq!(count("swarm/v1/lurker"), 1, "{intruders:?}");
    assert!(m["intruders"].as_u64().unwrap() >= 2, "{}", m["intruders"]);
    assert_eq!(m["digest"], alone["digest"], "the lurker changed the run");
    assert_eq!(m["ticks"], alone["ticks"]);
    // One WARN line per intruder, not one per tick or per scan.
    let warnings = intruder_warnings(&out);
    assert!(
        warnings.len() <= intruders.len(),
        "{} WARN lines for {} intruders: {warnings:#?}",
        warnings.len(),
        intruders.len()
    );
    assert_nothing_left(&out);
}

/// Lines of iceoryx2's console logger (`<counter> [W] <origin>` then `| <message>`; see
/// iceoryx2-bb-loggers' console.rs) or any terminal colour code.
fn iceoryx2_lines(stderr: &str) -> Vec<&str> {
    stderr
        .lines()
        .filter(|l| {
            let mut words = l.split_whitespace();
            let counter = words
                .next()
                .is_some_and(|w| w.bytes().all(|b| b.is_ascii_digit()));
            let level = words
                .next()
                .is_some_and(|w| w.len() == 3 && w.starts_with('[') && w.ends_with(']'));
            (counter && level) || l.starts_with("| ") || l.contains('\x1b')
        })
        .collect()
}

/// No process of the run (its world and agents name the run folder) is left.
fn no_process_names(out: &Path) {
    let needle = out.to_string_lossy().to_string();
    let deadline = std::time::Instant::now() + Duration::from_secs(10);
    loop {
        let left: Vec<String> = std::fs::read_dir("/proc")
            .unwrap()
            .flatten()
            .filter(|e| {
                e.file_name()
                    .to_string_lossy()
                    .parse::<u64>()
                    .is_ok_and(alive)
            })
            .filter_map(|e| std::fs::read(e.path().join("cmdline")).ok())
            .map(|c| String::from_utf8_lossy(&c).replace('\0', " "))
            .filter(|c| c.contains(&needle))
            .collect();
        if left.is_empty() {
            return;
        }
        assert!(
            std::time::Instant::now() < deadline,
            "left behind: {left:?}"
        );
        std::thread::sleep(Duration::from_millis(50));
    }
}

#[test]
fn a_spawn_failure_is_one_line_without_iceoryx2_noise() {
    let _shared = common::run_shared();
    let tmp = tempfile::tempdir().unwrap();
    let exe = tmp.path().join("not-executable");
    std::fs::write(&exe, "#!/bin/sh\n").unwrap();
    let out = tmp.path().join("spawn-failed");
    let s = scenario("open.toml");
    let agent_exe = format!("1={}", exe.display());
    let child = swarm()
        .arg("run")
        .arg(&s)
        .args(["--agents", "4", "--max-ticks", "20", "--quiet"])
        .args(["--agent-exe", &agent_exe, "--out"])
        .arg(&out)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let o = wait_bounded(child, Duration::from_secs(120), "run with a bad agent exe");
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(3), "{stderr}");
    assert!(
        stderr.contains("cannot start agent-1") && stderr.contains("not-executable"),
        "the error does not name the cause: {stderr}"
    );
    let noise = iceoryx2_lines(&stderr);
    assert!(
        noise.is_empty(),
        "iceoryx2 log lines reached the terminal: {noise:#?}"
    );
    no_process_names(&out);
}

#[test]
#[ignore = "races a restarting world or agent (the rogue must win a slot in a short window); run by .ci/run with --ignored, up to 3 attempts"]
fn a_world_that_cannot_restart_names_its_cause_without_iceoryx2_noise() {
    // A race against the restarting world: it runs with no other run on the machine.
    let _alone = common::run_alone();
    let tmp = tempfile::tempdir().unwrap();
    let s = scenario("open.toml");
    let s = s.to_str().unwrap();
    let out = tmp.path().join("squatted");
    let mut args = vec![s, "--max-ticks", "200", "--fault", "kill-world@60"];
    args.extend(BASE);
    let run = spawn_run(&args, &out);
    let run_id = run_id_of(&out);
    let squatter = rogue("squat-control", &[&run_id]);
    let o = wait_bounded(run, Duration::from_secs(240), "squatted run");
    let v = verdict(squatter, "squatter");
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert_eq!(
        v["squatted"], true,
        "the restarted world won the slot, so the test proves nothing: {stderr}"
    );
    assert_eq!(o.status.code(), Some(3), "{stderr}");
    // The restarted world's own error (the last line of its log) reaches the user, with the
    // log it is in.
    assert!(
        stderr.contains("control subscriber failed") && stderr.contains("world-restart1.log"),
        "the world's failure does not reach the orchestrator's error: {stderr}\n{}",
        logs_of(&out)
    );
    let noise = iceoryx2_lines(&stderr);
    assert!(
        noise.is_empty(),
        "iceoryx2 log lines reached the terminal: {noise:#?}"
    );
    assert_nothing_left(&out);
}
