//! Isolation, proved with real processes: a second agent for a drone that is already flying
//! is refused, and a rogue process that tries to read another drone's frames or map, to
//! publish into its command channel or map, or to listen to its wake-up is refused on all of
//! them; forged wake-ups and the attempts change nothing in the run's digest. These are the
//! iceoryx2 API's checks, the only guard of a run without a sandbox: the run flies
//! `--isolation off` (the flat layout the duplicate and the rogue speak). What a sandbox
//! adds is in `sandbox.rs`; the trust attacks (forged reports, a spoofed ownership check,
//! lurkers) are in `trust.rs`.
use crate::common;

use std::process::Stdio;
use std::time::Duration;

use common::*;

const TICKS: &str = "150";
/// Ticks of 20 ms: some 1.5 s of flight until the drones arrive, so the duplicate and the
/// rogue meet live channels (a sleeping policy does not stretch under load as a spinning
/// one did).
const FIXED_DELAY_US: &str = "20000";

#[test]
fn duplicate_agent_and_rogue_are_refused_and_the_run_is_unaffected() {
    let _shared = common::run_shared();
    let tmp = tempfile::tempdir().unwrap();
    let s = scenario("open.toml");
    let s = s.to_str().unwrap();
    let alone = run_swarm(
        &in_process_twin(&[
            s,
            "--max-ticks",
            TICKS,
            "--policy",
            "fixed-delay",
            "--fixed-compute-us",
            FIXED_DELAY_US,
        ]),
        &tmp.path().join("alone"),
    );

    let out = tmp.path().join("attacked");
    let mut run = spawn_run(
        &[
            s,
            "--max-ticks",
            TICKS,
            "--policy",
            "fixed-delay",
            "--fixed-compute-us",
            FIXED_DELAY_US,
            "--isolation",
            "off",
        ],
        &out,
    );
    let run_id = run_id_of(&out);
    // Drone 0's agent must hold its channels before the duplicate tries them.
    wait_for_attached(&out, 0);

    // Even with a (made-up) token on its stdin, the drone's slots are taken.
    let mut duplicate = swarm()
        .args(["agent", "--run", &run_id, "--id", "0"])
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    {
        use std::io::Write;
        let mut stdin = duplicate.stdin.take().unwrap();
        writeln!(stdin, "{}", "ab".repeat(16)).unwrap();
    }
    let duplicate = wait_bounded(duplicate, Duration::from_secs(60), "duplicate agent");
    let err = String::from_utf8_lossy(&duplicate.stderr);
    assert!(
        !duplicate.status.success(),
        "a second agent for drone 0 must be refused: {err}"
    );
    assert!(
        err.contains("already flying"),
        "clear error expected: {err}"
    );

    let rogue = std::process::Command::new(env!("CARGO_BIN_EXE_rogue-agent"))
        .args([&run_id, "1"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let rogue = wait_bounded(rogue, Duration::from_secs(60), "rogue agent");
    common::assert_still_flying(&mut run, "rogue agent");
    let line = String::from_utf8_lossy(&rogue.stdout);
    let verdict: serde_json::Value =
        serde_json::from_str(line.trim()).unwrap_or_else(|e| panic!("rogue said {line:?}: {e}"));
    assert_eq!(
        verdict["sense_refused"], true,
        "rogue read drone 1's frames: {verdict}"
    );
    assert_eq!(
        verdict["cmd_refused"], true,
        "rogue published as drone 1: {verdict}"
    );
    // Drone 1's map service exists but its one agent slot (node and subscriber) is drone 1's
    // agent's: the rogue can neither read drone 1's map (its start) nor publish a forged one.
    assert_eq!(
        verdict["map_refused"], true,
        "rogue read drone 1's map: {verdict}"
    );
    assert!(
        verdict["map"].as_str().unwrap_or("").contains("ExceedsMax"),
        "drone 1's map service must exist and refuse for lack of slots: {verdict}"
    );
    assert_eq!(
        verdict["map_publish_refused"], true,
        "rogue published a map for drone 1: {verdict}"
    );
    assert_eq!(
        verdict["wake_refused"], true,
        "rogue listened to drone 1's wake-up: {verdict}"
    );
    // The drone's tick wake-up has one notifier, the world's.
    assert_eq!(
        verdict["tick_notify_refused"], true,
        "rogue could notify every agent: {verdict}"
    );
    assert!(
        verdict["tick"]
            .as_str()
            .unwrap_or("")
            .contains("ExceedsMaxSupportedNotifiers"),
        "drone/1/tick must exist and refuse for lack of notifier slots: {verdict}"
    );
    assert!(
        verdict["forged_wakeups"].as_u64().unwrap_or(0) > 0,
        "the rogue could not even forge wake-ups, so the test proves nothing: {verdict}"
    );

    let run = wait_bounded(run, Duration::from_secs(240), "attacked run");
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let attacked = read_json(&out.join("metrics.json"));
    assert_eq!(
        attacked["digest"], alone["digest"],
        "the attack changed the flight"
    );
    assert_eq!(attacked["rejected_commands"], 0);
    assert_nothing_left(&out);
}
