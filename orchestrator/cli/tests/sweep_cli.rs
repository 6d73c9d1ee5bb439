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
