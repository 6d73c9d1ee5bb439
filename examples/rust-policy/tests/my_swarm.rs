//! `my-swarm`, a user's binary, end to end: it flies `potential-field` multi-process (its
//! spawned agents re-execute `my-swarm agent`, which knows the policy) with the digest of its
//! in-process twin, validates it, and refuses a bad `[policy.params]` value as bad input
//! (that the built-in `swarm` refuses it is a test of swarm-cli's `commands`); it calls
//! itself `my-swarm`. The crate's only test binary.
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

/// Eight drones cross a sphere, a box and a cylinder; 150 ticks.
const OBSTACLES: &str = r#"
name = "pf-obstacles"
seed = 3
dt_s = 0.1
max_ticks = 150
r_min_m = 0.5
v_max_mps = 2.0
sensing_range_m = 8.0

[arena]
min_m = [0.0, 0.0, 0.0]
max_m = [40.0, 30.0, 10.0]

[drones]
starts_m = [
    [3.0, 9.0, 4.0], [3.0, 12.0, 4.0], [3.0, 15.0, 4.0], [3.0, 18.0, 4.0],
    [3.0, 9.0, 6.0], [3.0, 12.0, 6.0], [3.0, 15.0, 6.0], [3.0, 18.0, 6.0],
]

[goal]
centre_m = [30.0, 14.0, 5.0]
radius_m = 2.0

[[obstacles]]
kind = "sphere"
centre_m = [12.0, 12.0, 5.0]
radius_m = 1.5

[[obstacles]]
kind = "box"
centre_m = [18.0, 16.0, 5.0]
half_extents_m = [1.0, 1.5, 5.0]

[[obstacles]]
kind = "cylinder"
base_m = [23.0, 11.0, 0.0]
radius_m = 1.0
height_m = 10.0

[policy]
name = "potential-field"
"#;

fn my_swarm() -> Command {
    Command::new(env!("CARGO_BIN_EXE_my-swarm"))
}

fn default_scenario() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/default.toml")
}

/// Runs `cmd` to its end, at most `limit` (a bounded wait, not a timing assertion).
fn finish(mut cmd: Command, limit: Duration, what: &str) -> Output {
    let mut child: Child = cmd
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn my-swarm");
    let deadline = Instant::now() + limit;
    while child.try_wait().expect("try_wait").is_none() {
        if Instant::now() > deadline {
            let _ = child.kill();
            let out = child.wait_with_output().expect("output");
            panic!(
                "{what} did not finish within {limit:?}: {}",
                String::from_utf8_lossy(&out.stderr)
            );
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    child.wait_with_output().expect("output")
}

fn read_json(path: &Path) -> serde_json::Value {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// `my-swarm run ARGS --out OUT --quiet`: its metrics.json.
fn run(args: &[&str], out: &Path) -> serde_json::Value {
    let mut cmd = my_swarm();
    cmd.arg("run")
        .args(args)
        .arg("--out")
        .arg(out)
        .arg("--quiet");
    let o = finish(cmd, Duration::from_secs(240), "my-swarm run");
    assert!(
        o.status.success(),
        "my-swarm run {args:?}: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    read_json(&out.join("metrics.json"))
}

/// No process, /dev/shm file or root-path file of the run in `out` remains (bounded wait).
fn assert_nothing_left(out: &Path) {
    let info = read_json(&out.join("run.json"));
    let run_id = info["run_id"].as_str().expect("run_id").to_string();
    let mut pids: Vec<u64> = info["agent_pids"]
        .as_array()
        .map(|a| a.iter().filter_map(|p| p.as_u64()).collect())
        .unwrap_or_default();
    pids.extend(info["world_pid"].as_u64());
    let prefix = format!("swarm_{run_id}_");
    let root = swarm_world::protocol::run_root(&run_id);
    let deadline = Instant::now() + Duration::from_secs(10);
    loop {
        let living: Vec<u64> = pids
            .iter()
            .copied()
            .filter(|p| {
                std::fs::read_to_string(format!("/proc/{p}/stat"))
                    .is_ok_and(|s| !s.split(") ").nth(1).is_some_and(|r| r.starts_with('Z')))
            })
            .collect();
        let shm: Vec<String> = std::fs::read_dir("/dev/shm")
            .map(|d| {
                d.flatten()
                    .map(|e| e.file_name().to_string_lossy().to_string())
                    .filter(|n| n.starts_with(&prefix))
                    .collect()
            })
            .unwrap_or_default();
        if living.is_empty() && shm.is_empty() && !root.exists() {
            return;
        }
        assert!(
            Instant::now() < deadline,
            "run {run_id} left processes {living:?}, /dev/shm {shm:?}, root {}",
            root.exists()
        );
        std::thread::sleep(Duration::from_millis(50));
    }
}

#[test]
fn potential_field_flies_multi_process_with_the_in_process_digest() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let obstacles = tmp.path().join("obstacles.toml");
    std::fs::write(&obstacles, OBSTACLES).expect("write scenario");
    let default = default_scenario();
    for (name, scenario, extra) in [
        (
            "default",
            default.to_str().unwrap(),
            &["--policy", "potential-field", "--max-ticks", "150"][..],
        ),
        ("obstacles", obstacles.to_str().unwrap(), &[][..]),
    ] {
        let multi_dir = tmp.path().join(format!("{name}-multi"));
        let multi = run(&[&[scenario][..], extra].concat(), &multi_dir);
        let single = run(
            &[&[scenario][..], extra, &["--in-process"]].concat(),
            &tmp.path().join(format!("{name}-single")),
        );
        assert_eq!(
            read_json(&multi_dir.join("run.json"))["policy"],
            "potential-field"
        );
        assert_eq!(multi["ticks"], single["ticks"], "{name}");
        assert!(
            multi["ticks"].as_u64().unwrap() > 0,
            "{name}: no tick flown"
        );
        assert_eq!(multi["lost_agents"], 0, "{name}: agents lost");
        assert_eq!(
            multi["digest"], single["digest"],
            "{name}: multi-process and in-process digests differ"
        );
        assert_nothing_left(&multi_dir);
    }
}

#[test]
fn my_swarm_validates_potential_field() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let file = tmp.path().join("obstacles.toml");
    std::fs::write(&file, OBSTACLES).expect("write scenario");
    let mut cmd = my_swarm();
    cmd.arg("validate").arg(&file);
    let o = finish(cmd, Duration::from_secs(60), "my-swarm validate");
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(stdout.contains("policy potential-field"), "{stdout}");
}

/// A user's binary calls itself by its own name, not `swarm`: in `--version`, usage and
/// error messages.
#[test]
fn my_swarm_names_itself() {
    let mut cmd = my_swarm();
    cmd.arg("--version");
    let o = finish(cmd, Duration::from_secs(60), "my-swarm --version");
    assert_eq!(
        String::from_utf8_lossy(&o.stdout),
        format!("my-swarm (Silent Swarm {})\n", env!("CARGO_PKG_VERSION"))
    );
    let mut cmd = my_swarm();
    cmd.arg("--help");
    let o = finish(cmd, Duration::from_secs(60), "my-swarm --help");
    let help = String::from_utf8_lossy(&o.stdout);
    assert!(help.contains("Usage: my-swarm <COMMAND>"), "{help}");
    let mut cmd = my_swarm();
    cmd.args(["validate", "/nonexistent.toml"]);
    let o = finish(cmd, Duration::from_secs(60), "my-swarm validate");
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.starts_with("my-swarm: error: /nonexistent.toml"),
        "{err}"
    );
}

#[test]
fn repulsion_gain_reaches_both_modes_and_a_wrong_type_is_bad_input() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let with_gain = |name: &str, value: &str| {
        let p = tmp.path().join(name);
        let text = OBSTACLES.replace("max_ticks = 150", "max_ticks = 60");
        std::fs::write(
            &p,
            format!("{text}\n[policy.params]\nrepulsion_gain = {value}\n"),
        )
        .expect("write scenario");
        p
    };
    let strong = with_gain("strong.toml", "6.0");
    let strong = strong.to_str().unwrap();
    let multi = run(&[strong], &tmp.path().join("strong-multi"));
    let single = run(&[strong, "--in-process"], &tmp.path().join("strong-single"));
    assert_eq!(multi["digest"], single["digest"], "repulsion_gain = 6.0");
    let default = tmp.path().join("default.toml");
    std::fs::write(
        &default,
        OBSTACLES.replace("max_ticks = 150", "max_ticks = 60"),
    )
    .expect("write scenario");
    let plain = run(
        &[default.to_str().unwrap(), "--in-process"],
        &tmp.path().join("plain"),
    );
    assert_ne!(
        plain["digest"], single["digest"],
        "the gain changes the flight"
    );

    let bad = with_gain("bad.toml", "\"strong\"");
    for sub in ["run", "validate"] {
        let mut cmd = my_swarm();
        cmd.arg(sub).arg(&bad);
        if sub == "run" {
            cmd.arg("--out")
                .arg(tmp.path().join("bad-run"))
                .arg("--quiet");
        }
        let o = finish(cmd, Duration::from_secs(60), "my-swarm with a bad param");
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{sub}: {err}");
        assert!(err.contains("repulsion_gain"), "{sub}: {err}");
        assert!(err.contains("bad.toml"), "{sub}: {err}");
    }
    assert!(!tmp.path().join("bad-run").join("run.json").exists());
}

#[test]
fn potential_field_flies_every_shipped_scenario_in_both_modes() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios");
    let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
        .expect("scenarios/")
        .map(|e| e.expect("entry").path())
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .collect();
    files.sort();
    assert!(files.len() >= 7, "the shipped scenarios: {files:?}");
    for file in files {
        let stem = file.file_stem().unwrap().to_string_lossy().to_string();
        let args = [
            file.to_str().unwrap(),
            "--policy",
            "potential-field",
            "--max-ticks",
            "60",
        ];
        let multi_dir = tmp.path().join(format!("{stem}-multi"));
        let multi = run(&args, &multi_dir);
        let single = run(
            &[&args[..], &["--in-process"]].concat(),
            &tmp.path().join(format!("{stem}-single")),
        );
        assert_eq!(multi["lost_agents"], 0, "{stem}: agents lost");
        assert_eq!(multi["digest"], single["digest"], "{stem}: modes differ");
        assert_nothing_left(&multi_dir);
    }
}

/// `git -C DIR ARGS` trimmed, if git answers.
fn git(dir: &Path, args: &[&str]) -> Option<String> {
    let o = Command::new("git")
        .arg("-C")
        .arg(dir)
        .args(args)
        .output()
        .ok()?;
    o.status
        .success()
        .then(|| String::from_utf8_lossy(&o.stdout).trim().to_string())
}

#[test]
fn provenance_records_this_crate_its_git_state_and_its_binary_as_an_agent_command() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let crate_dir = Path::new(env!("CARGO_MANIFEST_DIR"));
    let head = git(crate_dir, &["rev-parse", "HEAD"]).unwrap_or_else(|| "unknown".into());
    let exe = std::fs::canonicalize(env!("CARGO_BIN_EXE_my-swarm")).expect("exe");
    let exe_sha = swarm_runtime::provenance::user_code::file_sha256(&exe).expect("sha");
    // my-swarm flying the run itself: `provenance.binary`.
    let scenario = default_scenario();
    let scenario = scenario.to_str().unwrap();
    let base = [scenario, "--agents", "4", "--max-ticks", "20"];
    let m = run(
        &[&base[..], &["--policy", "potential-field", "--in-process"]].concat(),
        &tmp.path().join("self"),
    );
    let b = &m["provenance"]["binary"];
    assert_eq!(b["program"], "my-swarm", "{b}");
    assert_eq!(b["exe_sha256"], exe_sha.as_str());
    assert_eq!(b["crate"]["name"], env!("CARGO_PKG_NAME"));
    assert_eq!(b["crate"]["version"], env!("CARGO_PKG_VERSION"));
    assert_eq!(b["crate"]["commit"], head.as_str());
    assert!(b["crate"]["dirty"].is_boolean() || head == "unknown", "{b}");
    // my-swarm as a user agent command of the built-in `swarm`-like run: the agent
    // announces this crate, whose git state the orchestrator reads.
    let cmd = format!("0-1:pf={} agent --run {{run}} --id {{id}}", exe.display());
    let out = tmp.path().join("agent");
    let m = run(
        &[
            &base[..],
            &["--policy", "potential-field", "--agent-cmd", &cmd],
        ]
        .concat(),
        &out,
    );
    let a = &m["provenance"]["agents"][0];
    assert_eq!(
        m["provenance"]["policy"],
        "pf (0-1) + potential-field (2-3)"
    );
    assert_eq!(a["exe_sha256"], exe_sha.as_str(), "{a}");
    assert_eq!(a["sdk"]["name"], "rust");
    assert_eq!(a["sdk"]["crate"]["name"], env!("CARGO_PKG_NAME"), "{a}");
    assert_eq!(a["sdk"]["crate"]["commit"], head.as_str());
    assert_nothing_left(&out);
}
