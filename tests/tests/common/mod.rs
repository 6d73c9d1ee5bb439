//! Helpers of the end-to-end tests: run the `swarm` CLI as a real process with a bounded
//! wait, read its run folder, and check that nothing of a run is left behind.
#![allow(dead_code)]
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

/// The `swarm` CLI built into this test package.
pub fn swarm() -> Command {
    Command::new(env!("CARGO_BIN_EXE_swarm-e2e-cli"))
}

/// Path of a shipped scenario.
pub fn scenario(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../scenarios")
        .join(name)
}

/// Waits for `child` at most `limit`; kills it and panics on overrun (a bounded wait, not a
/// timing assertion).
pub fn wait_bounded(mut child: Child, limit: Duration, what: &str) -> Output {
    let deadline = Instant::now() + limit;
    loop {
        match child.try_wait().expect("try_wait") {
            Some(_) => return child.wait_with_output().expect("output"),
            None if Instant::now() > deadline => {
                let _ = child.kill();
                let out = child.wait_with_output().expect("output");
                panic!(
                    "{what} did not finish within {limit:?}\nstdout: {}\nstderr: {}",
                    String::from_utf8_lossy(&out.stdout),
                    String::from_utf8_lossy(&out.stderr)
                );
            }
            None => std::thread::sleep(Duration::from_millis(20)),
        }
    }
}

/// The in-process twin's arguments of a run that flies `fixed-delay`: `straight`, which flies
/// the same bits (the delay only slows the ticks: `agent/tests/policies.rs`) without
/// sleeping through every drone's wait on the in-process pool.
pub fn in_process_twin<'a>(args: &[&'a str]) -> Vec<&'a str> {
    args.iter()
        .map(|&a| if a == "fixed-delay" { "straight" } else { a })
        .chain(["--in-process"])
        .collect()
}

/// Runs `swarm run ARGS --out OUT --quiet` and returns the parsed metrics.json.
pub fn run_swarm(args: &[&str], out: &Path) -> serde_json::Value {
    run_swarm_env(args, out, &[])
}

/// As [`run_swarm`], with `env` set for the run (e.g. `SWARM_FIXTURE` for a fixture agent).
pub fn run_swarm_env(args: &[&str], out: &Path, env: &[(&str, &str)]) -> serde_json::Value {
    let child = run_command(args, out)
        .envs(env.iter().copied())
        .spawn()
        .expect("spawn swarm run");
    let output = wait_bounded(child, Duration::from_secs(240), "swarm run");
    assert!(
        output.status.success(),
        "swarm run {args:?} failed: {}\n{}",
        String::from_utf8_lossy(&output.stderr),
        logs_of(out)
    );
    read_json(&out.join("metrics.json"))
}

/// `swarm run ARGS` whose agents are lost without an injected fault: it exits 4 with
/// outcome `agents_lost` in its metrics (which it returns, with its stderr).
pub fn run_swarm_lost(args: &[&str], out: &Path) -> (serde_json::Value, String) {
    let child = run_command(args, out).spawn().expect("spawn swarm run");
    let output = wait_bounded(child, Duration::from_secs(240), "swarm run");
    let stderr = String::from_utf8_lossy(&output.stderr).to_string();
    assert_eq!(
        output.status.code(),
        Some(4),
        "swarm run {args:?}: {stderr}\n{}",
        logs_of(out)
    );
    let m = read_json(&out.join("metrics.json"));
    assert_eq!(m["outcome"], "agents_lost", "{m}");
    assert!(stderr.contains("outcome agents_lost"), "{stderr}");
    (m, stderr)
}

/// Starts `swarm run ARGS --out OUT --quiet` without waiting.
pub fn spawn_run(args: &[&str], out: &Path) -> Child {
    run_command(args, out).spawn().expect("spawn swarm run")
}

/// `swarm run ARGS --out OUT --quiet` with its output piped.
fn run_command(args: &[&str], out: &Path) -> Command {
    let mut cmd = swarm();
    cmd.arg("run")
        .args(args)
        .arg("--out")
        .arg(out)
        .arg("--quiet")
        .stdout(Stdio::piped())
        .stderr(Stdio::piped());
    cmd
}

/// Reads a JSON file.
pub fn read_json(path: &Path) -> serde_json::Value {
    let text =
        std::fs::read_to_string(path).unwrap_or_else(|e| panic!("read {}: {e}", path.display()));
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("parse {}: {e}", path.display()))
}

/// Waits until `path` exists (bounded).
pub fn wait_for_file(path: &Path, limit: Duration) {
    let deadline = Instant::now() + limit;
    while !path.exists() {
        assert!(
            Instant::now() < deadline,
            "{} did not appear within {limit:?}",
            path.display()
        );
        std::thread::sleep(Duration::from_millis(10));
    }
}

/// The tail of every log of a run, for failure messages.
pub fn logs_of(out: &Path) -> String {
    let mut s = String::new();
    if let Ok(dir) = std::fs::read_dir(out.join("logs")) {
        let mut entries: Vec<_> = dir.flatten().collect();
        entries.sort_by_key(|e| e.file_name());
        for e in entries.iter().take(4) {
            let text = std::fs::read_to_string(e.path()).unwrap_or_default();
            let tail: String = text.lines().rev().take(8).collect::<Vec<_>>().join("\n");
            s.push_str(&format!(
                "--- {}\n{tail}\n",
                e.file_name().to_string_lossy()
            ));
        }
    }
    s
}

/// True if a process with this pid exists (and is not a zombie).
pub fn alive(pid: u64) -> bool {
    match std::fs::read_to_string(format!("/proc/{pid}/stat")) {
        Ok(stat) => !stat
            .split(") ")
            .nth(1)
            .is_some_and(|rest| rest.starts_with('Z')),
        Err(_) => false,
    }
}

/// Asserts that no process and no iceoryx2 file of the run in `out` remains.
pub fn assert_nothing_left(out: &Path) {
    let info = read_json(&out.join("run.json"));
    let run_id = info["run_id"].as_str().expect("run_id").to_string();
    let mut pids: Vec<u64> = info["agent_pids"]
        .as_array()
        .map(|a| a.iter().filter_map(|p| p.as_u64()).collect())
        .unwrap_or_default();
    pids.extend(info["world_pid"].as_u64());
    let deadline = Instant::now() + Duration::from_secs(10);
    loop {
        let living: Vec<u64> = pids.iter().copied().filter(|&p| alive(p)).collect();
        let prefix = format!("swarm_{run_id}_");
        let shm: Vec<String> = std::fs::read_dir("/dev/shm")
            .map(|d| {
                d.flatten()
                    .map(|e| e.file_name().to_string_lossy().to_string())
                    .filter(|n| n.starts_with(&prefix))
                    .collect()
            })
            .unwrap_or_default();
        let root = swarm_world::protocol::run_root(&run_id);
        if living.is_empty() && shm.is_empty() && !root.exists() {
            return;
        }
        assert!(
            Instant::now() < deadline,
            "run {run_id} left behind: processes {living:?}, /dev/shm {shm:?}, root exists {}",
            root.exists()
        );
        std::thread::sleep(Duration::from_millis(50));
    }
}

/// Asserts [`assert_nothing_left`] and that no process of `pids.json` (every world and agent
/// the run ever started, restarted ones included) remains.
pub fn assert_all_gone(out: &Path) {
    assert_nothing_left(out);
    let pids = read_json(&out.join("pids.json"));
    let mut all: Vec<u64> = Vec::new();
    for k in ["world", "agents"] {
        let list = pids[k]
            .as_array()
            .unwrap_or_else(|| panic!("pids.json has no {k:?} list: {pids}"));
        all.extend(list.iter().filter_map(serde_json::Value::as_u64));
    }
    let deadline = Instant::now() + Duration::from_secs(10);
    loop {
        let living: Vec<u64> = all.iter().copied().filter(|&p| alive(p)).collect();
        if living.is_empty() {
            return;
        }
        assert!(Instant::now() < deadline, "processes left: {living:?}");
        std::thread::sleep(Duration::from_millis(50));
    }
}

/// The run digest of a metrics.json.
pub fn digest(m: &serde_json::Value) -> String {
    m["digest"].as_str().expect("digest").to_string()
}

/// A long wall (`scenarios/wall.toml` with the arena widened to 200 m in x, the goal
/// at x = 195, `v_max_mps = 0.7`): drones fly slowly and far, so a drone held in place by a
/// wrong restart shows at once. `max_ticks` short enough for CI; loss timeout 0.5 s, a
/// checkpoint every 50 ticks. Written into `dir`; its path.
pub fn long_wall_scenario(dir: &Path, max_ticks: u64) -> PathBuf {
    let text = std::fs::read_to_string(scenario("wall.toml")).expect("wall.toml");
    let text = text
        .replace("max_ticks = 700", &format!("max_ticks = {max_ticks}"))
        .replace("v_max_mps = 2.0", "v_max_mps = 0.7")
        .replace("max_m = [40.0, 20.0, 10.0]", "max_m = [200.0, 20.0, 10.0]")
        .replace(
            "centre_m = [36.0, 10.0, 5.0]",
            "centre_m = [195.0, 10.0, 5.0]",
        );
    assert!(text.contains("[195.0, 10.0, 5.0]") && text.contains("0.7"));
    let p = dir.join("long_wall.toml");
    let run = "\n[run]\nloss_timeout_s = 0.5\ncheckpoint_every_ticks = 50\n";
    std::fs::write(&p, format!("{text}{run}")).expect("write long_wall.toml");
    p
}

/// The fault tests' scenario: four drones in open space, about 100 ticks to the goal, loss
/// timeout 0.5 s, a checkpoint every 25 ticks (`tests/data/faults.toml`).
pub const FAULTS_SCENARIO: &str = include_str!("../../data/faults.toml");

/// The realtime tests' scenario: three drones in open space, 12 ticks, loss timeout 5 s
/// (`tests/data/realtime.toml`).
pub const REALTIME_SCENARIO: &str = include_str!("../../data/realtime.toml");

/// The soak's scenario (`tests/soak.sh` reads the same file): 64 drones, 400 ticks.
pub const SOAK_SCENARIO: &str = include_str!("../../data/soak.toml");

/// Writes `toml` followed by `extra` (more TOML, e.g. `[[faults]]` entries) to `dir/name`;
/// its path.
pub fn write_scenario(dir: &Path, name: &str, toml: &str, extra: &str) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, format!("{toml}{extra}"))
        .unwrap_or_else(|e| panic!("write {}: {e}", p.display()));
    p
}

/// Runs that must see no other run start: the orchestrator-death test checks a dead run's
/// files before the next run's start-up cleanup removes them, so it holds this lock
/// exclusively ([`run_alone`]) and every other test of the binary holds it shared
/// ([`run_shared`]). Under cargo-nextest (one process per test) `.config/nextest.toml`'s
/// `run-alone` group does the same.
static RUNS: std::sync::RwLock<()> = std::sync::RwLock::new(());

/// The shared side of [`RUNS`]: held for a whole test.
pub fn run_shared() -> std::sync::RwLockReadGuard<'static, ()> {
    RUNS.read().unwrap_or_else(|e| e.into_inner())
}

/// The exclusive side of [`RUNS`].
pub fn run_alone() -> std::sync::RwLockWriteGuard<'static, ()> {
    RUNS.write().unwrap_or_else(|e| e.into_inner())
}

/// The run id of the run writing into `out`, once its `run.json` is complete (it is written
/// after every process started, not atomically: a loaded machine can show it half-written).
pub fn run_id_of(out: &Path) -> String {
    let path = out.join("run.json");
    let deadline = Instant::now() + Duration::from_secs(60);
    loop {
        let text = std::fs::read_to_string(&path).unwrap_or_default();
        let info: Option<serde_json::Value> = serde_json::from_str(&text).ok();
        if let Some(id) = info.as_ref().and_then(|v| v["run_id"].as_str()) {
            return id.to_string();
        }
        assert!(
            Instant::now() < deadline,
            "{} was not complete within 60 s: {text:?}",
            path.display()
        );
        std::thread::sleep(Duration::from_millis(10));
    }
}

/// A pipe left inheritable by the caller of `swarm run` (the colluding-agents tests): its
/// write end is fd 9 and its read end fd 10 in the child and, unless closed, in every process
/// it starts. Closed in this process when dropped.
pub struct InheritedPipe {
    fds: [libc::c_int; 2],
}

impl InheritedPipe {
    /// Makes the pipe and has `cmd`'s child inherit it at fds 9 and 10.
    pub fn attach(cmd: &mut Command) -> InheritedPipe {
        let mut fds = [0; 2];
        // SAFETY: pipe2(2) into a two-int array.
        #[allow(unsafe_code)]
        unsafe {
            assert_eq!(libc::pipe2(fds.as_mut_ptr(), libc::O_CLOEXEC), 0);
        }
        let (read_end, write_end) = (fds[0], fds[1]);
        // SAFETY: dup2 is async-signal-safe; it runs in the child between fork and exec.
        #[allow(unsafe_code)]
        unsafe {
            use std::os::unix::process::CommandExt;
            cmd.pre_exec(move || {
                if libc::dup2(write_end, 9) != 9 || libc::dup2(read_end, 10) != 10 {
                    return Err(std::io::Error::last_os_error());
                }
                Ok(())
            });
        }
        InheritedPipe { fds }
    }
}

impl Drop for InheritedPipe {
    fn drop(&mut self) {
        // SAFETY: closing the descriptors `attach` made.
        #[allow(unsafe_code)]
        unsafe {
            libc::close(self.fds[0]);
            libc::close(self.fds[1]);
        }
    }
}

/// [`long_wall_scenario`] with a loss timeout of 5 s instead of 0.5: on a loaded machine a
/// live agent can be slower than 0.5 s once and be declared lost in one run of a pair.
pub fn patient_long_wall_scenario(dir: &Path, max_ticks: u64) -> PathBuf {
    let sc = long_wall_scenario(dir, max_ticks);
    let text = std::fs::read_to_string(&sc).expect("scenario");
    let text = text.replace("loss_timeout_s = 0.5", "loss_timeout_s = 5.0");
    assert!(
        text.contains("loss_timeout_s = 5.0"),
        "wall.toml changed its loss timeout"
    );
    std::fs::write(&sc, text).expect("scenario");
    sc
}

/// Waits (at most 120 s) until drone `drone`'s agent of the run in `out` logs "attached;
/// flying": its ports are claimed and its map read (a fixed sleep would race it under load).
pub fn wait_for_attached(out: &Path, drone: u32) {
    let log = out.join(format!("logs/agent-{drone}.log"));
    let started = std::time::Instant::now();
    while !std::fs::read_to_string(&log).is_ok_and(|t| t.contains("attached; flying")) {
        assert!(
            started.elapsed() < Duration::from_secs(120),
            "drone {drone}'s agent did not attach within 120 s ({})",
            log.display()
        );
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// Panics if the run has already ended: an attack that came after the run's end proves
/// nothing (its services are gone), so the run is too short for this host's speed.
pub fn assert_still_flying(run: &mut Child, attacker: &str) {
    if let Ok(Some(status)) = run.try_wait() {
        panic!(
            "the run ended ({status}) before the {attacker} was done: lengthen the run \
             (more ticks or a longer --fixed-compute-us) so the attack meets live channels"
        );
    }
}

/// `swarm sweep FILE --out OUT --quiet [--processes]`, bounded; its stderr on failure.
pub fn sweep_ok(file: &Path, out: &Path, processes: bool) {
    let mut cmd = swarm();
    cmd.arg("sweep")
        .arg(file)
        .arg("--out")
        .arg(out)
        .arg("--quiet");
    if processes {
        cmd.arg("--processes");
    }
    let child = cmd
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn swarm sweep");
    let o = wait_bounded(child, Duration::from_secs(300), "swarm sweep");
    assert_eq!(
        o.status.code(),
        Some(0),
        "swarm sweep {}: {}",
        file.display(),
        String::from_utf8_lossy(&o.stderr)
    );
}
