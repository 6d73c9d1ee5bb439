//! User agents are named policies with provenance: a named `--agent-cmd` shows its name in
//! the summary, `run.json`, `metrics.json` and the report, a mixed swarm names each part, the
//! agent's executable is hashed and the SDK it announced recorded; a sweep lists a user agent
//! (`[user_agents.NAME]`) beside built-in policies and its row carries the name and hashes.
use crate::common;

use std::path::Path;
use std::process::Stdio;
use std::time::Duration;

use common::*;
use serde_json::Value;

/// The built-in agent through a wrapper that `exec`s it.
const EXEC_AGENT: &str = "exec {swarm} agent --run {run} --id {id}";

/// SHA-256 of the `swarm` executable the tests run (what `{swarm}` runs).
fn swarm_sha256() -> String {
    let exe = std::fs::canonicalize(env!("CARGO_BIN_EXE_swarm-e2e-cli")).expect("the swarm exe");
    swarm_runtime::provenance::user_code::file_sha256(&exe).expect("readable")
}

#[test]
fn a_named_user_agent_is_named_in_every_output_and_its_code_is_hashed() {
    let _shared = common::run_shared();
    let tmp = tempfile::tempdir().unwrap();
    let sc = write_scenario(tmp.path(), "named.toml", FAULTS_SCENARIO, "");
    let sc = sc.to_str().unwrap();
    let clean = run_swarm(&[sc, "--in-process"], &tmp.path().join("clean"));
    let out = tmp.path().join("named");
    let spec = format!("0-1:wrapped={EXEC_AGENT}");
    let child = swarm()
        .args(["run", sc, "--agent-cmd", &spec, "--out"])
        .arg(&out)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn swarm run");
    let o = wait_bounded(child, Duration::from_secs(240), "swarm run");
    let (stdout, stderr) = (
        String::from_utf8_lossy(&o.stdout).to_string(),
        String::from_utf8_lossy(&o.stderr).to_string(),
    );
    assert_eq!(o.status.code(), Some(0), "{stderr}\n{}", logs_of(&out));
    let label = "wrapped (0-1) + orca-alpha (2-3)";
    assert!(
        stdout.contains(&format!("4 drones, policy {label}, multi-process")),
        "the summary names both parts: {stdout}"
    );
    let sha = swarm_sha256();
    assert!(
        stdout.contains("agent wrapped (drones 0-1): ") && stdout.contains(&sha[..12]),
        "the summary shows the agent's executable hash: {stdout}"
    );
    let run = read_json(&out.join("run.json"));
    let metrics = read_json(&out.join("metrics.json"));
    assert_eq!(run["policy"], label);
    assert_eq!(metrics["provenance"]["policy"], label);
    assert_eq!(digest(&metrics), digest(&clean), "wrapping changes nothing");
    for agents in [&run["agents"], &metrics["provenance"]["agents"]] {
        let a = &agents[0];
        assert_eq!(agents.as_array().map(Vec::len), Some(1), "{agents}");
        assert_eq!(
            (a["name"].as_str(), a["drones"].as_str()),
            (Some("wrapped"), Some("0-1"))
        );
        assert_eq!(a["cmd"], EXEC_AGENT);
        assert_eq!(
            a["exe_sha256"],
            sha.as_str(),
            "the executable {{swarm}} runs"
        );
        assert_eq!(a["sdk"]["name"], "rust", "the agent announced its SDK: {a}");
        assert_eq!(a["sdk"]["version"], env!("CARGO_PKG_VERSION"));
    }
    let report = std::fs::read_to_string(out.join("report.html")).expect("report.html");
    assert!(
        report.contains(&format!("policy <b>{label}</b>")),
        "the report's header names both parts"
    );
    assert_nothing_left(&out);

    // A user agent named like a built-in policy is refused before any process starts.
    let refused = tmp.path().join("refused");
    let child = swarm()
        .args([
            "run",
            sc,
            "--agent-cmd",
            &format!(":straight={EXEC_AGENT}"),
            "--quiet",
            "--out",
        ])
        .arg(&refused)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn swarm run");
    let o = wait_bounded(child, Duration::from_secs(60), "swarm run");
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains("is named `straight`, a policy of this binary"),
        "{err}"
    );
    assert!(!refused.join("run.json").exists());
}

/// The rows of a sweep's results.csv by policy.
fn rows_by_policy(
    out: &Path,
) -> std::collections::BTreeMap<String, std::collections::BTreeMap<String, String>> {
    let (_, rows) = swarm_lab::sweep::read_results(&out.join("results.csv")).expect("results.csv");
    rows.into_iter().map(|r| (r["policy"].clone(), r)).collect()
}

#[test]
fn a_sweep_lists_a_user_agent_beside_built_in_policies_and_its_row_carries_name_and_hash() {
    let _shared = common::run_shared();
    let tmp = tempfile::tempdir().unwrap();
    let sc = write_scenario(tmp.path(), "plain.toml", FAULTS_SCENARIO, "");
    let file = tmp.path().join("sweep-named.toml");
    std::fs::write(
        &file,
        format!(
            "name = \"named\"\npolicies = [\"orca-alpha\", \"wrapped\"]\nseeds = 1\nmax_ticks = 60\n\
             [user_agents.wrapped]\ncmd = \"{EXEC_AGENT}\"\n\
             [[families]]\nname = \"open\"\nscenario = {:?}\n",
            sc.display().to_string()
        ),
    )
    .unwrap();
    let out = tmp.path().join("out");
    sweep_ok(&file, &out, true);
    let rows = rows_by_policy(&out);
    assert_eq!(rows.len(), 2, "one row per policy: {:?}", rows.keys());
    let (builtin, user) = (&rows["orca-alpha"], &rows["wrapped"]);
    assert_eq!(user["case"], "open||wrapped|-|1");
    assert_eq!(user["provenance.policy"], "wrapped");
    assert_eq!(user["provenance.agents.exe_sha256"], swarm_sha256());
    assert_eq!(
        user["provenance.agents.sdk"],
        format!("rust {}", env!("CARGO_PKG_VERSION"))
    );
    let agents: Value = serde_json::from_str(&user["provenance.agents"]).expect("JSON cell");
    assert_eq!(agents[0]["name"], "wrapped");
    assert_eq!(
        agents[0]["drones"], "0-3",
        "a sweep's user agent flies every drone"
    );
    assert_eq!(user["provenance.policy_params"], "{}");
    assert_eq!(
        user["provenance.policy_params_sha256"],
        swarm_runtime::provenance::sha256_hex("{}")
    );
    assert_eq!(builtin["provenance.agents.exe_sha256"], "", "no user code");
    assert_eq!(builtin["provenance.agents"], "");
    assert_eq!(
        user["digest"], builtin["digest"],
        "the wrapped built-in agent flies the scenario's own orca-alpha"
    );
    let summary = std::fs::read_to_string(out.join("summary.md")).expect("summary.md");
    assert!(
        summary.contains("| wrapped |"),
        "the summary has its row: {summary}"
    );
}
