//! Solid bodies end to end: drones that fly into a tree or into each other crash in the
//! multi-process run as in the in-process twin (same digest), count in `crashed` and never
//! in `arrived`, their agents' exits are no lost agents, the recording replays to the same
//! metrics and the report shows them; `on_contact = "pass_through"` flies the old run.
use std::time::Duration;

use crate::common;

use common::*;

const CRASH: &str = include_str!("../data/crash.toml");

#[test]
fn crashes_are_the_same_in_both_modes_never_arrivals_and_no_lost_agents() {
    let _shared = common::run_shared();
    let tmp = tempfile::tempdir().unwrap();
    let path = write_scenario(tmp.path(), "crash.toml", CRASH, "");
    let path = path.to_str().unwrap();
    let multi_dir = tmp.path().join("multi");
    let multi = run_swarm(&[path], &multi_dir);
    let single = run_swarm(&[path, "--in-process"], &tmp.path().join("single"));
    assert_eq!(
        digest(&multi),
        digest(&single),
        "multi-process and in-process differ"
    );
    for m in [&multi, &single] {
        assert_eq!(m["crashed"], 3, "{m}");
        assert_eq!(m["crashed_into_obstacle"], 1, "{m}");
        assert_eq!(m["crashed_into_drone"], 2, "{m}");
        assert_eq!(m["arrived"], 1, "only drone 3 arrives: {m}");
        assert_eq!(m["outcome"], "completed", "{m}");
        assert_eq!(
            m["lost_agents"], 0,
            "a crashed drone's agent is not lost: {m}"
        );
        let crashes = m["crashes"].as_array().expect("crashes");
        let hits: Vec<String> = crashes
            .iter()
            .map(|c| format!("{} {}", c["drone"], c["hit"]))
            .collect();
        assert_eq!(
            hits,
            ["0 {\"obstacle\":0}", "1 {\"drone\":2}", "2 {\"drone\":1}"],
            "{m}"
        );
        // Drone 0 stopped with its body on the bark (x = 14.5 − 0.05).
        let x = crashes[0]["position_m"][0].as_f64().unwrap();
        assert!((x - 14.45).abs() < 1e-6, "{x}");
    }
    assert_eq!(multi["crashes"], single["crashes"]);
    assert_eq!(multi["ticks"], single["ticks"]);
    assert_nothing_left(&multi_dir);

    // The recording replays to the same metrics and marks the crashed drones.
    let replay = swarm()
        .arg("replay")
        .arg(&multi_dir)
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("spawn swarm replay");
    let replay = wait_bounded(replay, Duration::from_secs(60), "swarm replay");
    assert!(
        replay.status.success(),
        "{}",
        String::from_utf8_lossy(&replay.stderr)
    );
    let report = std::fs::read_to_string(multi_dir.join("report.html")).expect("report.html");
    assert!(
        report.contains("crashed"),
        "the report names crashed drones"
    );
    assert!(report.contains("1 into obstacles · 2 into drones"));
}

#[test]
fn pass_through_flies_through_the_tree_and_everyone_arrives() {
    let _shared = common::run_shared();
    let tmp = tempfile::tempdir().unwrap();
    let path = write_scenario(
        tmp.path(),
        "pass.toml",
        CRASH,
        "\n[run]\non_contact = \"pass_through\"\n",
    );
    let path = path.to_str().unwrap();
    let multi = run_swarm(&[path], &tmp.path().join("multi"));
    let single = run_swarm(&[path, "--in-process"], &tmp.path().join("single"));
    assert_eq!(digest(&multi), digest(&single));
    assert_eq!(multi["crashed"], 0, "{multi}");
    assert_eq!(multi["arrived"], 4, "{multi}");
    assert_eq!(multi["min_obstacle_clearance_m"], 0.0, "{multi}");
    assert!(multi["collisions_drone_obstacle"].as_u64().unwrap() >= 1);
    assert_nothing_left(&tmp.path().join("multi"));
}
