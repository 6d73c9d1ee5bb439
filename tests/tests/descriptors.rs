//! The world's descriptors per agent while flying: counted by the world itself in
//! `/proc/self/fd` once every drone's map was left (its log line `descriptors while
//! flying`), at two swarm sizes, so the per-agent slope is what is bounded, not a total that
//! depends on the run-wide services.
use crate::common;

use common::*;

/// 14 per agent, with every drone in its own domain (docs/performance.md, *Transport:
/// descriptors and wake-ups*): the five services' dynamic configs, the frame
/// segment and its pool, the two connections, the wake listener's socket and bit set, and
/// the three files of the world's node in the drone's folder. Static files (service
/// configs, port tags, node details) are kept in memory, not open (`drone::lean_static`).
/// A built-in agent on the tick board has no tick listener the world's notifier would
/// connect to, and the board keeps no descriptor.
const MAX_PER_AGENT: f64 = 14.0;

/// The `fds=` of the world log's `descriptors while flying` line.
fn flying_descriptors(out: &std::path::Path) -> u64 {
    let log = std::fs::read_to_string(out.join("logs").join("world.log"))
        .unwrap_or_else(|e| panic!("read world.log: {e}\n{}", logs_of(out)));
    let line = log
        .lines()
        .find(|l| l.contains("descriptors while flying"))
        .unwrap_or_else(|| panic!("no descriptor line in world.log:\n{log}"));
    // The log may be coloured: drop the escape sequences (ESC '[' … 'm').
    let mut plain = String::new();
    let mut in_escape = false;
    for c in line.chars() {
        match c {
            '\u{1b}' => in_escape = true,
            'm' if in_escape => in_escape = false,
            _ if in_escape => {}
            _ => plain.push(c),
        }
    }
    let value = plain
        .split("fds=")
        .nth(1)
        .and_then(|rest| rest.split(|c: char| !c.is_ascii_digit()).next())
        .and_then(|v| v.parse().ok());
    value.unwrap_or_else(|| panic!("no fds= in {line:?}"))
}

#[test]
fn world_descriptors_per_agent_stay_within_fourteen() {
    let _shared = common::run_shared();
    let tmp = tempfile::tempdir().unwrap();
    let mut counts = Vec::new();
    for n in [8u64, 16] {
        let out = tmp.path().join(format!("n{n}"));
        let agents = n.to_string();
        let m = run_swarm(
            &["--agents", &agents, "--max-ticks", "30", "--no-record"],
            &out,
        );
        assert_eq!(m["lost_agents"], 0, "{m}");
        counts.push((n, flying_descriptors(&out)));
    }
    let (n0, fds0) = counts[0];
    let (n1, fds1) = counts[1];
    let slope = (fds1 as f64 - fds0 as f64) / (n1 - n0) as f64;
    // More agents must cost descriptors (a broken count would show none).
    assert!(slope > 0.0, "descriptor counts {counts:?}");
    assert!(
        slope <= MAX_PER_AGENT,
        "the world holds {slope:.1} descriptors per agent (counts {counts:?}), more than {MAX_PER_AGENT}"
    );
}
