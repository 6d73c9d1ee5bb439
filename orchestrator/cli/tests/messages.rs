//! What the CLI says about bad input and about itself: a misspelt policy or scenario key
//! gets the closest known one, and `swarm` names itself `swarm`.
use std::path::Path;
use std::process::{Command, Output};

fn swarm(args: &[&str]) -> Output {
    run(Command::new(env!("CARGO_BIN_EXE_swarm")), args)
}

fn run(mut cmd: Command, args: &[&str]) -> Output {
    cmd.args(args).output().expect("run the binary")
}

fn text(bytes: &[u8]) -> String {
    String::from_utf8_lossy(bytes).into_owned()
}

#[test]
fn a_misspelt_policy_gets_the_closest_name() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let out = tmp.path().join("run");
    let o = swarm(&[
        "run",
        "--policy",
        "orca-alfa",
        "--quiet",
        "--out",
        out.to_str().unwrap(),
    ]);
    let err = text(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "bad input: {err}");
    assert!(
        err.starts_with(
            "swarm: error: --policy orca-alfa: unknown policy; did you mean `orca-alpha`? choose one of: bvc,"
        ),
        "{err}"
    );
    assert!(!out.join("run.json").exists(), "no run started");
}

#[test]
fn a_misspelt_table_is_an_unknown_key_at_the_top_level() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let file = tmp.path().join("forrest.toml");
    let default = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/open.toml");
    let base = std::fs::read_to_string(&default).expect("scenarios/open.toml");
    std::fs::write(&file, format!("{base}\n[forrest]\ndensity = 0.1\n")).expect("write");
    let o = swarm(&["validate", file.to_str().unwrap()]);
    let err = text(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains(&format!("{}:", file.display())),
        "names the file: {err}"
    );
    assert!(
        err.contains("unknown key `forrest` at the top level"),
        "{err}"
    );
    assert!(err.contains("did you mean `forest`?"), "{err}");
}

#[test]
fn swarm_is_swarm_under_any_file_name() {
    let o = swarm(&["--version"]);
    assert_eq!(
        text(&o.stdout),
        format!("swarm {}\n", env!("CARGO_PKG_VERSION"))
    );
    // `entry` is the `swarm` command whatever its file is called (the test package builds
    // it as `swarm-e2e-cli`); a user's binary on `main_with` goes by its file, tested on
    // examples/rust-policy's `my-swarm`.
    let tmp = tempfile::tempdir().expect("tempdir");
    let link = tmp.path().join("other-name");
    std::os::unix::fs::symlink(env!("CARGO_BIN_EXE_swarm"), &link).expect("symlink");
    let o = run(Command::new(&link), &["validate", "/nonexistent.toml"]);
    let err = text(&o.stderr);
    assert!(err.starts_with("swarm: error: /nonexistent.toml"), "{err}");
}

#[test]
fn a_range_below_the_bound_is_warned_in_validate_and_run() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let file = tmp.path().join("short-range.toml");
    let open = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/open.toml");
    let base = std::fs::read_to_string(&open).expect("scenarios/open.toml");
    // r_min 0.5 + 2 · 2 m/s · 0.1 s = 0.9 m.
    let short = base
        .replace("sensing_range_m = 10.0", "sensing_range_m = 0.55")
        .replace("name = \"orca-alpha\"", "name = \"bvc\"");
    assert_ne!(short, base);
    std::fs::write(&file, &short).expect("write");
    let o = swarm(&["validate", file.to_str().unwrap()]);
    let err = text(&o.stderr);
    assert_eq!(o.status.code(), Some(0), "a warning, not an error: {err}");
    assert!(err.contains("warning: sensing_range_m = 0.550 m"), "{err}");
    assert!(err.contains("0.900 m"), "names the bound: {err}");
    assert!(err.contains("its guarantee does not hold"), "{err}");
    let out = tmp.path().join("run");
    let o = swarm(&[
        "run",
        file.to_str().unwrap(),
        "--in-process",
        "--max-ticks",
        "2",
        "--quiet",
        "--no-report",
        "--allow-lost-agents",
        "--out",
        out.to_str().unwrap(),
    ]);
    let err = text(&o.stderr);
    assert!(err.contains("warning: sensing_range_m = 0.550 m"), "{err}");
    // The shipped file keeps the bound: no warning.
    let o = swarm(&["validate", open.to_str().unwrap()]);
    assert!(!text(&o.stderr).contains("warning"), "{}", text(&o.stderr));
}
