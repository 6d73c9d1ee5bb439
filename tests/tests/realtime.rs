//! Realtime mode end to end (`swarm run --mode realtime --hz H`): the world ticks on its
//! own schedule; a drone whose command is not in by the tick's deadline misses it (counted
//! per drone, the drone keeps its last command), a late command is stale. Margins, not
//! timing bounds: the late fixture agent answers 800 ms after its frame, more than a whole
//! tick at 3 Hz, and the others, answering at once, have 333–500 ms per tick.
use crate::common;

use std::process::Stdio;
use std::time::Duration;

use common::*;

#[test]
fn a_late_agent_misses_its_deadlines_and_only_it() {
    let _shared = common::run_shared();
    let tmp = tempfile::tempdir().unwrap();
    let sc = write_scenario(tmp.path(), "rt.toml", REALTIME_SCENARIO, "");
    let out = tmp.path().join("run");
    let late = format!("1={}", env!("CARGO_BIN_EXE_bad-agent"));
    let m = run_swarm_env(
        &[
            sc.to_str().unwrap(),
            "--mode",
            "realtime",
            "--hz",
            "3",
            "--no-report",
            "--agent-exe",
            &late,
        ],
        &out,
        &[("SWARM_FIXTURE", "late:800")],
    );
    assert_eq!(m["ticks"], 12, "the world kept its schedule to the end");
    let misses = m["deadline_misses_by_drone"].as_object().unwrap();
    assert!(
        misses.get("1").and_then(|v| v.as_u64()).unwrap_or(0) > 0,
        "the late drone missed deadlines: {misses:?}"
    );
    assert!(
        misses.keys().all(|k| k == "1"),
        "only the late drone missed: {misses:?}"
    );
    assert!(
        m["stale_commands"].as_u64().unwrap() > 0,
        "late commands are stale"
    );
    assert_eq!(m["lost_agents"], 0, "a late agent is not a lost one");
    assert_nothing_left(&out);
}

#[test]
fn normal_agents_at_a_low_rate_miss_nothing_and_lockstep_stays_the_default() {
    let _shared = common::run_shared();
    let tmp = tempfile::tempdir().unwrap();
    let sc = write_scenario(tmp.path(), "rt.toml", REALTIME_SCENARIO, "");
    let sc = sc.to_str().unwrap();
    let m = run_swarm(
        &[
            sc,
            "--mode",
            "realtime",
            "--hz",
            "2",
            "--max-ticks",
            "6",
            "--no-report",
        ],
        &tmp.path().join("rt"),
    );
    assert_eq!(m["ticks"], 6);
    assert_eq!(
        m["deadline_misses"], 0,
        "{:?}",
        m["deadline_misses_by_drone"]
    );
    assert_eq!(m["lost_agents"], 0);
    // The world's pacing thread tried each realtime priority; the run flew either way.
    let p = m["realtime_priorities"]
        .as_object()
        .expect("realtime_priorities");
    for k in ["sched_fifo", "cpu_affinity", "mlockall"] {
        let v = p.get(k).and_then(|v| v.as_str()).unwrap_or("");
        assert!(
            v.starts_with("applied") || v.starts_with("refused ("),
            "{k}: {p:?}"
        );
    }
    assert_nothing_left(&tmp.path().join("rt"));
    // Without --mode, lockstep: identical to the in-process twin.
    let a = run_swarm(&[sc, "--no-report"], &tmp.path().join("ls"));
    let b = run_swarm(&[sc, "--no-report", "--in-process"], &tmp.path().join("ip"));
    assert!(
        a.get("realtime_priorities").is_none(),
        "lockstep raises no priority"
    );
    assert_eq!(a["digest"], b["digest"]);
    // Realtime without a rate is refused before any process starts.
    let o = wait_bounded(
        swarm()
            .args(["run", sc, "--mode", "realtime", "--out"])
            .arg(tmp.path().join("bad"))
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap(),
        Duration::from_secs(30),
        "swarm run --mode realtime without --hz",
    );
    assert_eq!(o.status.code(), Some(2));
    assert!(!tmp.path().join("bad/run.json").exists());
}
