//! The spine end to end: real world and agent processes over iceoryx2. The lockstep run is
//! bit-identical to the in-process twin on every shipped scenario, two runs at once never
//! meet, and nothing of a run is left behind.
use crate::common;

use common::*;

const TICKS: &str = "120";

#[test]
fn multi_process_digest_equals_in_process_on_every_shipped_scenario() {
    let _shared = common::run_shared();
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
    let _shared = common::run_shared();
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
    let _shared = common::run_shared();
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

/// Runs `swarm ARGS` to the end (bounded) and returns its exit code and stderr.
fn swarm_fails(args: &[&str]) -> (Option<i32>, String) {
    let out = wait_bounded(
        swarm()
            .args(args)
            .stdout(std::process::Stdio::piped())
            .stderr(std::process::Stdio::piped())
            .spawn()
            .unwrap(),
        std::time::Duration::from_secs(60),
        &format!("swarm {args:?}"),
    );
    (
        out.status.code(),
        String::from_utf8_lossy(&out.stderr).to_string(),
    )
}

#[test]
fn a_closed_stdout_is_a_normal_end_not_a_panic() {
    let _shared = common::run_shared();
    let tmp = tempfile::tempdir().unwrap();
    let wall = scenario("wall.toml");
    // `swarm run … --json | true`: the reader is gone before the summary is printed.
    let mut child = swarm()
        .args(["run", wall.to_str().unwrap(), "--in-process", "--json"])
        .args(["--max-ticks", "20", "--no-report", "--no-record", "--out"])
        .arg(tmp.path().join("run"))
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    drop(child.stdout.take());
    let out = wait_bounded(
        child,
        std::time::Duration::from_secs(120),
        "swarm run | true",
    );
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(0), "exit code: {err}");
    assert!(!err.contains("panicked"), "{err}");
}

#[test]
fn an_unwritable_log_is_not_a_panic() {
    let _shared = common::run_shared();
    // A world whose stderr (its log) cannot be written, failing at start: exit 3, no panic.
    let full = std::fs::OpenOptions::new()
        .write(true)
        .open("/dev/full")
        .unwrap();
    let out = wait_bounded(
        swarm()
            .arg("world")
            .stdin(std::process::Stdio::piped())
            .stdout(std::process::Stdio::null())
            .stderr(full)
            .spawn()
            .map(|mut child| {
                // A session token and arguments as the orchestrator would pipe them, so the
                // world gets as far as its (failing) start rather than stopping at the token.
                use std::io::Write;
                let mut stdin = child.stdin.take().unwrap();
                stdin
                    .write_all(b"0123456789abcdef0123456789abcdef\n")
                    .unwrap();
                // Made from the type, so the world fails at its run folder, not at a
                // malformed arguments line.
                let args = swarm_world::node::WorldArgs {
                    run_id: "no-such-run".into(),
                    run_dir: "/nonexistent/run".into(),
                    record_frames: false,
                    connect_timeout_s: 30.0,
                    resume: None,
                    sensor_faults: Vec::new(),
                    realtime_hz: None,
                    paced: false,
                    token: [0, 0],
                    remote_drones: Vec::new(),
                    confined: false,
                };
                writeln!(stdin, "{}", args.to_line()).unwrap();
                child
            })
            .unwrap(),
        std::time::Duration::from_secs(30),
        "swarm world 2>/dev/full",
    );
    assert_eq!(out.status.code(), Some(3));
}

#[test]
fn an_unknown_policy_is_bad_input_naming_the_valid_ones() {
    let _shared = common::run_shared();
    let (code, err) = swarm_fails(&["run", "--policy", "evil", "--in-process"]);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("--policy evil"), "{err}");
    assert!(
        err.contains("orca-alpha") && err.contains("straight"),
        "{err}"
    );
    let tmp = tempfile::tempdir().unwrap();
    let file = tmp.path().join("evil.toml");
    let text = std::fs::read_to_string(scenario("open.toml")).unwrap();
    let text = text.replace("name = \"orca-alpha\"", "name = \"evil\"");
    assert!(text.contains("\"evil\""), "open.toml names its policy");
    std::fs::write(&file, text).unwrap();
    let (code, err) = swarm_fails(&["validate", file.to_str().unwrap()]);
    assert_eq!(code, Some(2), "{err}");
    assert!(
        err.contains("evil.toml") && err.contains("policy.name"),
        "{err}"
    );
    assert!(err.contains("orca-alpha"), "{err}");
}

#[test]
fn a_huge_fixed_compute_is_refused() {
    let _shared = common::run_shared();
    let (code, err) = swarm_fails(&[
        "run",
        "--policy",
        "fixed-compute",
        "--fixed-compute-us",
        "4294967295",
        "--in-process",
    ]);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("--fixed-compute-us 4294967295"), "{err}");
}

#[test]
fn cli_value_errors_name_the_flag_not_the_builtin_file() {
    let _shared = common::run_shared();
    let cases: &[(&[&str], &str)] = &[
        (&["--agents", "0"], "--agents 0"),
        (&["--agents", "100000"], "--agents 100000"),
        (&["--max-ticks", "0"], "--max-ticks 0"),
        (&["--policy", "EVIL!"], "--policy EVIL!"),
        (&["--fault", "kill:3@40"], "kill:3@40"),
    ];
    for (args, want) in cases {
        let mut all = vec!["run", "--in-process"];
        all.extend_from_slice(args);
        let (code, err) = swarm_fails(&all);
        assert_eq!(code, Some(2), "{args:?}: {err}");
        assert!(err.contains(want), "{args:?}: want {want:?} in {err}");
        assert!(!err.contains("default.toml"), "{args:?}: {err}");
        assert!(!err.contains("Kill {"), "{args:?}: Debug text in {err}");
    }
}

#[test]
fn a_bogus_mode_is_refused_by_clap_listing_the_modes() {
    let _shared = common::run_shared();
    let (code, err) = swarm_fails(&["run", "--mode", "bogus", "--in-process"]);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("invalid value 'bogus'"), "{err}");
    assert!(
        err.contains("[possible values: lockstep, realtime]"),
        "{err}"
    );
}
