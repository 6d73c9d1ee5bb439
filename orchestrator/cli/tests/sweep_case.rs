//! `swarm run --case KEY --sweep DIR` re-flies one case of a sweep folder (multi-process,
//! with recording and report) to the digest of its results.csv row, and names the fix for
//! an unknown key or a sweep file that changed since.
use std::path::Path;
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

fn swarm(args: &[&std::ffi::OsStr]) -> Output {
    let mut child = Command::new(env!("CARGO_BIN_EXE_swarm"))
        .args(args)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn swarm");
    let deadline = Instant::now() + Duration::from_secs(180);
    while child.try_wait().expect("try_wait").is_none() {
        if Instant::now() > deadline {
            let _ = child.kill();
            let _ = child.wait();
            panic!("swarm {args:?} did not finish within 180 s");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    child.wait_with_output().expect("output")
}

#[test]
fn a_sweep_case_reflies_to_its_digest_with_recording_and_report() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let scenario =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/counterexample.toml");
    let file = tmp.path().join("case.toml");
    let text = |ticks: u32| {
        format!(
            "name = \"case\"\npolicies = [\"straight\", \"orca-alpha\"]\nseeds = [1, 2]\nmax_ticks = {ticks}\n\
             [[families]]\nname = \"ce\"\nscenario = {:?}\nparam = \"counterexample.jitter_m\"\nvalues = [0.1]\n",
            scenario.display().to_string()
        )
    };
    std::fs::write(&file, text(40)).expect("write");
    let sweep_dir = tmp.path().join("sweep");
    let o = swarm(&[
        "sweep".as_ref(),
        file.as_os_str(),
        "--out".as_ref(),
        sweep_dir.as_os_str(),
        "--quiet".as_ref(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let (_, rows) = swarm_lab::sweep::read_results(&sweep_dir.join("results.csv")).expect("rows");
    let key = "ce|0.1|orca-alpha|-|2";
    let row = rows
        .iter()
        .find(|r| r["case"] == key)
        .expect("the case's row");
    let run_dir = tmp.path().join("run");
    let o = swarm(&[
        "run".as_ref(),
        "--case".as_ref(),
        key.as_ref(),
        "--sweep".as_ref(),
        sweep_dir.as_os_str(),
        "--out".as_ref(),
        run_dir.as_os_str(),
        "--quiet".as_ref(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let metrics: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(run_dir.join("metrics.json")).expect("metrics.json"),
    )
    .expect("json");
    assert_eq!(metrics["digest"].as_str(), Some(row["digest"].as_str()));
    assert_eq!(
        metrics["provenance"]["scenario_sha256"].as_str(),
        Some(row["provenance.scenario_sha256"].as_str()),
        "the same resolved scenario"
    );
    assert_eq!(metrics["provenance"]["seed"], 2);
    assert_eq!(metrics["provenance"]["policy"], "orca-alpha");
    assert!(metrics["provenance"]["command"]
        .as_str()
        .is_some_and(|c| c.contains("--case")));
    assert!(run_dir.join("recording.mcap").exists());
    assert!(run_dir.join("report.html").exists());

    // An unknown key and a changed sweep file are bad input (exit 2) naming the fix.
    let o = swarm(&[
        "run".as_ref(),
        "--case".as_ref(),
        "ce|0.1|nope|-|2".as_ref(),
        "--sweep".as_ref(),
        sweep_dir.as_os_str(),
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains("no case `ce|0.1|nope|-|2`") && err.contains("results.csv"),
        "{err}"
    );
    std::fs::write(&file, text(41)).expect("edit");
    let o = swarm(&[
        "run".as_ref(),
        "--case".as_ref(),
        key.as_ref(),
        "--sweep".as_ref(),
        sweep_dir.as_os_str(),
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("changed since"), "{err}");
}
