//! Faults end to end (docs/faults.md): every fault kind of the plan, supervision (lost,
//! restarted and continued agents), the world's checkpoint restart with an unchanged
//! lockstep digest, misbehaving agents that never hurt the others, and nothing left behind.
use crate::common;

use std::path::{Path, PathBuf};
use std::process::Stdio;
use std::time::Duration;

use common::*;
use serde_json::Value;

/// The fault tests' scenario (`common::FAULTS_SCENARIO`) with `extra` appended, as
/// `dir/faults.toml` (the name the error messages are checked for).
fn write_faults_scenario(dir: &Path, extra: &str) -> PathBuf {
    write_scenario(dir, "faults.toml", FAULTS_SCENARIO, extra)
}

fn bad_agent() -> &'static str {
    env!("CARGO_BIN_EXE_bad-agent")
}

/// Runs `swarm run` with `env` set, bounded; the metrics.
fn run_env(args: &[&str], out: &Path, env: &[(&str, &str)]) -> Value {
    run_env_unlocked(args, out, env)
}

fn run_env_unlocked(args: &[&str], out: &Path, env: &[(&str, &str)]) -> Value {
    run_swarm_env(&[args, &["--no-report"][..]].concat(), out, env)
}

/// `faults` entries of `m` as (event, kind, drone).
fn fault_list(m: &Value) -> Vec<(String, String, Option<u64>)> {
    m["faults"]
        .as_array()
        .expect("faults")
        .iter()
        .map(|f| {
            (
                f["event"].as_str().unwrap().to_string(),
                f["kind"].as_str().unwrap().to_string(),
                f["drone"].as_u64(),
            )
        })
        .collect()
}

fn has(m: &Value, kind: &str, drone: Option<u64>) -> bool {
    fault_list(m)
        .iter()
        .any(|(_, k, d)| k == kind && (drone.is_none() || *d == drone))
}

/// Every tick 0..ticks appears exactly once in ticks.csv.
fn assert_no_missing_tick(out: &Path, m: &Value) {
    let text = std::fs::read_to_string(out.join("ticks.csv")).unwrap();
    let ticks: Vec<u64> = text
        .lines()
        .skip(1)
        .filter_map(|l| l.split(',').next()?.parse().ok())
        .collect();
    let n = m["ticks"].as_u64().unwrap();
    assert_eq!(
        ticks,
        (0..n).collect::<Vec<_>>(),
        "ticks.csv is 0..{n} once each"
    );
}

/// The shared scenarios load, the soak's too (`tests/soak.sh` is not run by `cargo test`, so
/// this keeps its file from rotting).
#[test]
fn the_fault_and_soak_scenarios_load() {
    let _shared = common::run_shared();
    use swarm_world::scenario::{load_str, Overrides};
    for (name, text, drones) in [
        ("faults.toml", FAULTS_SCENARIO, 4),
        ("soak.toml", SOAK_SCENARIO, 64),
    ] {
        let s = load_str(text, name, &Overrides::default()).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(s.drones(), drones, "{name}");
    }
}

#[test]
fn malformed_fault_specs_are_refused_with_the_grammar_before_any_process() {
    let _shared = common::run_shared();
    let tmp = tempfile::tempdir().unwrap();
    let sc = write_faults_scenario(tmp.path(), "");
    for spec in [
        "kill:9@3",
        "stall:1@4",
        "noise:-1@2..9",
        "explode:1@2",
        "random-kill:3",
    ] {
        let out = wait_bounded(
            swarm()
                .args(["run", sc.to_str().unwrap(), "--fault", spec, "--out"])
                .arg(tmp.path().join("run"))
                .stdout(Stdio::piped())
                .stderr(Stdio::piped())
                .spawn()
                .unwrap(),
            Duration::from_secs(30),
            "swarm run --fault",
        );
        assert_eq!(out.status.code(), Some(2), "{spec}: exit 2");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains("grammar: kill:DRONE@TICK"), "{spec}: {err}");
        assert!(
            !tmp.path().join("run/run.json").exists(),
            "{spec}: no run started"
        );
    }
    // A bad [[faults]] entry in the scenario names the file and line.
    let sc = write_faults_scenario(tmp.path(), "\n[[faults]]\nspec = \"kill:1\"\n");
    let out = wait_bounded(
        swarm()
            .args(["run", sc.to_str().unwrap(), "--out"])
            .arg(tmp.path().join("run"))
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap(),
        Duration::from_secs(30),
        "swarm run [[faults]]",
    );
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("faults.toml:") && err.contains("grammar"),
        "{err}"
    );
}

#[test]
fn kill_world_restarts_from_the_checkpoint_with_the_same_digest() {
    let _shared = common::run_shared();
    let tmp = tempfile::tempdir().unwrap();
    let sc = write_faults_scenario(tmp.path(), "");
    let sc = sc.to_str().unwrap();
    let clean = run_env(&[sc, "--in-process"], &tmp.path().join("clean"), &[]);
    let out = tmp.path().join("killed");
    let killed = run_env(
        &[sc, "--fault", "kill-world@40", "--fault", "kill-world@80"],
        &out,
        &[],
    );
    assert_eq!(
        digest(&killed),
        digest(&clean),
        "kill-world changes nothing"
    );
    assert_eq!(killed["ticks"], clean["ticks"]);
    assert_eq!(killed["world_restarts"], 2);
    assert!(has(&killed, "kill_world", None) && has(&killed, "world_resumed", None));
    assert_eq!(killed["lost_agents"], 0, "agents survive the world's death");
    assert_no_missing_tick(&out, &killed);
    assert_all_gone(&out);
}

#[test]
fn kill_restart_and_stall_are_supervised() {
    let _shared = common::run_shared();
    let tmp = tempfile::tempdir().unwrap();
    // kill + restart from the scenario's [[faults]], stall from the CLI. With process faults
    // the world waits at a barrier before every tick, so each fault lands exactly after its
    // tick: its event, and the loss it causes, are in the next tick's record.
    let sc = write_faults_scenario(
        tmp.path(),
        "\n[[faults]]\nspec = \"kill:1@10\"\n\n[[faults]]\nspec = \"restart:1@40\"\n",
    );
    let out = tmp.path().join("run");
    let m = run_env(
        &[sc.to_str().unwrap(), "--fault", "stall:2@15+45"],
        &out,
        &[],
    );
    assert!(has(&m, "kill", Some(1)), "{:?}", fault_list(&m));
    assert!(has(&m, "restart", Some(1)));
    assert!(has(&m, "stall", Some(2)) && has(&m, "continue", Some(2)));
    assert!(has(&m, "agent_lost", Some(1)) && has(&m, "agent_lost", Some(2)));
    assert!(
        has(&m, "agent_restored", Some(1)),
        "restarted agent re-attached"
    );
    assert!(
        has(&m, "agent_restored", Some(2)),
        "continued agent re-admitted"
    );
    assert_eq!(m["lost_agents"], 2);
    assert_eq!(m["restarts"], 2);
    let at = |kind: &str, drone: u64| -> Vec<u64> {
        m["faults"]
            .as_array()
            .unwrap()
            .iter()
            .filter(|f| f["kind"] == kind && f["drone"].as_u64() == Some(drone))
            .map(|f| f["tick"].as_u64().unwrap())
            .collect()
    };
    assert_eq!(at("kill", 1), vec![11], "kill:1@10 lands after tick 10");
    assert_eq!(at("agent_lost", 1), vec![11], "drone 1 misses tick 11");
    assert_eq!(
        at("restart", 1),
        vec![41],
        "restart:1@40 lands after tick 40"
    );
    assert_eq!(
        at("stall", 2),
        vec![16],
        "stall:2@15+45 stops it after tick 15"
    );
    assert_eq!(
        at("agent_lost", 2),
        vec![16],
        "the stopped drone misses tick 16"
    );
    assert_eq!(at("continue", 2), vec![61], "and continues after tick 60");
    for (_, kind, d) in fault_list(&m) {
        assert!(
            matches!(d, Some(1) | Some(2)),
            "only drones 1 and 2 are hit: {kind} {d:?}"
        );
    }
    assert_no_missing_tick(&out, &m);
    assert_all_gone(&out);
}

#[test]
fn random_kills_with_restarts_and_on_agent_loss_land() {
    let _shared = common::run_shared();
    let tmp = tempfile::tempdir().unwrap();
    let sc = write_faults_scenario(tmp.path(), "");
    let text = std::fs::read_to_string(&sc).unwrap().replace(
        "checkpoint_every_ticks = 25",
        "checkpoint_every_ticks = 25\non_agent_loss = \"hover\"",
    );
    std::fs::write(&sc, text).unwrap();
    let out = tmp.path().join("run");
    let m = run_env(
        &[
            sc.to_str().unwrap(),
            "--fault",
            "random-kill:0.03,restart-after:5",
        ],
        &out,
        &[],
    );
    let kills = fault_list(&m)
        .iter()
        .filter(|(_, k, _)| k == "kill")
        .count();
    assert!(kills > 0, "some agents were killed: {:?}", fault_list(&m));
    assert!(m["restarts"].as_u64().unwrap() > 0, "and restarted");
    assert_no_missing_tick(&out, &m);
    assert_all_gone(&out);

    // With on_agent_loss = "land" a killed drone leaves the airspace.
    let text = std::fs::read_to_string(&sc)
        .unwrap()
        .replace("on_agent_loss = \"hover\"", "on_agent_loss = \"land\"");
    std::fs::write(&sc, text).unwrap();
    let out = tmp.path().join("land");
    let m = run_env(&[sc.to_str().unwrap(), "--fault", "kill:0@5"], &out, &[]);
    assert_eq!(m["lost_agents"], 1);
    let csv = std::fs::read_to_string(out.join("ticks.csv")).unwrap();
    assert!(!csv.is_empty());
    assert_all_gone(&out);
}

#[test]
fn kill_only_plans_are_reproducible() {
    let _shared = common::run_shared();
    // Paced, a kill lands exactly after its tick, so the same plan flies the same way twice;
    // and the kills change the flight (else this would prove nothing).
    let tmp = tempfile::tempdir().unwrap();
    let sc = write_faults_scenario(tmp.path(), "");
    let sc = sc.to_str().unwrap();
    let plan = ["--fault", "kill:1@12", "--fault", "kill:3@30"];
    let first = run_env(&[&[sc][..], &plan[..]].concat(), &tmp.path().join("a"), &[]);
    let second = run_env(&[&[sc][..], &plan[..]].concat(), &tmp.path().join("b"), &[]);
    let clean = run_env(&[sc, "--in-process"], &tmp.path().join("clean"), &[]);
    assert_eq!(first["lost_agents"], 2);
    assert_eq!(
        digest(&first),
        digest(&second),
        "same kill plan, same flight"
    );
    assert_ne!(
        digest(&first),
        digest(&clean),
        "the kills changed the flight"
    );
    assert_all_gone(&tmp.path().join("a"));
    assert_all_gone(&tmp.path().join("b"));
}

#[test]
fn sensor_faults_are_deterministic_in_both_modes() {
    let _shared = common::run_shared();
    let tmp = tempfile::tempdir().unwrap();
    let sc = write_faults_scenario(tmp.path(), "");
    let sc = sc.to_str().unwrap();
    let clean = run_env(&[sc, "--in-process"], &tmp.path().join("clean"), &[]);
    let faults = [
        "--fault",
        "noise:0.3@10..60",
        "--fault",
        "dropout:0.5@20..70",
        "--fault",
        "delay:5@30..90",
    ];
    let mut args = vec![sc];
    args.extend(faults);
    let multi = run_env(&args, &tmp.path().join("multi"), &[]);
    args.push("--in-process");
    let single = run_env(&args, &tmp.path().join("single"), &[]);
    assert_eq!(
        digest(&multi),
        digest(&single),
        "lockstep == in-process with sensor faults"
    );
    assert_ne!(
        digest(&multi),
        digest(&clean),
        "the sensor faults change the flight"
    );
    for k in ["noise", "dropout", "delay"] {
        assert!(
            has(&multi, k, None),
            "{k} burst recorded: {:?}",
            fault_list(&multi)
        );
    }
    assert_all_gone(&tmp.path().join("multi"));
}

#[test]
fn misbehaving_agents_hurt_only_themselves() {
    let _shared = common::run_shared();
    let tmp = tempfile::tempdir().unwrap();
    let sc = write_faults_scenario(tmp.path(), "");
    let sc = sc.to_str().unwrap();
    let exe = format!("1={}", bad_agent());
    for mode in [
        "crash",
        "hang",
        "silent-after:10",
        "nan",
        "inf",
        "huge",
        "wrong-tick",
        "flood",
    ] {
        let out = tmp.path().join(mode.replace(':', "-"));
        // Lost agents are what this study looks at: kept, not failed (exit 0).
        let m = run_env(
            &[
                sc,
                "--agent-exe",
                &exe,
                "--max-ticks",
                "40",
                "--allow-lost-agents",
            ],
            &out,
            &[("SWARM_FIXTURE", mode)],
        );
        assert_eq!(m["ticks"], 40, "{mode}: the world kept ticking");
        let rejected = m["rejected_by_drone"].as_object().unwrap();
        assert!(
            rejected.keys().all(|k| k == "1"),
            "{mode}: rejections only against drone 1: {rejected:?}"
        );
        for (_, kind, d) in fault_list(&m) {
            assert_eq!(d, Some(1), "{mode}: only drone 1 is affected ({kind})");
        }
        match mode {
            "crash" | "hang" | "silent-after:10" => {
                assert_eq!(m["lost_agents"], 1, "{mode}: drone 1 lost");
                assert_eq!(m["outcome"], "agents_lost", "{mode}: not injected");
            }
            "wrong-tick" | "flood" => {
                assert!(
                    m["stale_commands"].as_u64().unwrap() > 0,
                    "{mode}: stale counted"
                );
            }
            _ => assert!(rejected.contains_key("1"), "{mode}: rejections counted"),
        }
        // Every other drone's command was applied on its tick: the only tick with a flying
        // drone and no command is the one at which drone 1 was declared lost.
        let csv = std::fs::read_to_string(out.join("ticks.csv")).unwrap();
        let header: Vec<&str> = csv.lines().next().unwrap().split(',').collect();
        let col = header
            .iter()
            .position(|h| *h == "misses")
            .expect("misses column");
        let misses: u64 = csv
            .lines()
            .skip(1)
            .filter_map(|l| l.split(',').nth(col)?.parse::<u64>().ok())
            .sum();
        assert!(misses <= 1, "{mode}: {misses} ticks without a command");
        assert_no_missing_tick(&out, &m);
        assert_all_gone(&out);
    }
}

#[test]
fn orchestrator_death_takes_every_child_and_the_next_run_cleans_up() {
    let _alone = common::run_alone();
    let tmp = tempfile::tempdir().unwrap();
    let sc = write_faults_scenario(tmp.path(), "");
    let out = tmp.path().join("doomed");
    // A hanging agent keeps the world waiting, so the run is alive when we kill it.
    let mut cmd = swarm();
    cmd.args([
        "run",
        sc.to_str().unwrap(),
        "--quiet",
        "--no-report",
        "--agent-exe",
    ])
    .arg(format!("0={}", bad_agent()))
    .env("SWARM_FIXTURE", "hang")
    .arg("--out")
    .arg(&out)
    .stdout(Stdio::null())
    .stderr(Stdio::null());
    let mut child = cmd.spawn().unwrap();
    wait_for_file(&out.join("run.json"), Duration::from_secs(60));
    let info = read_json(&out.join("run.json"));
    let run_id = info["run_id"].as_str().unwrap().to_string();
    let root = swarm_world::protocol::run_root(&run_id);
    // run.json is written before the run's iceoryx2 root exists.
    wait_for_file(&root, Duration::from_secs(60));
    child.kill().unwrap();
    child.wait().unwrap();
    let mut pids: Vec<u64> = info["agent_pids"]
        .as_array()
        .unwrap()
        .iter()
        .filter_map(Value::as_u64)
        .collect();
    pids.extend(info["world_pid"].as_u64());
    let deadline = std::time::Instant::now() + Duration::from_secs(10);
    while pids.iter().any(|&p| alive(p)) {
        assert!(
            std::time::Instant::now() < deadline,
            "children outlived the orchestrator"
        );
        std::thread::sleep(Duration::from_millis(50));
    }
    assert!(
        root.exists(),
        "the dead run left its files (to be cleaned by the next run)"
    );
    // The next run removes them.
    let next = tmp.path().join("next");
    run_env_unlocked(&[sc.to_str().unwrap(), "--max-ticks", "5"], &next, &[]);
    assert!(!root.exists(), "stale run root removed");
    let prefix = format!("swarm_{run_id}_");
    let shm: Vec<String> = std::fs::read_dir("/dev/shm")
        .unwrap()
        .flatten()
        .map(|e| e.file_name().to_string_lossy().to_string())
        .filter(|n| n.starts_with(&prefix))
        .collect();
    assert!(shm.is_empty(), "stale shm removed: {shm:?}");
    assert_all_gone(&next);
}
