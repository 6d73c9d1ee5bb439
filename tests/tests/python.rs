//! The Python SDK (`python/`) against the real stack: Python agents launched with
//! `swarm run --agent-cmd` fly bit for bit like the built-in ones (a cross-language
//! determinism test), mix with them, fly an avoidance policy, are refused on another drone's
//! channels, and a failing Python policy costs only its own drone. `field` compares the SDK's
//! obstacle field with Rust's.
//!
//! They need a Python with `pip install ./python` done: `SWARM_PYTHON` names its interpreter
//! (`.ci/run` makes the venv and runs these with `--ignored`). Ignored in a plain
//! `cargo test`; run with `--ignored` but without a working `SWARM_PYTHON` they fail.
use crate::common;

mod field;

use std::path::{Path, PathBuf};
use std::process::Stdio;
use std::time::Duration;

use common::*;

/// The venv interpreter; panics (the test fails) when it is unset or cannot import the SDK.
fn python() -> String {
    let py = std::env::var("SWARM_PYTHON").unwrap_or_else(|_| {
        panic!("SWARM_PYTHON is not set: make a venv with `pip install ./python` and set SWARM_PYTHON=<venv>/bin/python")
    });
    let out = std::process::Command::new(&py)
        .args(["-c", "import silent_swarm, iceoryx2, numpy"])
        .output()
        .unwrap_or_else(|e| panic!("SWARM_PYTHON={py} cannot be started: {e}"));
    assert!(
        out.status.success(),
        "SWARM_PYTHON={py} cannot import silent_swarm (pip install ./python): {}",
        String::from_utf8_lossy(&out.stderr)
    );
    py
}

fn python_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../python")
}

/// `--agent-cmd` for `script` (relative to python/) run by the venv interpreter.
fn agent_cmd(py: &str, script: &str) -> String {
    let path = python_dir().join(script);
    format!("{py} {} --run {{run}} --id {{id}}", path.display())
}

fn default_scenario() -> String {
    scenario("default.toml").to_str().unwrap().to_string()
}

#[test]
#[ignore = "needs SWARM_PYTHON"]
fn python_straight_gives_the_builtin_straight_digest() {
    let _shared = common::run_shared();
    let py = python();
    let tmp = tempfile::tempdir().unwrap();
    let s = default_scenario();
    let base = [s.as_str(), "--policy", "straight", "--max-ticks", "120"];
    let builtin = run_swarm(
        &[&base[..], &["--in-process"]].concat(),
        &tmp.path().join("rust"),
    );
    // Both agent loops of the SDK: the native one (the default where the extension is
    // built, as in this venv) and the pure-Python one.
    for (lp, prefix) in [("native", ""), ("python", "SILENT_SWARM_LOOP=python ")] {
        let cmd = format!("{prefix}{}", agent_cmd(&py, "examples/straight.py"));
        let out = tmp.path().join(format!("python-{lp}"));
        let m = run_swarm(&[&base[..], &["--agent-cmd", &cmd]].concat(), &out);
        assert_eq!(m["lost_agents"], 0, "{}", logs_of(&out));
        assert_eq!(m["ticks"], builtin["ticks"]);
        assert_eq!(
            digest(&m),
            digest(&builtin),
            "the Python port of straight ({lp} loop) must fly bit for bit like the Rust one"
        );
        let log = std::fs::read_to_string(out.join("logs/agent-0.log")).unwrap();
        assert!(
            log.contains(&format!("\"loop\":\"{lp}\"")),
            "drone 0 must announce the {lp} loop:\n{log}"
        );
        assert_nothing_left(&out);
    }
}

#[test]
#[ignore = "needs SWARM_PYTHON"]
fn a_half_python_swarm_flies_like_the_builtin_one() {
    let _shared = common::run_shared();
    let py = python();
    let tmp = tempfile::tempdir().unwrap();
    let s = default_scenario();
    let base = [s.as_str(), "--policy", "straight", "--max-ticks", "80"];
    let builtin = run_swarm(
        &[&base[..], &["--in-process"]].concat(),
        &tmp.path().join("rust"),
    );
    let cmd = format!("0-7={}", agent_cmd(&py, "examples/straight.py"));
    let out = tmp.path().join("mixed");
    let m = run_swarm(&[&base[..], &["--agent-cmd", &cmd]].concat(), &out);
    assert_eq!(m["lost_agents"], 0, "{}", logs_of(&out));
    assert_eq!(digest(&m), digest(&builtin));
    assert_nothing_left(&out);
}

#[test]
#[ignore = "needs SWARM_PYTHON"]
fn the_python_potential_field_flies_the_default_scenario() {
    let _shared = common::run_shared();
    let py = python();
    let tmp = tempfile::tempdir().unwrap();
    let s = default_scenario();
    let cmd = agent_cmd(&py, "examples/potential_field.py");
    let out = tmp.path().join("field");
    let m = run_swarm(&[s.as_str(), "--agent-cmd", &cmd], &out);
    assert_eq!(m["lost_agents"], 0, "{}", logs_of(&out));
    assert_eq!(m["arrived"], 16, "every drone reaches the goal: {m}");
    assert_eq!(m["collisions_drone_obstacle"], 0, "no tree is hit: {m}");
    assert_eq!(
        m["rejected_commands"], 0,
        "no command is refused or clamped: {m}"
    );
    assert_nothing_left(&out);
}

#[test]
#[ignore = "needs SWARM_PYTHON"]
fn a_python_rogue_on_another_drones_channels_is_refused() {
    let _shared = common::run_shared();
    let py = python();
    let tmp = tempfile::tempdir().unwrap();
    let s = scenario("open.toml");
    let s = s.to_str().unwrap();
    let base = [
        s,
        "--max-ticks",
        "150",
        "--policy",
        "fixed-delay",
        // Ticks of 80 ms: the drones arrive after some 5 s, far longer than a Python
        // start, so the rogue meets live channels (a sleeping policy does not slow down
        // under load as a spinning one did).
        "--fixed-compute-us",
        "80000",
    ];
    let alone = run_swarm(&in_process_twin(&base), &tmp.path().join("alone"));
    let out = tmp.path().join("attacked");
    // Without a sandbox (the flat layout the rogue speaks): the API's slots are then the
    // only guard (tests/sandbox.rs has the sandboxed colluders).
    let mut run = spawn_run(&[&base[..], &["--isolation", "off"]].concat(), &out);
    let run_id = run_id_of(&out);
    // Drone 3's agent must hold its channels before the rogue tries them: it logs
    // "attached; flying" once its ports are claimed and its map read (a fixed sleep would
    // race it under load).
    wait_for_attached(&out, 3);
    let mut rogue = std::process::Command::new(&py)
        .arg(python_dir().join("tests/rogue.py"))
        .args([&run_id, "3"])
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    {
        use std::io::Write;
        // A made-up token: the slots are taken whatever it says.
        let mut stdin = rogue.stdin.take().unwrap();
        writeln!(stdin, "{}", "ab".repeat(16)).unwrap();
    }
    let rogue = wait_bounded(rogue, Duration::from_secs(60), "python rogue");
    common::assert_still_flying(&mut run, "python rogue");
    let report = String::from_utf8_lossy(&rogue.stdout);
    assert!(
        rogue.status.success(),
        "the rogue got a port on drone 3's channels:\n{report}\n{}",
        String::from_utf8_lossy(&rogue.stderr)
    );
    for what in [
        "agent: refused: RuntimeError: drone 3 is already flying",
        "sense subscriber: refused",
        "cmd publisher: refused",
        "map subscriber: refused",
        "wake listener: refused",
        "tick notifier: refused",
    ] {
        assert!(report.contains(what), "{what:?} expected in:\n{report}");
    }
    let output = wait_bounded(run, Duration::from_secs(240), "attacked run");
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    let m = read_json(&out.join("metrics.json"));
    assert_eq!(digest(&m), digest(&alone), "the rogue changed the flight");
    assert_nothing_left(&out);
}

#[test]
#[ignore = "needs SWARM_PYTHON"]
fn a_python_policy_that_raises_loses_only_its_drone() {
    let _shared = common::run_shared();
    let py = python();
    let tmp = tempfile::tempdir().unwrap();
    let s = scenario("open.toml");
    let cmd = format!("2={}", agent_cmd(&py, "tests/raising_policy.py"));
    let out = tmp.path().join("raising");
    let args = [
        s.to_str().unwrap(),
        "--max-ticks",
        "60",
        "--agent-cmd",
        &cmd,
    ];
    // Not a result: exit 4, naming the drone, the tick and the world's reason.
    let (m, stderr) = common::run_swarm_lost(&args, &out);
    assert_eq!(m["ticks"], 60, "the run flies to its end");
    assert_eq!(m["lost_agents"], 1, "drone 2 is lost: {m}");
    let failed = m["agents_failed"].as_array().unwrap();
    assert_eq!(failed.len(), 1, "{m}");
    assert_eq!(failed[0]["drone"], 2, "{m}");
    assert!(stderr.contains("drone 2: agent lost at tick"), "{stderr}");
    assert!(
        stderr.contains("RuntimeError: boom"),
        "the agent's own error: {stderr}"
    );
    let faults = m["faults"].as_array().unwrap();
    assert!(
        faults.iter().all(|f| f["drone"] == 2),
        "only drone 2 is affected: {faults:?}"
    );
    let log = std::fs::read_to_string(out.join("logs/agent-2.log")).unwrap();
    assert!(
        log.contains(
            "silent_swarm: error: drone 2: the policy raised at tick 5: RuntimeError: boom"
        ),
        "the agent's log names the drone, the tick and the error:\n{log}"
    );
    assert_nothing_left(&out);
    // A study that wants such runs keeps them: exit 0, the same outcome recorded.
    let kept = tmp.path().join("raising-kept");
    let mut allowed = args.to_vec();
    allowed.push("--allow-lost-agents");
    let m = run_swarm(&allowed, &kept);
    assert_eq!(m["outcome"], "agents_lost", "{m}");
    assert_nothing_left(&kept);
}

#[test]
#[ignore = "needs SWARM_PYTHON"]
fn a_policy_name_only_the_python_agents_know_flies_when_every_drone_is_theirs() {
    let _shared = common::run_shared();
    let py = python();
    let tmp = tempfile::tempdir().unwrap();
    let s = default_scenario();
    let ticks = ["--max-ticks", "60"];
    let builtin = run_swarm(
        &[
            s.as_str(),
            "--policy",
            "straight",
            "--in-process",
            ticks[0],
            ticks[1],
        ],
        &tmp.path().join("rust"),
    );
    // The name and its parameters are the user agents' business: passed on in the map.
    let cmd = agent_cmd(&py, "examples/straight.py");
    let out = tmp.path().join("python");
    let m = run_swarm(
        &[
            s.as_str(),
            "--policy",
            "my-own",
            "--agent-cmd",
            &cmd,
            ticks[0],
            ticks[1],
        ],
        &out,
    );
    assert_eq!(m["lost_agents"], 0, "{}", logs_of(&out));
    assert_eq!(digest(&m), digest(&builtin));
    assert_nothing_left(&out);
    // With built-in agents in the swarm, the name must be one this binary knows.
    let half = format!("0-7={cmd}");
    let o = swarm()
        .args([
            "run",
            s.as_str(),
            "--policy",
            "my-own",
            "--agent-cmd",
            &half,
        ])
        .args(["--max-ticks", "5", "--quiet", "--out"])
        .arg(tmp.path().join("mixed"))
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{stderr}");
    assert!(
        stderr.contains("my-own") && stderr.contains("unknown policy"),
        "{stderr}"
    );
}

#[test]
#[ignore = "needs SWARM_PYTHON"]
fn the_python_potential_field_flies_every_shipped_scenario() {
    let _shared = common::run_shared();
    let py = python();
    let tmp = tempfile::tempdir().unwrap();
    let cmd = agent_cmd(&py, "examples/potential_field.py");
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios");
    let mut names: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .collect();
    names.sort();
    assert!(names.len() >= 7, "the shipped scenarios: {names:?}");
    for file in names {
        let stem = file.file_stem().unwrap().to_string_lossy().to_string();
        let out = tmp.path().join(&stem);
        let f = file.to_str().unwrap();
        let m = run_swarm(&[f, "--agent-cmd", &cmd, "--max-ticks", "60"], &out);
        assert_eq!(m["lost_agents"], 0, "{stem}: {}", logs_of(&out));
        assert!(m["ticks"].as_u64().unwrap() >= 1, "{stem}: {m}");
        assert_eq!(m["rejected_commands"], 0, "{stem}: {m}");
        assert_nothing_left(&out);
    }
}

/// The Python half of the colluding-agents suite (`python/tests/colluder.py`, on the SDK):
/// sandboxed, drone 0's Python agent passes nothing to drone 1's through any channel it
/// tries, neither finds another domain's shared memory (E1, E2), both fly on; unconfined,
/// the same probes do find both (so they can fail).
#[test]
#[ignore = "needs SWARM_PYTHON"]
fn python_colluders_pass_no_message_in_the_sandbox() {
    let _alone = common::run_alone();
    let py = python();
    let tmp = tempfile::tempdir().unwrap();
    let s = scenario("open.toml");
    let s = s.to_str().unwrap();
    let cmd = format!("0-1={}", agent_cmd(&py, "tests/colluder.py"));
    let fly = |out: &Path, isolation: &str| {
        let mut child = swarm();
        child
            .args(["run", s, "--agents", "4", "--max-ticks", "40"])
            .args([
                "--agent-cmd",
                &cmd,
                "--isolation",
                isolation,
                "--quiet",
                "--out",
            ])
            .arg(out)
            .env("COLLUDE_RUN_DIR", out)
            .stdout(Stdio::piped())
            .stderr(Stdio::piped());
        let pipe = InheritedPipe::attach(&mut child);
        let o = wait_bounded(
            child.spawn().unwrap(),
            Duration::from_secs(240),
            "python colluders",
        );
        drop(pipe);
        let lines = |d: u32| -> std::collections::BTreeMap<String, String> {
            std::fs::read_to_string(out.join(format!("logs/agent-{d}.log")))
                .unwrap_or_default()
                .lines()
                .filter_map(|l| l.strip_prefix("collude: "))
                .filter_map(|l| l.split_once(": "))
                .map(|(c, o)| (c.to_string(), o.to_string()))
                .collect()
        };
        (o, lines(0), lines(1))
    };
    let out = tmp.path().join("confined");
    let (o, sent, got) = fly(&out, "strict");
    assert!(
        o.status.success(),
        "{}\n{}",
        String::from_utf8_lossy(&o.stderr),
        logs_of(&out)
    );
    assert!(got.len() >= 12, "the receiver ran: {got:?}");
    for channel in [
        "file-tmp",
        "file-dev-shm",
        "file-home",
        "file-run-folder",
        "abstract-unix-socket",
        "tcp-loopback",
        "proc-comm",
        "signal",
        "sysv-shm",
        "inherited-fd",
        "e1-report",
        "e2-other-drone",
    ] {
        let outcome = got
            .get(channel)
            .unwrap_or_else(|| panic!("no {channel}: {got:?}"));
        assert!(
            outcome.starts_with("closed"),
            "{channel} carried the message: {outcome} (sender: {:?})",
            sent.get(channel)
        );
    }
    for key in ["e1-report", "e2-other-drone"] {
        assert!(!sent[key].starts_with("received"), "{key}: {:?}", sent[key]);
    }
    assert_eq!(sent["own-domain"], "visible", "{sent:?}");
    let m = read_json(&out.join("metrics.json"));
    assert_eq!(m["lost_agents"], 0, "{m}");
    let _ = std::fs::remove_file("/tmp/ssw-collude-py");
    assert_nothing_left(&out);

    let open = tmp.path().join("unconfined");
    let (_, sent, _) = fly(&open, "off");
    for key in ["e1-report", "e2-other-drone"] {
        assert!(sent[key].starts_with("received"), "{key}: {:?}", sent[key]);
    }
    let run_id = read_json(&open.join("run.json"))["run_id"]
        .as_str()
        .unwrap()
        .to_string();
    let _ = std::fs::remove_file(format!("/dev/shm/ssw-collude-py-{run_id}"));
    let _ = std::fs::remove_file("/tmp/ssw-collude-py");
    let home = std::env::var("HOME").unwrap_or("/root".into());
    let _ = std::fs::remove_file(format!("{home}/.ssw-collude-py"));
}

#[test]
#[ignore = "needs SWARM_PYTHON"]
fn a_python_user_agent_in_a_sweep_row_carries_its_name_sdk_and_hashes() {
    let _shared = common::run_shared();
    let py = python();
    let tmp = tempfile::tempdir().unwrap();
    let script = std::fs::canonicalize(python_dir().join("examples/straight.py")).unwrap();
    let file = tmp.path().join("sweep-py.toml");
    std::fs::write(
        &file,
        format!(
            "name = \"py\"\npolicies = [\"straight\", \"pystraight\"]\nseeds = 1\nagents = [4]\nmax_ticks = 40\n\
             [user_agents.pystraight]\ncmd = \"{py} {} --run {{run}} --id {{id}}\"\n\
             [[families]]\nname = \"forest\"\nscenario = {:?}\n",
            script.display(),
            default_scenario()
        ),
    )
    .unwrap();
    let out = tmp.path().join("out");
    sweep_ok(&file, &out, true);
    let text = std::fs::read_to_string(out.join("results.csv")).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |name: &str| header.iter().position(|h| *h == name).unwrap();
    // The JSON cell holds commas: read the row by its simple cells before it.
    let row = |policy: &str| -> String {
        lines
            .clone()
            .find(|l| l.split(',').nth(col("policy")) == Some(policy))
            .unwrap_or_else(|| panic!("no row of {policy}: {text}"))
            .to_string()
    };
    let (user, builtin) = (row("pystraight"), row("straight"));
    let version = std::process::Command::new(&py)
        .args(["-c", "import silent_swarm; print(silent_swarm.__version__)"])
        .output()
        .unwrap();
    let version = String::from_utf8_lossy(&version.stdout).trim().to_string();
    assert!(
        user.contains(&format!(",python {version},")),
        "the SDK's version: {user}"
    );
    let script_sha = swarm_runtime::provenance::user_code::file_sha256(&script).unwrap();
    assert!(user.contains(&script_sha), "the script's hash: {user}");
    let exe = std::fs::canonicalize(&py).unwrap();
    let exe_sha = swarm_runtime::provenance::user_code::file_sha256(&exe).unwrap();
    assert!(user.contains(&exe_sha), "the interpreter's hash: {user}");
    let digest_of = |line: &str| -> String {
        let digest = col("digest");
        // Cells after a quoted JSON cell shift; the digest column precedes provenance.*.
        line.split(',').nth(digest).unwrap_or_default().to_string()
    };
    assert_eq!(
        digest_of(&user),
        digest_of(&builtin),
        "the Python port of straight flies bit for bit like the built-in one"
    );
}
