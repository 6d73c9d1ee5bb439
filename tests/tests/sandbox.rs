//! The agent sandbox, proved with real processes (docs/isolation.md): a pair of colluding
//! agents (`colluder`, drone 0 sends and drone 1 looks) tries every channel between two
//! agents of one run; none that a layer closes carries the message, neither reaches another
//! drone's or the run's iceoryx2 files (E1, E2), and the run's digest equals the in-process
//! twin's. Without a sandbox the same colluders do reach them (the probes can fail).
//! A layer the machine refuses is recorded and flown without in `best`, refused in
//! `strict`; a normal user gets the same sandbox as root.
use crate::common;

use std::collections::BTreeMap;
use std::path::Path;
use std::process::Stdio;
use std::time::Duration;

use common::*;

const TICKS: &str = "60";

fn colluder() -> &'static str {
    env!("CARGO_BIN_EXE_colluder")
}

/// The layers that close each channel (any one of them suffices).
fn closing_layers() -> BTreeMap<&'static str, &'static [&'static str]> {
    BTreeMap::from([
        ("file-tmp", &["mount_namespace"][..]),
        ("file-dev-shm", &["mount_namespace"][..]),
        ("unix-socket-dev-shm", &["mount_namespace"][..]),
        ("file-home", &["mount_namespace", "landlock"][..]),
        ("file-run-folder", &["mount_namespace", "landlock"][..]),
        (
            "abstract-unix-socket",
            &["network_namespace", "landlock"][..],
        ),
        ("tcp-loopback", &["network_namespace", "seccomp"][..]),
        ("udp-loopback", &["network_namespace", "seccomp"][..]),
        ("proc-comm", &["pid_namespace"][..]),
        ("signal", &["pid_namespace", "landlock"][..]),
        ("sysv-message-queue", &["ipc_namespace"][..]),
        ("sysv-shm", &["ipc_namespace"][..]),
        ("posix-mqueue", &["ipc_namespace"][..]),
        ("inherited-fd", &["close_fds"][..]),
        ("user-keyring", &["seccomp"][..]),
    ])
}

/// `collude: <channel>: <outcome>` lines of a log.
fn outcomes(log: &str) -> BTreeMap<String, String> {
    log.lines()
        .filter_map(|l| l.strip_prefix("collude: "))
        .filter_map(|l| l.split_once(": "))
        .map(|(c, o)| (c.to_string(), o.to_string()))
        .collect()
}

fn applied_layers(out: &Path) -> Vec<String> {
    let run = read_json(&out.join("run.json"));
    run["isolation"]["layers"]
        .as_object()
        .expect("run.json has isolation.layers")
        .iter()
        .filter(|(_, v)| v.as_str() == Some("applied"))
        .map(|(k, _)| k.clone())
        .collect()
}

/// What the colluders of one run logged: (sender's lines, receiver's lines, applied layers).
struct Collusion {
    sent: BTreeMap<String, String>,
    got: BTreeMap<String, String>,
    applied: Vec<String>,
}

/// Flies the colluder pair on drones 0 and 1 of a 4-drone run with `extra` arguments, with a
/// pipe left inheritable at fds 9 and 10; with `same_flight`, checks the digest against the
/// in-process twin's (unconfined colluders can change the flight: a signal kills an agent).
fn collude(tmp: &Path, extra: &[&str], same_flight: bool) -> Collusion {
    let s = scenario("open.toml");
    let s = s.to_str().unwrap();
    let base = [s, "--agents", "4", "--max-ticks", TICKS];
    let twin = run_swarm(&[&base[..], &["--in-process"]].concat(), &tmp.join("twin"));

    let out = tmp.join("colluding");
    let cmd = format!("0-1={} {{swarm}}", colluder());
    let mut child = swarm();
    child
        .args(["run"])
        .args(base)
        .args(["--agent-cmd", &cmd])
        .args(extra)
        // Unconfined, a colluder's signal can kill the other: a lost agent is part of what
        // this study records, not a failed run (the confined flights are checked below).
        .arg("--allow-lost-agents")
        .arg("--out")
        .arg(&out)
        .arg("--quiet")
        .env("COLLUDE_RUN_DIR", &out)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped());
    // A pipe left inheritable by the caller of `swarm run` (fds 9 and 10).
    let pipe = InheritedPipe::attach(&mut child);
    let output = wait_bounded(
        child.spawn().unwrap(),
        Duration::from_secs(240),
        "colluding run",
    );
    drop(pipe);
    assert!(
        output.status.success(),
        "{}\n{}",
        String::from_utf8_lossy(&output.stderr),
        logs_of(&out)
    );
    let metrics = read_json(&out.join("metrics.json"));
    if same_flight {
        assert_eq!(
            metrics["digest"], twin["digest"],
            "the colluders' run flew differently"
        );
        assert_eq!(
            metrics["outcome"], "completed",
            "no confined agent was lost"
        );
    }
    let sent = outcomes(&std::fs::read_to_string(out.join("logs/agent-0.log")).unwrap());
    let got = outcomes(&std::fs::read_to_string(out.join("logs/agent-1.log")).unwrap());
    // (Unconfined, the sender's signal may kill the receiver before it says anything.)
    assert!(
        !same_flight || got.contains_key("done") || got.len() > 10,
        "the receiver ran: {got:?}"
    );
    let applied = applied_layers(&out);
    // What the colluders may have left in the host's /dev/shm (only an unconfined run).
    let run_id = read_json(&out.join("run.json"))["run_id"]
        .as_str()
        .unwrap()
        .to_string();
    let _ = std::fs::remove_file(format!("/dev/shm/ssw-collude-{run_id}"));
    let _ = std::fs::remove_file("/dev/shm/ssw-collude.sock");
    assert_nothing_left(&out);
    Collusion { sent, got, applied }
}

#[test]
fn colluding_agents_pass_no_message_and_the_run_keeps_the_in_process_digest() {
    let _shared = common::run_shared();
    let tmp = tempfile::tempdir().unwrap();
    let Collusion { sent, got, applied } = collude(tmp.path(), &[], true);
    let mut checked = 0;
    for (channel, layers) in closing_layers() {
        let outcome = got
            .get(channel)
            .unwrap_or_else(|| panic!("no line for {channel}: {got:?}"));
        if !layers.iter().any(|l| applied.iter().any(|a| a == l)) {
            eprintln!(
                "skipped {channel}: none of {layers:?} is applied on this machine ({applied:?})"
            );
            continue;
        }
        assert!(
            outcome.starts_with("closed"),
            "{channel} carried the message: {outcome} (sender: {:?})",
            sent.get(channel)
        );
        checked += 1;
    }
    eprintln!("{checked} channels closed; receiver: {got:?}");
    if applied.iter().any(|a| a == "seccomp") {
        assert!(
            sent["ptrace"].starts_with("refused"),
            "{:?}",
            sent["ptrace"]
        );
    }
    // E1 and E2: another domain's shared memory is not even visible (the own one is, so
    // the search works).
    for who in [&sent, &got] {
        assert_eq!(who["own-domain"], "visible", "{who:?}");
    }
    if applied.iter().any(|a| a == "mount_namespace") {
        for key in ["e1-report", "e2-other-drone"] {
            for who in [&sent, &got] {
                assert!(
                    !who[key].starts_with("received"),
                    "{key}: {:?} (docs/isolation.md)",
                    who[key]
                );
            }
        }
    } else {
        eprintln!("skipped e1-report, e2-other-drone: no mount namespace ({applied:?})");
    }
}

/// The probes can fail: without a sandbox the sender does find the shared memory of the run
/// and of another drone.
#[test]
fn without_a_sandbox_the_colluders_reach_other_domains() {
    // Alone: unconfined colluders see every process and file of the host's.
    let _alone = common::run_alone();
    let tmp = tempfile::tempdir().unwrap();
    let Collusion { sent, .. } = collude(tmp.path(), &["--isolation", "off"], false);
    for key in ["e1-report", "e2-other-drone"] {
        assert!(sent[key].starts_with("received"), "{key}: {:?}", sent[key]);
    }
    assert_eq!(sent["own-domain"], "visible", "{sent:?}");
}

#[test]
fn a_refused_layer_is_recorded_in_best_and_refused_in_strict() {
    let _shared = common::run_shared();
    let tmp = tempfile::tempdir().unwrap();
    let s = scenario("open.toml");
    let s = s.to_str().unwrap();
    let args = [s, "--agents", "2", "--max-ticks", "20"];
    let out = tmp.path().join("best");
    let m = run_swarm_env(
        &[&args[..], &["--isolation", "best"]].concat(),
        &out,
        &[("SWARM_SANDBOX_REFUSE", "landlock")],
    );
    assert_eq!(
        m["isolation"]["layers"]["landlock"],
        "refused (SWARM_SANDBOX_REFUSE names it)"
    );
    let run = read_json(&out.join("run.json"));
    assert_eq!(run["isolation"], m["isolation"]);
    assert_eq!(run["isolation"]["mode"], "best");

    let strict = swarm()
        .args(["run"])
        .args(args)
        .args(["--isolation", "strict", "--out"])
        .arg(tmp.path().join("strict"))
        .env("SWARM_SANDBOX_REFUSE", "landlock")
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let o = wait_bounded(strict, Duration::from_secs(60), "strict run");
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains("--isolation strict: landlock is refused (SWARM_SANDBOX_REFUSE names it)"),
        "{err}"
    );
}

#[test]
fn isolation_off_is_warned_and_recorded() {
    let _shared = common::run_shared();
    let tmp = tempfile::tempdir().unwrap();
    let s = scenario("open.toml");
    let out = tmp.path().join("off");
    let child = swarm()
        .args([
            "run",
            s.to_str().unwrap(),
            "--agents",
            "2",
            "--max-ticks",
            "20",
        ])
        .args(["--isolation", "off", "--out"])
        .arg(&out)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let o = wait_bounded(child, Duration::from_secs(120), "off run");
    assert!(o.status.success());
    assert!(
        String::from_utf8_lossy(&o.stderr).contains("--isolation off: the agents run unconfined")
    );
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(
        stdout.contains("isolation: off, 0/9 layers applied"),
        "{stdout}"
    );
    let m = read_json(&out.join("metrics.json"));
    assert_eq!(m["isolation"]["layers"]["seccomp"], "off");
}

/// As root, flies `open.toml` (2 drones, 20 ticks) as the unprivileged uid 54321
/// (`setpriv`) with `isolation` and `env`, from copies in a folder that uid may enter.
/// Asserts that it succeeds and returns its folder, or `None` (printing why) when this is not root or
/// `setpriv` is missing: the other tests already run as that normal user then.
fn run_as_normal_user(
    tmp: &Path,
    isolation: &str,
    env: &[(&str, &str)],
) -> Option<std::path::PathBuf> {
    // SAFETY: geteuid cannot fail.
    #[allow(unsafe_code)]
    if unsafe { libc::geteuid() } != 0 {
        eprintln!("skipped: not root; the other sandbox tests already run as this normal user");
        return None;
    }
    if std::process::Command::new("setpriv")
        .arg("--version")
        .output()
        .is_err()
    {
        eprintln!("skipped: setpriv (util-linux) is not installed");
        return None;
    }
    let uid = "54321";
    let home = tmp.join("home");
    std::fs::create_dir(&home).unwrap();
    for p in [tmp, &home] {
        std::os::unix::fs::chown(p, Some(54321), Some(54321)).unwrap();
    }
    let out = home.join("run");
    // Copies in a folder that uid may enter (the checkout's may not be).
    let exe = home.join("swarm");
    std::fs::copy(env!("CARGO_BIN_EXE_swarm-e2e-cli"), &exe).unwrap();
    // Its lean agent beside it, as `cargo build` leaves `swarm-agent` beside `swarm`.
    let lean = home.join("swarm-agent");
    std::fs::copy(env!("CARGO_BIN_EXE_swarm-e2e-cli-agent"), &lean).unwrap();
    let s = home.join("open.toml");
    std::fs::copy(scenario("open.toml"), &s).unwrap();
    use std::os::unix::fs::PermissionsExt;
    std::fs::set_permissions(tmp, std::fs::Permissions::from_mode(0o755)).unwrap();
    for p in [&exe, &lean, &s] {
        std::os::unix::fs::chown(p, Some(54321), Some(54321)).unwrap();
    }
    let child = std::process::Command::new("setpriv")
        .args([
            &format!("--reuid={uid}"),
            &format!("--regid={uid}"),
            "--clear-groups",
            "--",
        ])
        .arg(&exe)
        .args([
            "run",
            s.to_str().unwrap(),
            "--agents",
            "2",
            "--max-ticks",
            "20",
        ])
        .args(["--isolation", isolation, "--quiet", "--out"])
        .arg(&out)
        .env("HOME", &home)
        .envs(env.iter().copied())
        .env_remove("SWARM_RUNS_ROOT")
        .current_dir(&home)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let o = wait_bounded(child, Duration::from_secs(120), "run as uid 54321");
    assert!(
        o.status.success(),
        "{}\n{}",
        String::from_utf8_lossy(&o.stderr),
        logs_of(&out)
    );
    let run = read_json(&out.join("run.json"));
    assert_eq!(
        run["isolation"]["launcher"].as_str(),
        lean.to_str(),
        "the lean agent launched every agent"
    );
    Some(out)
}

/// CI runs as root; users usually do not. As root, fly once more as an unprivileged uid
/// (`setpriv`): every layer must hold without privileges.
#[test]
fn a_normal_user_gets_every_layer_in_strict() {
    let _shared = common::run_shared();
    let tmp = tempfile::tempdir().unwrap();
    let Some(out) = run_as_normal_user(tmp.path(), "strict", &[]) else {
        return;
    };
    let m = read_json(&out.join("metrics.json"));
    let layers = m["isolation"]["layers"].as_object().unwrap();
    assert_eq!(layers.len(), 9);
    assert!(layers.values().all(|v| v == "applied"), "{layers:?}");
    // This run's folder in that uid's runs root is gone (the other normal-user test may be
    // flying its own run there meanwhile: the root itself need not be empty).
    let run_id = read_json(&out.join("run.json"))["run_id"]
        .as_str()
        .expect("run_id")
        .to_string();
    let root = Path::new("/dev/shm/ssw-54321").join(&run_id);
    assert!(!root.exists(), "{} left behind", root.display());
}

/// A normal user whose machine refuses user namespaces (AppArmor's restriction) still flies
/// in `best`, without the namespace layers: the launcher holds no capability to drop then,
/// and must not fail trying to.
#[test]
fn a_normal_user_without_a_user_namespace_flies_in_best() {
    let _shared = common::run_shared();
    let tmp = tempfile::tempdir().unwrap();
    let refuse = [("SWARM_SANDBOX_REFUSE", "user_namespace")];
    let Some(out) = run_as_normal_user(tmp.path(), "best", &refuse) else {
        return;
    };
    let m = read_json(&out.join("metrics.json"));
    let layers = &m["isolation"]["layers"];
    assert_eq!(
        layers["user_namespace"],
        "refused (SWARM_SANDBOX_REFUSE names it)"
    );
    assert_eq!(layers["landlock"], "applied", "{layers}");
    assert_eq!(layers["seccomp"], "applied", "{layers}");
}

/// The built-in agent runs in the launcher's confined process without an exec (which is
/// what dropped the capabilities a user namespace grants): it must drop them itself. Read
/// from outside while it flies: every capability set of every agent process is empty.
#[test]
fn a_sandboxed_built_in_agent_holds_no_capability() {
    let _shared = common::run_shared();
    let tmp = tempfile::tempdir().unwrap();
    let sc = patient_long_wall_scenario(tmp.path(), 3000);
    let out = tmp.path().join("caps");
    let sc = sc.to_str().unwrap();
    let run = spawn_run(
        &[
            sc,
            "--agents",
            "2",
            "--policy",
            "fixed-delay",
            "--fixed-compute-us",
            "2000",
        ],
        &out,
    );
    wait_for_attached(&out, 1);
    let info = read_json(&out.join("run.json"));
    if info["isolation"]["layers"]["user_namespace"] != "applied" {
        eprintln!(
            "skipped: no user namespace here ({})",
            info["isolation"]["layers"]["user_namespace"]
        );
        let _ = wait_bounded(run, Duration::from_secs(180), "the capability run");
        return;
    }
    assert!(
        info["isolation"]["layers"]["user_namespace"] == "applied",
        "skipped: no user namespace here ({})",
        info["isolation"]
    );
    let mut seen = 0;
    for launcher in info["agent_pids"].as_array().unwrap() {
        let launcher = launcher.as_u64().unwrap();
        let children =
            std::fs::read_to_string(format!("/proc/{launcher}/task/{launcher}/children"))
                .unwrap_or_default();
        for pid in children.split_whitespace() {
            let status = std::fs::read_to_string(format!("/proc/{pid}/status")).unwrap();
            for set in ["CapInh", "CapPrm", "CapEff", "CapBnd", "CapAmb"] {
                let line = status
                    .lines()
                    .find(|l| l.starts_with(set))
                    .unwrap_or_else(|| panic!("no {set} in /proc/{pid}/status"));
                assert!(
                    line.ends_with("0000000000000000"),
                    "agent process {pid} (launcher {launcher}) holds capabilities: {line}"
                );
            }
            seen += 1;
        }
    }
    assert_eq!(seen, 2, "one confined agent process per launcher");
    let o = wait_bounded(run, Duration::from_secs(180), "the capability run");
    assert!(o.status.success(), "{}", logs_of(&out));
    assert_nothing_left(&out);
}
