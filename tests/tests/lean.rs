//! The lean agent (docs/performance.md, "Lean agents"): `swarm run` flies every agent in
//! `<exe>-agent` when it lies beside the executable and carries the same build id, and the
//! flight is the same bit for bit as with the whole executable.
use crate::common::*;

/// Flies 4 drones of open.toml with `args` and `env`; returns (digest, launcher).
fn fly(dir: &std::path::Path, name: &str, args: &[&str], env: &[(&str, &str)]) -> (String, String) {
    let out = dir.join(name);
    let open = scenario("open.toml");
    let base = [open.to_str().unwrap(), "--agents", "4", "--max-ticks", "40"];
    let m = run_swarm_env(&[&base[..], args].concat(), &out, env);
    let run = read_json(&out.join("run.json"));
    assert_eq!(
        run["isolation"], m["isolation"],
        "run.json and metrics.json agree"
    );
    let launcher = m["isolation"]["launcher"]
        .as_str()
        .expect("metrics.json names the agents' launcher")
        .to_string();
    (digest(&m), launcher)
}

fn file_name(path: &str) -> &str {
    std::path::Path::new(path)
        .file_name()
        .and_then(|n| n.to_str())
        .unwrap_or_default()
}

#[test]
fn the_lean_agent_flies_the_same_run_as_the_whole_executable() {
    let tmp = tempfile::tempdir().unwrap();
    let (lean, lean_launcher) = fly(tmp.path(), "lean", &[], &[]);
    assert_eq!(
        file_name(&lean_launcher),
        "swarm-e2e-cli-agent",
        "{lean_launcher}"
    );
    let (whole, whole_launcher) = fly(tmp.path(), "whole", &[], &[("SWARM_LEAN_AGENT", "0")]);
    assert_eq!(
        file_name(&whole_launcher),
        "swarm-e2e-cli",
        "{whole_launcher}"
    );
    assert_eq!(lean, whole, "same scenario and seed, same digest");
    // Unconfined, the lean executable runs the agent role itself.
    let (off, off_launcher) = fly(tmp.path(), "off", &["--isolation", "off"], &[]);
    assert_eq!(
        file_name(&off_launcher),
        "swarm-e2e-cli-agent",
        "{off_launcher}"
    );
    assert_eq!(off, lean);
    for name in ["lean", "whole", "off"] {
        assert_nothing_left(&tmp.path().join(name));
    }
}
