//! The spine end to end: real world and agent processes over iceoryx2. The lockstep run is
//! bit-identical to the in-process twin on every shipped scenario, two runs at once never
//! meet, and nothing of a run is left behind.
mod common;

use common::*;

const TICKS: &str = "120";

fn digest(m: &serde_json::Value) -> String {
    m["digest"].as_str().expect("digest").to_string()
}

#[test]
fn multi_process_digest_equals_in_process_on_every_shipped_scenario() {
    let tmp = tempfile::tempdir().unwrap();
    let mut names: Vec<String> = std::fs::read_dir(scenario(""))
        .unwrap()
        .flatten()
        .map(|e| e.file_name().to_string_lossy().to_string())
        .filter(|n| n.ends_with(".toml"))
        .collect();
    names.sort();
    assert!(names.len() >= 3, "shipped scenarios: {names:?}");
    for name in names {
        let path = scenario(&name);
        let path = path.to_str().unwrap();
        let multi = run_swarm(
            &[path, "--max-ticks", TICKS],
            &tmp.path().join(format!("{name}-multi")),
        );
        let single = run_swarm(
            &[path, "--max-ticks", TICKS, "--in-process"],
            &tmp.path().join(format!("{name}-single")),
        );
        assert_eq!(
            multi["ticks"], single["ticks"],
            "{name}: tick counts differ"
        );
        assert!(
            multi["ticks"].as_u64().unwrap() > 0,
            "{name}: no tick flown"
        );
        assert_eq!(
            digest(&multi),
            digest(&single),
            "{name}: multi-process and in-process digests differ"
        );
        assert_eq!(
            multi["lost_agents"], 0,
            "{name}: agents lost in a clean run"
        );
        assert_nothing_left(&tmp.path().join(format!("{name}-multi")));
    }
}

#[test]
fn two_runs_at_once_give_the_digests_they_give_alone() {
    let tmp = tempfile::tempdir().unwrap();
    // The forest is generated from the seed, so two seeds fly two different worlds.
    let s = scenario("default.toml");
    let s = s.to_str().unwrap();
    let alone_a = run_swarm(
        &[
            s,
            "--agents",
            "8",
            "--max-ticks",
            TICKS,
            "--seed",
            "1",
            "--in-process",
        ],
        &tmp.path().join("a0"),
    );
    let alone_b = run_swarm(
        &[
            s,
            "--agents",
            "8",
            "--max-ticks",
            TICKS,
            "--seed",
            "2",
            "--in-process",
        ],
        &tmp.path().join("b0"),
    );
    assert_ne!(
        digest(&alone_a),
        digest(&alone_b),
        "different seeds should fly differently"
    );
    let a = spawn_run(
        &[s, "--agents", "8", "--max-ticks", TICKS, "--seed", "1"],
        &tmp.path().join("a"),
    );
    let b = spawn_run(
        &[s, "--agents", "8", "--max-ticks", TICKS, "--seed", "2"],
        &tmp.path().join("b"),
    );
    for (child, name) in [(a, "a"), (b, "b")] {
        let out = wait_bounded(child, std::time::Duration::from_secs(240), name);
        assert!(
            out.status.success(),
            "run {name}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
    }
    let ma = read_json(&tmp.path().join("a/metrics.json"));
    let mb = read_json(&tmp.path().join("b/metrics.json"));
    assert_eq!(digest(&ma), digest(&alone_a));
    assert_eq!(digest(&mb), digest(&alone_b));
    assert_nothing_left(&tmp.path().join("a"));
    assert_nothing_left(&tmp.path().join("b"));
}

#[test]
fn bad_scenario_is_refused_before_any_process_starts() {
    let tmp = tempfile::tempdir().unwrap();
    let bad = tmp.path().join("bad.toml");
    std::fs::write(&bad, "name = \"bad\"\nr_min_m = -1.0\n").unwrap();
    let out = wait_bounded(
        swarm()
            .args(["run", bad.to_str().unwrap(), "--out"])
            .arg(tmp.path().join("run"))
            .stdout(std::process::Stdio::piped())
            .stderr(std::process::Stdio::piped())
            .spawn()
            .unwrap(),
        std::time::Duration::from_secs(30),
        "swarm run bad.toml",
    );
    assert_eq!(out.status.code(), Some(2), "bad input exits 2");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("bad.toml"), "the error names the file: {err}");
    assert!(
        !tmp.path().join("run/run.json").exists(),
        "no run was started"
    );
}
