//! `swarm sweep` with a bad grid fails as a whole, before any case runs, with one error.
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

fn swarm_sweep(file: &Path, out: &Path) -> std::process::Output {
    let mut child = Command::new(env!("CARGO_BIN_EXE_swarm"))
        .arg("sweep")
        .arg(file)
        .arg("--out")
        .arg(out)
        .arg("--quiet")
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn swarm sweep");
    let deadline = Instant::now() + Duration::from_secs(120);
    while child.try_wait().expect("try_wait").is_none() {
        if Instant::now() > deadline {
            let _ = child.kill();
            panic!("swarm sweep did not finish within 120 s");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    child.wait_with_output().expect("output")
}

#[test]
fn a_misspelt_param_fails_the_sweep_once_before_any_case_runs() {
    let tmp = tempfile::tempdir().unwrap();
    let scenario = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/default.toml");
    let file = tmp.path().join("typo.toml");
    std::fs::write(
        &file,
        format!(
            "name = \"typo\"\npolicies = [\"straight\", \"orca-alpha\"]\nseeds = 2\nmax_ticks = 5\n\
             [[families]]\nname = \"forest\"\nscenario = {:?}\nparam = \"forest.densty\"\nvalues = [1.0, 2.0]\n",
            scenario.display().to_string()
        ),
    )
    .unwrap();
    let out = tmp.path().join("out");
    let o = swarm_sweep(&file, &out);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "bad input exits 2: {err}");
    assert!(
        err.contains(&file.display().to_string()),
        "names the sweep file: {err}"
    );
    assert!(err.contains("forest.densty"), "names the param: {err}");
    assert!(err.contains("`density`"), "lists the valid keys: {err}");
    assert_eq!(
        err.matches("unknown key").count(),
        1,
        "one error for the 8 cases, not 8: {err}"
    );
    assert!(!out.exists(), "no case ran, nothing was written");
}

/// `swarm ARGS` in `cwd`, bounded: (exit code, stdout, stderr).
fn swarm_in(cwd: &Path, args: &[&str]) -> (Option<i32>, String, String) {
    let mut child = Command::new(env!("CARGO_BIN_EXE_swarm"))
        .args(args)
        .current_dir(cwd)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn swarm");
    let deadline = Instant::now() + Duration::from_secs(120);
    while child.try_wait().expect("try_wait").is_none() {
        if Instant::now() > deadline {
            let _ = child.kill();
            panic!("swarm {args:?} did not finish within 120 s");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    let o = child.wait_with_output().expect("output");
    (
        o.status.code(),
        String::from_utf8_lossy(&o.stdout).to_string(),
        String::from_utf8_lossy(&o.stderr).to_string(),
    )
}

fn counterexample() -> String {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../scenarios/counterexample.toml")
        .display()
        .to_string()
}

#[test]
fn validate_accepts_a_good_sweep_file_and_names_file_and_key_of_a_bad_one() {
    let tmp = tempfile::tempdir().unwrap();
    let write = |name: &str, text: String| {
        let p = tmp.path().join(name);
        std::fs::write(&p, text).unwrap();
        p.display().to_string()
    };
    let good = write(
        "good.toml",
        format!(
            "name = \"good\"\npolicies = [\"straight\", \"mine\"]\nseeds = 2\nmax_ticks = 5\n\
             [user_agents.mine]\ncmd = \"python3 mine.py --run {{run}} --id {{id}}\"\n\
             [[families]]\nname = \"ce\"\nscenario = {:?}\nparam = \"counterexample.jitter_m\"\nvalues = [0.1, 0.2]\n",
            counterexample()
        ),
    );
    let (code, out, err) = swarm_in(tmp.path(), &["validate", &good]);
    assert_eq!(code, Some(0), "{err}");
    assert_eq!(
        out.trim(),
        format!("{good}: ok — sweep good, 8 cases (1 family, policies straight, mine); user agents: fly it with --processes")
    );
    // A typo in a key: file:line:col, the key and the fix.
    let typo = write(
        "typo.toml",
        "name = \"t\"\npolices = [\"straight\"]\nseeds = 1\n".into(),
    );
    let (code, _, err) = swarm_in(tmp.path(), &["validate", &typo]);
    assert_eq!(code, Some(2), "{err}");
    assert!(
        err.contains(&format!(
            "{typo}:2:1: unknown key `polices` at the top level: did you mean `policies`?"
        )),
        "{err}"
    );
    // A value a case's scenario refuses: the sweep file, the family, the param and the
    // scenario's key.
    let value = write(
        "value.toml",
        format!(
            "name = \"v\"\npolicies = [\"straight\"]\nseeds = 1\n\
             [[families]]\nname = \"ce\"\nscenario = {:?}\nparam = \"counterexample.jitter_m\"\nvalues = [\"wide\"]\n",
            counterexample()
        ),
    );
    let (code, _, err) = swarm_in(tmp.path(), &["validate", &value]);
    assert_eq!(code, Some(2), "{err}");
    assert!(
        err.contains(&value)
            && err.contains("family \"ce\", param = \"counterexample.jitter_m\" (values wide)")
            && err.contains("jitter_m"),
        "{err}"
    );
    // A policy nobody defines, and a user agent named like a built-in policy.
    let unknown = write(
        "unknown.toml",
        format!(
            "name = \"u\"\npolicies = [\"mien\"]\nseeds = 1\n[[families]]\nname = \"ce\"\nscenario = {:?}\n",
            counterexample()
        ),
    );
    let (code, _, err) = swarm_in(tmp.path(), &["validate", &unknown]);
    assert_eq!(code, Some(2), "{err}");
    assert!(
        err.contains("policies: ") && err.contains("[user_agents.NAME]"),
        "{err}"
    );
    let clash = write(
        "clash.toml",
        format!(
            "name = \"c\"\npolicies = [\"straight\"]\nseeds = 1\n[user_agents.straight]\ncmd = \"./s\"\n\
             [[families]]\nname = \"ce\"\nscenario = {:?}\n",
            counterexample()
        ),
    );
    let (code, _, err) = swarm_in(tmp.path(), &["validate", &clash]);
    assert_eq!(code, Some(2), "{err}");
    assert!(
        err.contains("[user_agents.straight]: `straight` is a policy of this binary"),
        "{err}"
    );
    // A scenario file is still validated as one.
    let (code, out, err) = swarm_in(tmp.path(), &["validate", &counterexample()]);
    assert_eq!(code, Some(0), "{err}");
    assert!(out.contains(": ok — 2 drones"), "{out}");
}

#[test]
fn shards_default_beside_the_whole_sweep_and_never_inside_it() {
    let tmp = tempfile::tempdir().unwrap();
    std::fs::write(
        tmp.path().join("s.toml"),
        format!(
            "name = \"lay\"\npolicies = [\"straight\"]\nseeds = 2\nmax_ticks = 5\n\
             [[families]]\nname = \"ce\"\nscenario = {:?}\n",
            counterexample()
        ),
    )
    .unwrap();
    let (code, _, err) = swarm_in(tmp.path(), &["sweep", "s.toml", "--quiet"]);
    assert_eq!(code, Some(0), "{err}");
    let whole = tmp.path().join("sweeps/out/lay");
    assert!(whole.join("sweep.json").is_file());
    for k in 1..=2 {
        let shard = format!("{k}/2");
        let (code, _, err) = swarm_in(
            tmp.path(),
            &["sweep", "s.toml", "--quiet", "--shard", &shard],
        );
        assert_eq!(code, Some(0), "{err}");
        let dir = tmp
            .path()
            .join(format!("sweeps/out/lay-shards/shard-{k}-of-2"));
        assert!(dir.join("results.csv").is_file(), "{}", dir.display());
    }
    let inside: Vec<_> = std::fs::read_dir(&whole)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().to_string())
        .filter(|n| n.starts_with("shard"))
        .collect();
    assert!(
        inside.is_empty(),
        "no shard inside the whole sweep's folder: {inside:?}"
    );
    // An --out inside the whole sweep's folder is refused, and so is a merge around its
    // shards; a merge beside them gives the whole sweep's rows.
    let (code, _, err) = swarm_in(
        tmp.path(),
        &[
            "sweep",
            "s.toml",
            "--quiet",
            "--shard",
            "1/2",
            "--out",
            "sweeps/out/lay/shard-1-of-2",
        ],
    );
    assert_eq!(code, Some(2), "{err}");
    assert!(
        err.contains("inside") && err.contains("folder of another sweep"),
        "{err}"
    );
    let shards = [
        "sweeps/out/lay-shards/shard-1-of-2",
        "sweeps/out/lay-shards/shard-2-of-2",
    ];
    let (code, _, err) = swarm_in(
        tmp.path(),
        &[
            "sweep",
            "merge",
            "sweeps/out/lay-shards",
            shards[0],
            shards[1],
        ],
    );
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("holds the shard folder"), "{err}");
    let (code, _, err) = swarm_in(
        tmp.path(),
        &["sweep", "merge", "sweeps/out/merged", shards[0], shards[1]],
    );
    assert_eq!(code, Some(0), "{err}");
    // Sorted: in-process cases finish (and are written) in any order.
    let digests = |dir: &str| -> std::collections::BTreeMap<String, String> {
        let (_, rows) =
            swarm_lab::sweep::read_results(&tmp.path().join(dir).join("results.csv")).unwrap();
        rows.iter()
            .map(|r| (r["case"].clone(), r["digest"].clone()))
            .collect()
    };
    assert_eq!(digests("sweeps/out/merged"), digests("sweeps/out/lay"));
}
