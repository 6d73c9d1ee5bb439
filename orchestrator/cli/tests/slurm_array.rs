//! sweeps/slurm/array.sh run locally: each array task's body with SLURM_ARRAY_TASK_ID /
//! SLURM_ARRAY_TASK_COUNT set flies its shard, the merge equals the unsharded sweep, the
//! logs are plain lines; `--submit` calls sbatch for the array and a dependent merge job
//! (a stand-in sbatch on PATH records the calls).
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// Runs `cmd` to completion within 180 s.
fn run(mut cmd: Command) -> Output {
    let mut child = cmd
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn");
    let deadline = Instant::now() + Duration::from_secs(180);
    while child.try_wait().expect("try_wait").is_none() {
        if Instant::now() > deadline {
            let _ = child.kill();
            let _ = child.wait();
            panic!("{cmd:?} did not finish within 180 s");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    child.wait_with_output().expect("output")
}

fn sweep_file(dir: &Path) -> PathBuf {
    let scenario = root().join("scenarios/counterexample.toml");
    let file = dir.join("array.toml");
    std::fs::write(
        &file,
        format!(
            "name = \"array\"\npolicies = [\"straight\", \"orca-alpha\"]\nseeds = [1, 2, 3]\nmax_ticks = 25\n\
             [[families]]\nname = \"ce\"\nscenario = {:?}\nparam = \"counterexample.jitter_m\"\nvalues = [0.1, 0.2]\n",
            scenario.display().to_string()
        ),
    )
    .expect("write sweep");
    file
}

/// Rows by case key without the columns that measure the machine or name the command.
fn rows(dir: &Path) -> BTreeMap<String, BTreeMap<String, String>> {
    let (_, rows) = swarm_lab::sweep::read_results(&dir.join("results.csv")).expect("results");
    rows.into_iter()
        .map(|mut r| {
            r.retain(|k, _| {
                k != "wall_s" && !k.starts_with("latency_us.") && k != "provenance.command"
            });
            (r["case"].clone(), r)
        })
        .collect()
}

#[test]
fn array_tasks_fly_their_shards_and_merge_to_the_unsharded_sweep() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let file = sweep_file(tmp.path());
    let out = tmp.path().join("out");
    let script = root().join("sweeps/slurm/array.sh");
    for k in 1..=3 {
        let mut cmd = Command::new("bash");
        cmd.arg(&script)
            .arg(&file)
            .arg(&out)
            .env("SWARM", env!("CARGO_BIN_EXE_swarm"))
            .env("SLURM_ARRAY_TASK_ID", k.to_string())
            .env("SLURM_ARRAY_TASK_COUNT", "3")
            .env("SLURM_CPUS_PER_TASK", "1");
        let o = run(cmd);
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(o.status.success(), "task {k}: {err}");
        assert!(!err.contains('\u{1b}'), "no colour codes in a log: {err:?}");
        let done: Vec<&str> = err.lines().filter(|l| l.contains(" done (")).collect();
        assert_eq!(done.len(), 4, "one plain line per case of 12/3: {err}");
        assert!(done[0].starts_with("swarm sweep array [1/4] done"), "{err}");
    }
    let shards: Vec<PathBuf> = (1..=3)
        .map(|k| out.join(format!("shard-{k}-of-3")))
        .collect();
    let mut merge = Command::new(env!("CARGO_BIN_EXE_swarm"));
    merge
        .args(["sweep", "merge"])
        .arg(out.join("merged"))
        .args([&shards[2], &shards[0], &shards[1]]);
    let o = run(merge);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let mut whole = Command::new(env!("CARGO_BIN_EXE_swarm"));
    whole
        .arg("sweep")
        .arg(&file)
        .arg("--out")
        .arg(tmp.path().join("whole"))
        .arg("--quiet");
    let o = run(whole);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let want = rows(&tmp.path().join("whole"));
    assert_eq!(want.len(), 12);
    assert_eq!(rows(&out.join("merged")), want);
}

#[test]
fn submit_queues_the_array_and_a_dependent_merge() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let bin = tmp.path().join("bin");
    std::fs::create_dir(&bin).expect("bin");
    let log = tmp.path().join("sbatch.log");
    let fake = bin.join("sbatch");
    std::fs::write(
        &fake,
        format!(
            "#!/bin/sh\necho \"$*\" >> {:?}\necho 4242\n",
            log.display().to_string()
        ),
    )
    .expect("fake sbatch");
    std::fs::set_permissions(&fake, std::os::unix::fs::PermissionsExt::from_mode(0o755))
        .expect("chmod");
    let path = format!(
        "{}:{}",
        bin.display(),
        std::env::var("PATH").unwrap_or_default()
    );
    let out = tmp.path().join("out");
    let mut cmd = Command::new("bash");
    cmd.arg(root().join("sweeps/slurm/array.sh"))
        .args(["--submit", "3", "sweeps/paper.toml"])
        .arg(&out)
        .env("PATH", path)
        .env("SWARM", "/opt/swarm/bin/swarm");
    let o = run(cmd);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let calls = std::fs::read_to_string(&log).expect("sbatch called");
    let calls: Vec<&str> = calls.lines().collect();
    assert_eq!(calls.len(), 2, "{calls:?}");
    assert!(calls[0].contains("--array=1-3") && calls[0].contains("sweeps/paper.toml"));
    assert!(
        calls[1].contains("--dependency=afterany:4242"),
        "{}",
        calls[1]
    );
    assert!(
        calls[1].contains("/opt/swarm/bin/swarm sweep merge") && calls[1].contains("shard-3-of-3"),
        "{}",
        calls[1]
    );
}
