//! User agent processes (`swarm run --agent-cmd [RANGE=]CMD`, the scenario's `[[agents]]`):
//! wrapped built-in agents fly the same digest, wrappers that fork or keep the agent as a
//! child are supervised as a process group (faults, teardown), bad agents are lost, counted
//! and named with their command and log, and bad ranges are refused before any process.
use crate::common;

use std::path::{Path, PathBuf};
use std::process::Stdio;
use std::time::{Duration, Instant};

use common::*;
use serde_json::Value;

/// The built-in agent through a wrapper that `exec`s it.
const EXEC_AGENT: &str = "exec {swarm} agent --run {run} --id {id}";

/// The fault tests' scenario (4 drones, loss timeout 0.5 s) with `extra`, as `dir/agents.toml`.
fn scenario_with(dir: &Path, extra: &str) -> PathBuf {
    write_scenario(dir, "agents.toml", FAULTS_SCENARIO, extra)
}

/// `swarm run ARGS --out OUT --quiet --no-report`, bounded: (exit code, stderr).
fn run_raw(args: &[&str], out: &Path) -> (Option<i32>, String) {
    let child = swarm()
        .arg("run")
        .args(args)
        .args(["--quiet", "--no-report", "--out"])
        .arg(out)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn swarm run");
    let o = wait_bounded(child, Duration::from_secs(240), "swarm run");
    (
        o.status.code(),
        String::from_utf8_lossy(&o.stderr).to_string(),
    )
}

/// A successful run's metrics and stderr.
fn run_ok(args: &[&str], out: &Path) -> (Value, String) {
    let (code, stderr) = run_raw(args, out);
    assert_eq!(
        code,
        Some(0),
        "swarm run {args:?}: {stderr}\n{}",
        logs_of(out)
    );
    (read_json(&out.join("metrics.json")), stderr)
}

/// Every pid listed (one per line) in `file` is gone (bounded wait).
fn assert_pids_gone(file: &Path) {
    let text = std::fs::read_to_string(file).unwrap_or_default();
    let pids: Vec<u64> = text.lines().filter_map(|l| l.trim().parse().ok()).collect();
    assert!(!pids.is_empty(), "{} lists no pid", file.display());
    let deadline = Instant::now() + Duration::from_secs(10);
    loop {
        let living: Vec<u64> = pids.iter().copied().filter(|&p| alive(p)).collect();
        if living.is_empty() {
            return;
        }
        assert!(
            Instant::now() < deadline,
            "a wrapper's child outlived the run: {living:?}"
        );
        std::thread::sleep(Duration::from_millis(50));
    }
}

#[test]
fn wrapped_built_in_agents_fly_the_same_digest_from_the_cli_and_the_scenario() {
    let _shared = common::run_shared();
    let tmp = tempfile::tempdir().unwrap();
    let sc = scenario_with(tmp.path(), "");
    let sc = sc.to_str().unwrap();
    let (clean, _) = run_ok(&[sc, "--in-process"], &tmp.path().join("clean"));
    // Every drone wrapped.
    let out = tmp.path().join("all");
    let (all, stderr) = run_ok(&[sc, "--agent-cmd", EXEC_AGENT], &out);
    assert_eq!(digest(&all), digest(&clean), "wrapping changes nothing");
    assert!(!stderr.contains("warning"), "no agent problem: {stderr}");
    assert_all_gone(&out);
    // Half from the scenario's [[agents]], one of them overridden by the CLI: mixed swarm.
    let extra =
        format!("\n[[agents]]\ndrones = \"2-3\"\ncmd = \"echo from-scenario; {EXEC_AGENT}\"\n");
    let sc = scenario_with(tmp.path(), &extra);
    let out = tmp.path().join("mixed");
    let cli = format!("3=echo from-cli; {EXEC_AGENT}");
    let (mixed, _) = run_ok(&[sc.to_str().unwrap(), "--agent-cmd", &cli], &out);
    assert_eq!(
        digest(&mixed),
        digest(&clean),
        "a mixed swarm flies the same"
    );
    let log = |d: u32| std::fs::read_to_string(out.join(format!("logs/agent-{d}.log"))).unwrap();
    assert!(!log(0).contains("from-"), "drone 0 is built in");
    assert!(log(2).contains("from-scenario"), "drone 2 from [[agents]]");
    assert!(log(3).contains("from-cli") && !log(3).contains("from-scenario"));
    assert_all_gone(&out);
}

#[test]
fn a_wrapper_that_forks_or_keeps_the_agent_as_its_child_flies_and_leaves_nothing() {
    let _shared = common::run_shared();
    let tmp = tempfile::tempdir().unwrap();
    let sc = scenario_with(tmp.path(), "");
    let sc = sc.to_str().unwrap();
    let (clean, _) = run_ok(&[sc, "--in-process"], &tmp.path().join("clean"));
    let pids = tmp.path().join("children.pids");
    let pids_text = pids.to_str().unwrap();
    // Drone 0: forks a sleeper, then execs the agent. Drone 1: the agent is the shell's
    // child (no exec: `; true` follows), so the attaching process is only a descendant of
    // the pid the orchestrator spawned. Drone 2: a grandchild, through a nested shell.
    let forks = format!("0=sleep 1000 & echo $! >> {pids_text}; {EXEC_AGENT}");
    let child = "1={swarm} agent --run {run} --id {id}; true".to_string();
    let nested = "2=sh -c \"{swarm} agent --run $SWARM_RUN --id $SWARM_DRONE\"; true".to_string();
    // Sandboxed (the attaching process names its pid-namespace pid, which the world
    // translates) and unsandboxed, where the sleeper's host pid reaches the test's file
    // (the sandbox hides that file; its pid namespace takes the sleeper down by itself).
    for isolation in ["best", "off"] {
        let out = tmp.path().join(format!("run-{isolation}"));
        let (m, stderr) = run_ok(
            &[
                sc,
                "--isolation",
                isolation,
                "--agent-cmd",
                &forks,
                "--agent-cmd",
                &child,
                "--agent-cmd",
                &nested,
            ],
            &out,
        );
        assert_eq!(digest(&m), digest(&clean), "{isolation}: {stderr}");
        assert_eq!(m["lost_agents"], 0, "{isolation}");
        assert_eq!(
            m["intruders"], 0,
            "{isolation}: a descendant is no intruder"
        );
        assert_all_gone(&out);
    }
    assert_pids_gone(&pids);
}

#[test]
fn kill_stall_and_restart_faults_hit_an_external_agent_and_its_children() {
    let _shared = common::run_shared();
    let tmp = tempfile::tempdir().unwrap();
    let sc = scenario_with(tmp.path(), "");
    let pids = tmp.path().join("children.pids");
    // Drones 2 and 3 run as children of a shell that also forked a sleeper: the stall must
    // stop the agent (not just the shell), the kill must kill it, the restart must use the
    // same command again.
    let cmd = format!(
        "2-3=sleep 1000 & echo $! >> {}; {{swarm}} agent --run {{run}} --id {{id}}; true",
        pids.display()
    );
    let out = tmp.path().join("run");
    // Unsandboxed: the sleepers' host pids must reach the test's file (sandbox.rs covers
    // the pid namespace, which kills an agent's every process with it).
    let (m, _) = run_ok(
        &[
            sc.to_str().unwrap(),
            "--isolation",
            "off",
            "--agent-cmd",
            &cmd,
            "--fault",
            "kill:3@10",
            "--fault",
            "restart:3@40",
            "--fault",
            "stall:2@15+20",
        ],
        &out,
    );
    let at = |kind: &str, drone: u64| -> Vec<u64> {
        m["faults"]
            .as_array()
            .unwrap()
            .iter()
            .filter(|f| f["kind"] == kind && f["drone"].as_u64() == Some(drone))
            .map(|f| f["tick"].as_u64().unwrap())
            .collect()
    };
    assert_eq!(at("kill", 3), vec![11], "{:?}", m["faults"]);
    assert_eq!(
        at("agent_lost", 3),
        vec![11],
        "the killed group stops answering"
    );
    assert_eq!(at("restart", 3), vec![41]);
    assert_eq!(
        at("agent_restored", 3).len(),
        1,
        "the restarted command re-attached"
    );
    assert_eq!(at("stall", 2), vec![16]);
    assert_eq!(
        at("agent_lost", 2),
        vec![16],
        "the stopped group stops answering"
    );
    assert_eq!(at("continue", 2), vec![36]);
    assert_eq!(at("agent_restored", 2).len(), 1);
    let restart_log = std::fs::read_to_string(out.join("logs/agent-3-restart1.log")).unwrap();
    assert!(!restart_log.is_empty(), "the restarted agent logs");
    let sleepers = std::fs::read_to_string(&pids).unwrap();
    assert_eq!(
        sleepers.lines().count(),
        3,
        "drones 2, 3 and 3's restart forked"
    );
    assert_all_gone(&out);
    assert_pids_gone(&pids);
}

#[test]
fn bad_external_agents_are_lost_counted_and_named_with_command_and_log() {
    let _shared = common::run_shared();
    let tmp = tempfile::tempdir().unwrap();
    let sc = scenario_with(tmp.path(), "");
    let sc = sc.to_str().unwrap();
    let bad = env!("CARGO_BIN_EXE_bad-agent");
    for (mode, says, lost) in [
        (
            "crash",
            "exited with status 3 before it answered its first frame",
            true,
        ),
        (
            "exit0",
            "exited with status 0 before it answered its first frame",
            true,
        ),
        (
            "hang",
            "stopped answering before it answered its first frame",
            true,
        ),
        ("late:900", "stopped answering", true),
        ("nan", "command(s) rejected", false),
        ("other-drone", "command(s) rejected", false),
    ] {
        let cmd = if mode == "exit0" {
            "1=echo about to exit; exit 0".to_string()
        } else {
            format!("1=SWARM_FIXTURE={mode} exec '{bad}' agent --run {{run}} --id {{id}}")
        };
        let out = tmp.path().join(mode.replace(':', "-"));
        let args = [sc, "--agent-cmd", &cmd, "--max-ticks", "40"];
        let (m, stderr) = if lost {
            // Lost without an injected fault: not a result (exit 4).
            let (m, stderr) = common::run_swarm_lost(&args, &out);
            assert!(
                stderr.contains("drone 1: agent lost at tick"),
                "{mode}: {stderr}"
            );
            assert_eq!(m["agents_failed"][0]["drone"], 1, "{mode}: {m}");
            (m, stderr)
        } else {
            let (m, stderr) = run_ok(&args, &out);
            assert_eq!(
                m["outcome"], "completed",
                "{mode}: rejected commands lose no agent"
            );
            (m, stderr)
        };
        assert_eq!(m["ticks"], 40, "{mode}: the run flies to its end");
        assert_eq!(m["lost_agents"], u64::from(lost), "{mode}: {stderr}");
        if !lost {
            assert!(m["rejected_by_drone"]["1"].as_u64() > Some(0), "{mode}");
        }
        let shown = cmd.trim_start_matches("1=");
        let want = format!("swarm: warning: drone 1's agent `sh -c {shown}` ");
        assert!(stderr.contains(&want), "{mode}: {stderr}");
        assert!(stderr.contains(says), "{mode}: {stderr}");
        let log_line = if mode == "exit0" {
            "about to exit".to_string()
        } else {
            format!("bad-agent: drone 1, mode {mode}")
        };
        assert!(
            stderr.contains("last lines of logs/agent-1.log:") && stderr.contains(&log_line),
            "{mode}: {stderr}"
        );
        assert_eq!(
            stderr.matches("swarm: warning: drone").count(),
            1,
            "{stderr}"
        );
        let sup = read_json(&out.join("supervision.json"));
        assert_eq!(sup["agent_problems"].as_array().unwrap().len(), 1);
        assert_all_gone(&out);
    }
    // When every agent exits before the run starts, the run fails (exit 3) with the command.
    let out = tmp.path().join("all-exit");
    let (code, stderr) = run_raw(&[sc, "--agent-cmd", "echo cannot fly; exit 7"], &out);
    assert_eq!(code, Some(3), "{stderr}");
    assert!(
        stderr.contains("`sh -c echo cannot fly; exit 7`")
            && stderr.contains("exit status: 7")
            && stderr.contains("cannot fly"),
        "{stderr}"
    );
    assert_nothing_left(&out);
}

#[test]
fn bad_agent_commands_are_refused_with_exit_2_before_any_process() {
    let _shared = common::run_shared();
    let tmp = tempfile::tempdir().unwrap();
    let sc = scenario_with(tmp.path(), "");
    let sc = sc.to_str().unwrap();
    let cases: &[(&[&str], &str)] = &[
        (
            &["--agent-cmd", "4=true"],
            "drone 4 does not exist (the run has 4 drones: 0-3)",
        ),
        (&["--agent-cmd", "3-1=true"], "bad drone range \"3-1\""),
        (&["--agent-cmd", "2="], "empty command"),
        (
            &["--agent-cmd", "0-2=./a", "--agent-cmd", "2-3=./b"],
            "--agent-cmd \"0-2=./a\" and --agent-cmd \"2-3=./b\" both name drone 2",
        ),
        (
            &["--agent-cmd", "true", "--in-process"],
            "drop --in-process",
        ),
    ];
    for (i, (args, says)) in cases.iter().enumerate() {
        let out = tmp.path().join(format!("r{i}"));
        let (code, stderr) = run_raw(&[&[sc][..], args].concat(), &out);
        assert_eq!(code, Some(2), "{args:?}: {stderr}");
        assert!(stderr.contains(says), "{args:?}: {stderr}");
        assert!(!out.join("run.json").exists(), "{args:?}: no run started");
    }
    let bad = scenario_with(tmp.path(), "\n[[agents]]\ndrones = \"9\"\ncmd = \"true\"\n");
    let out = tmp.path().join("file");
    let (code, stderr) = run_raw(&[bad.to_str().unwrap()], &out);
    assert_eq!(code, Some(2), "{stderr}");
    assert!(
        stderr.contains("agents.toml:") && stderr.contains("[[agents]]: drone 9 does not exist"),
        "{stderr}"
    );
    assert!(!out.join("run.json").exists());
}

/// The `digest` column of a sweep's results.csv, by case key.
fn sweep_digests(out: &Path) -> std::collections::BTreeMap<String, String> {
    let csv = std::fs::read_to_string(out.join("results.csv")).expect("results.csv");
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().expect("header").split(',').collect();
    let col = header
        .iter()
        .position(|h| *h == "digest")
        .expect("digest column");
    lines
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            (f[0].to_string(), f[col].to_string())
        })
        .collect()
}

#[test]
fn a_sweep_flies_the_scenarios_user_agents_and_gets_the_built_in_results() {
    let _shared = common::run_shared();
    let tmp = tempfile::tempdir().unwrap();
    let marked =
        format!("\n[[agents]]\ndrones = \"0-1\"\ncmd = \"echo from-sweep-agent; {EXEC_AGENT}\"\n");
    let with_agents = write_scenario(tmp.path(), "with.toml", FAULTS_SCENARIO, &marked);
    let built_in = write_scenario(tmp.path(), "plain.toml", FAULTS_SCENARIO, "");
    let sweep_file = |name: &str, scenario: &Path| {
        let p = tmp.path().join(name);
        std::fs::write(
            &p,
            format!(
                "name = \"agents\"\npolicies = [\"orca-alpha\", \"straight\"]\nseeds = 2\nmax_ticks = 60\n\
                 [[families]]\nname = \"open\"\nscenario = {:?}\n",
                scenario.display().to_string()
            ),
        )
        .unwrap();
        p
    };
    let user = sweep_file("sweep-user.toml", &with_agents);
    // Without --processes the user agents cannot fly: refused with the fix.
    let (code, err) = {
        let child = swarm()
            .arg("sweep")
            .arg(&user)
            .arg("--out")
            .arg(tmp.path().join("refused"))
            .arg("--quiet")
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .expect("spawn swarm sweep");
        let o = wait_bounded(child, Duration::from_secs(60), "swarm sweep");
        (
            o.status.code(),
            String::from_utf8_lossy(&o.stderr).to_string(),
        )
    };
    assert_eq!(code, Some(2), "refused as bad input: {err}");
    assert!(err.contains("--processes"), "names the fix: {err}");

    let user_out = tmp.path().join("user-out");
    sweep_ok(&user, &user_out, true);
    let plain_out = tmp.path().join("plain-out");
    sweep_ok(
        &sweep_file("sweep-plain.toml", &built_in),
        &plain_out,
        false,
    );
    let (user_digests, plain_digests) = (sweep_digests(&user_out), sweep_digests(&plain_out));
    assert_eq!(
        user_digests.len(),
        4,
        "2 policies × 2 seeds: {user_digests:?}"
    );
    assert_eq!(
        user_digests, plain_digests,
        "every case flown by the user agents has the in-process digest"
    );
    // The user command really flew drones 0-1 of every case, and only those.
    let runs: Vec<PathBuf> = std::fs::read_dir(user_out.join("runs"))
        .expect("runs/")
        .map(|e| e.unwrap().path())
        .collect();
    assert_eq!(runs.len(), 4, "one run folder per case: {runs:?}");
    for run in &runs {
        let log = |d: u32| {
            std::fs::read_to_string(run.join(format!("logs/agent-{d}.log"))).unwrap_or_default()
        };
        assert!(
            log(0).contains("from-sweep-agent"),
            "{}: drone 0",
            run.display()
        );
        assert!(
            log(1).contains("from-sweep-agent"),
            "{}: drone 1",
            run.display()
        );
        assert!(
            !log(2).contains("from-sweep-agent"),
            "{}: drone 2",
            run.display()
        );
    }
}

/// `swarm sweep FILE --out OUT --quiet --processes ARGS`, bounded: exit code, stderr.
fn sweep_raw(file: &Path, out: &Path, args: &[&str]) -> (Option<i32>, String) {
    let child = swarm()
        .arg("sweep")
        .arg(file)
        .arg("--out")
        .arg(out)
        .args(["--quiet", "--processes"])
        .args(args)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn swarm sweep");
    let o = wait_bounded(child, Duration::from_secs(300), "swarm sweep");
    (
        o.status.code(),
        String::from_utf8_lossy(&o.stderr).to_string(),
    )
}

#[test]
fn a_sweep_case_whose_agent_crashes_fails_the_sweep_unless_lost_agents_are_allowed() {
    let _shared = common::run_shared();
    let tmp = tempfile::tempdir().unwrap();
    let bad = env!("CARGO_BIN_EXE_bad-agent");
    let crashing = format!(
        "\n[[agents]]\ndrones = \"1\"\ncmd = \"SWARM_FIXTURE=crash exec '{bad}' agent --run {{run}} --id {{id}}\"\n"
    );
    let sc = write_scenario(tmp.path(), "crash.toml", FAULTS_SCENARIO, &crashing);
    let file = tmp.path().join("sweep-crash.toml");
    std::fs::write(
        &file,
        format!(
            "name = \"crash\"\npolicies = [\"orca-alpha\"]\nseeds = 1\nmax_ticks = 30\n\
             [[families]]\nname = \"open\"\nscenario = {:?}\n",
            sc.display().to_string()
        ),
    )
    .unwrap();
    let out = tmp.path().join("failed");
    let (code, err) = sweep_raw(&file, &out, &[]);
    assert_eq!(code, Some(3), "a sweep with a failed case fails: {err}");
    assert!(
        err.contains("outcome agents_lost") && err.contains("drone 1: agent lost at tick"),
        "names the case's lost drone: {err}"
    );
    assert!(err.contains("1 of 1 cases failed"), "{err}");
    assert!(
        sweep_digests(&out).is_empty(),
        "no result row for a failed case"
    );
    let kept = tmp.path().join("kept");
    let (code, err) = sweep_raw(&file, &kept, &["--allow-lost-agents"]);
    assert_eq!(code, Some(0), "{err}");
    assert_eq!(sweep_digests(&kept).len(), 1, "the case is a row");
}
