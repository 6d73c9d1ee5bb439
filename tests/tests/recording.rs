//! Recording and report end to end: a real multi-process run leaves `recording.mcap` and a
//! self-contained `report.html`, and `swarm replay` recomputes the run's metrics and digest
//! from the recording alone and finds them equal to `metrics.json`.
use crate::common;

use std::process::Stdio;
use std::time::Duration;

use common::*;

#[test]
fn every_run_leaves_a_recording_that_replays_to_its_metrics_and_a_report() {
    let _shared = common::run_shared();
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("run");
    let s = scenario("default.toml");
    let child = swarm()
        .args([
            "run",
            s.to_str().unwrap(),
            "--agents",
            "8",
            "--max-ticks",
            "80",
            "--quiet",
            "--out",
        ])
        .arg(&out)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let done = wait_bounded(child, Duration::from_secs(240), "swarm run");
    assert!(
        done.status.success(),
        "{}",
        String::from_utf8_lossy(&done.stderr)
    );
    assert!(out.join("recording.mcap").metadata().unwrap().len() > 0);
    let html = std::fs::read_to_string(out.join("report.html")).unwrap();
    assert!(html.contains("<svg"), "the report has inline plots");
    assert!(
        !html.contains("<script src") && !html.contains("href=\"http"),
        "the report is self-contained"
    );

    let replay = swarm()
        .arg("replay")
        .arg(&out)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let replay = wait_bounded(replay, Duration::from_secs(60), "swarm replay");
    let said = String::from_utf8_lossy(&replay.stdout);
    assert!(
        replay.status.success(),
        "replay mismatch: {said}{}",
        String::from_utf8_lossy(&replay.stderr)
    );
    let metrics = read_json(&out.join("metrics.json"));
    assert!(
        said.contains(metrics["digest"].as_str().unwrap()),
        "replay names the digest it recomputed: {said}"
    );

    // Tampering with metrics.json must be caught (the check can fail).
    let mut tampered = metrics.clone();
    tampered["collisions_drone_drone"] =
        serde_json::json!(metrics["collisions_drone_drone"].as_u64().unwrap() + 1);
    std::fs::write(out.join("metrics.json"), tampered.to_string()).unwrap();
    let again = wait_bounded(
        swarm()
            .arg("replay")
            .arg(&out)
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap(),
        Duration::from_secs(60),
        "swarm replay (tampered)",
    );
    assert_eq!(
        again.status.code(),
        Some(1),
        "a changed metric is a mismatch"
    );
    assert_nothing_left(&out);
}
