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

fn run_id_of(out: &Path) -> String {
    wait_for_file(&out.join("run.json"), Duration::from_secs(60));
    // run.json is written in one go after every process started.
    std::thread::sleep(Duration::from_millis(50));
    read_json(&out.join("run.json"))["run_id"]
        .as_str()
        .unwrap()
        .to_string()
}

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
fn forged_reports_after_the_worlds_death_neither_end_nor_shape_the_run() {
    let _shared = common::run_shared();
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
    assert_nothing_left(&out);
}
