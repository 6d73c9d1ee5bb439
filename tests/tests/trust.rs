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
    "fixed-delay",
    "--fixed-compute-us",
    "5000",
];

#[test]
fn forged_reports_after_the_worlds_death_neither_end_nor_shape_the_run() {
    let _shared = common::run_shared();
    let tmp = tempfile::tempdir().unwrap();
    let s = scenario("open.toml");
    let s = s.to_str().unwrap();
    let mut args = vec![s, "--max-ticks", "120"];
    args.extend(BASE);
    let alone = run_swarm(&in_process_twin(&args), &tmp.path().join("alone"));

    let out = tmp.path().join("forged");
    // The world stays dead for 3 s: the forger, which strikes once the first world's pid is
    // gone, has the dead world's slots for that long (its sends take about 1 s).
    let fault = ["--fault", &format!("kill-world@60+{WORLD_DOWN_S}s")];
    let run = spawn_run(&[&args[..], &fault[..]].concat(), &out);
    let run_id = run_id_of(&out);
    let forger = rogue("forge-report", &[&run_id, out.to_str().unwrap()]);
    let attacked = finished(run, &out);
    let v = verdict(forger, "forger");
    assert!(
        v["while_down"].as_u64().unwrap_or(0) > 0,
        "the forger sent nothing while the world was dead, so the test proves nothing: {v}"
    );
    assert_eq!(
        attacked["digest"], alone["digest"],
        "forged reports changed the run"
    );
    assert_eq!(attacked["ticks"], alone["ticks"]);
    assert_eq!(attacked["arrived"], alone["arrived"]);
    assert_eq!(attacked["world_restarts"], 1);
    // Its one publisher is recorded once, however many reports it forged.
    let intruders = intruder_entries(&attacked);
    let forged: Vec<_> = intruders
        .iter()
        .filter(|f| {
            f["detail"]
                .as_str()
                .unwrap_or("")
                .starts_with("a report (kind")
        })
        .collect();
    assert_eq!(
        forged.len(),
        1,
        "the forger is not recorded once: {intruders:?}"
    );
    assert_nothing_left(&out);
}

/// How long the trust tests' killed world stays dead (`kill-world@T+Ds`).
const WORLD_DOWN_S: u32 = 3;

#[test]
fn a_rogue_spoofing_the_restarted_agents_pid_is_never_admitted() {
    let _shared = common::run_shared();
    let tmp = tempfile::tempdir().unwrap();
    // The long wall, so the drones still fly when the agent is restarted; 5 ms asleep
    // per tick, so the 400 ticks between the agent's kill and its restart last at least 2 s:
    // the spoofer, which strikes once the first agent's pid is gone, takes the slots in
    // that window, before the restarted agent exists.
    // A loss timeout of 5 s, not 0.5 (the kill is seen at once anyway).
    let sc = patient_long_wall_scenario(tmp.path(), 700);
    let sc = sc.to_str().unwrap();
    let args = [sc, "--agents", "4", "--policy", "fixed-delay"];
    let args = [&args[..], &["--fixed-compute-us", "5000"]].concat();
    let kill = ["--fault", "kill:3@200"];
    let twin = run_swarm(&[&args[..], &kill[..]].concat(), &tmp.path().join("twin"));
    assert_nothing_left(&tmp.path().join("twin"));
    let out = tmp.path().join("spoofed");
    let restart = ["--fault", "restart:3@600"];
    // Without a sandbox (the flat layout the spoofer speaks): the ownership check is then
    // the only guard of the drone's slots.
    let off = ["--isolation", "off"];
    let run = spawn_run(
        &[&args[..], &kill[..], &restart[..], &off[..]].concat(),
        &out,
    );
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
    // The spoofer holds drone 3's slots: the restarted agent never attaches, the spoofer
    // is never admitted, and drone 3 stays lost exactly as without the restart.
    assert!(
        !faults
            .iter()
            .any(|f| f["event"] == "agent_restored" && f["drone"] == 3),
        "drone 3 was re-admitted: {faults:?}"
    );
    assert_eq!(m["restarts"], 0, "{faults:?}");
    // The rogue's commands (5 m/s, over the limit, so any applied one would be counted as
    // clamped) never are.
    assert!(
        m["rejected_by_drone"].get("3").is_none(),
        "a command of the rogue was applied to drone 3: {faults:?}"
    );
    for k in ["digest", "ticks", "arrived", "lost_agents"] {
        assert_eq!(m[k], twin[k], "{k}: the spoofer changed the run");
    }
    let intruders = intruder_entries(&m);
    assert!(
        intruders.iter().any(|f| f["drone"] == 3),
        "the spoofer is not recorded: {faults:?}"
    );
    // The spoofer holds drone 3's slots at every re-attach attempt (each tick): it is
    // logged once, not once per tick.
    logged_once_each(&out, &intruders);
    assert_nothing_left(&out);
}

/// A lost drone's map (its start and goal) waits for the drone's next agent: a process that
/// takes the map's free slot meanwhile gets nothing, and the restarted agent gets the map.
#[test]
fn a_lost_drones_map_goes_to_its_next_agent_alone() {
    let _shared = common::run_shared();
    let tmp = tempfile::tempdir().unwrap();
    let sc = patient_long_wall_scenario(tmp.path(), 900);
    let sc = sc.to_str().unwrap();
    // 5 ms asleep per tick (`fixed-delay`): the 600 ticks between the kill and the restart last at
    // least 3 s, the peeker's second plus its wait for the dead agent fit in well before.
    let args = [sc, "--agents", "4", "--policy", "fixed-delay"];
    let args = [&args[..], &["--fixed-compute-us", "5000"]].concat();
    let faults = ["--fault", "kill:3@200", "--fault", "restart:3@800"];
    let off = ["--isolation", "off"];
    let twin = run_swarm(
        &[&args[..], &faults[..], &off[..]].concat(),
        &tmp.path().join("twin"),
    );
    let out = tmp.path().join("peeked");
    let run = spawn_run(&[&args[..], &faults[..], &off[..]].concat(), &out);
    let run_id = run_id_of(&out);
    let peeker = rogue("peek-map", &[&run_id, "3", out.to_str().unwrap()]);
    let m = finished(run, &out);
    let v = verdict(peeker, "peeker");
    assert_eq!(v["subscribed"], true, "the peeker never got the slot: {v}");
    assert_eq!(
        v["map_received"], false,
        "the lost drone's map reached a stranger: {v}"
    );
    let faults = m["faults"].as_array().unwrap();
    assert!(
        faults
            .iter()
            .any(|f| f["event"] == "agent_restored" && f["drone"] == 3),
        "the restarted agent never got its map: {faults:?}"
    );
    for k in ["digest", "ticks", "arrived", "lost_agents"] {
        assert_eq!(m[k], twin[k], "{k}: the peeker changed the run");
    }
    assert_nothing_left(&out);
}

/// The world logs at most one WARN line per recorded intruder (not one per tick or scan).
fn logged_once_each(out: &Path, intruders: &[Value]) {
    let warnings = intruder_warnings(out);
    assert!(
        warnings.len() <= intruders.len(),
        "{} WARN lines for {} intruders: {warnings:#?}",
        warnings.len(),
        intruders.len()
    );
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
    // Long enough that the lurker (3 s) overlaps several once-a-second scans: 50 ms asleep
    // per tick (`fixed-delay`) keeps the 6 drones flying for about 3.5 s (they arrive at tick ~68).
    let args = vec![
        s,
        "--max-ticks",
        "700",
        "--agents",
        "6",
        "--policy",
        "fixed-delay",
        "--fixed-compute-us",
        "50000",
    ];
    let alone = run_swarm(&in_process_twin(&args), &tmp.path().join("alone"));
    let out = tmp.path().join("lurked");
    // Without a sandbox (the flat layout the lurker speaks): the scan is then the guard.
    let run = spawn_run(&[&args[..], &["--isolation", "off"]].concat(), &out);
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
    assert_eq!(count("drone/0/wake notifier"), 1, "{intruders:?}");
    let lurker = format!("swarm/v{}/lurker", swarm_world::protocol::PROTOCOL_VERSION);
    assert_eq!(count(&lurker), 1, "{intruders:?}");
    assert!(m["intruders"].as_u64().unwrap() >= 2, "{}", m["intruders"]);
    assert_eq!(m["digest"], alone["digest"], "the lurker changed the run");
    assert_eq!(m["ticks"], alone["ticks"]);
    // One WARN line per intruder, not one per tick or per scan.
    logged_once_each(&out, &intruders);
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
fn a_world_that_cannot_restart_names_its_cause_without_iceoryx2_noise() {
    let _shared = common::run_shared();
    let tmp = tempfile::tempdir().unwrap();
    let s = scenario("open.toml");
    let s = s.to_str().unwrap();
    let out = tmp.path().join("squatted");
    // The squatter strikes once the first world's pid is gone and has 3 s to take the
    // dead world's control slot before the orchestrator restarts the world.
    let fault = format!("kill-world@60+{WORLD_DOWN_S}s");
    let mut args = vec![s, "--max-ticks", "200", "--fault", &fault];
    args.extend(BASE);
    let run = spawn_run(&args, &out);
    let run_id = run_id_of(&out);
    let squatter = rogue("squat-control", &[&run_id, out.to_str().unwrap()]);
    let o = wait_bounded(run, Duration::from_secs(240), "squatted run");
    let v = verdict(squatter, "squatter");
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert_eq!(
        v["squatted"], true,
        "the squatter did not take the slot, so the test proves nothing: {v}\n{stderr}"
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
