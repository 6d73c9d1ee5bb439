//! k-bend paths end to end: on the two-wall zigzag (no one-bend path for any drone) the
//! shipped `max_bends = 2` brings every drone to the goal without obstacle contact, and the
//! same scenario with `max_bends = 1` reports NoPath for every drone on every tick.
use crate::common;

use common::*;

#[test]
fn zigzag_flies_with_two_bends_and_reports_no_path_with_one() {
    let _shared = common::run_shared();
    let tmp = tempfile::tempdir().unwrap();
    let path = scenario("zigzag.toml");
    let two = run_swarm(&[path.to_str().unwrap()], &tmp.path().join("two"));
    let drones = two["drones"].as_u64().unwrap();
    assert!(drones >= 4, "{two}");
    assert_eq!(two["arrived"].as_u64(), Some(drones), "{two}");
    assert_eq!(two["collisions_drone_obstacle"].as_u64(), Some(0), "{two}");
    assert_eq!(two["no_path_commands"].as_u64(), Some(0), "{two}");

    let text = std::fs::read_to_string(&path).unwrap();
    assert!(
        text.contains("\nmax_bends = 2\n"),
        "zigzag.toml sets max_bends = 2"
    );
    let one = tmp.path().join("zigzag-one-bend.toml");
    std::fs::write(&one, text.replace("\nmax_bends = 2\n", "\nmax_bends = 1\n")).unwrap();
    let ticks = 15u64;
    let m = run_swarm(
        &[
            one.to_str().unwrap(),
            "--max-ticks",
            &ticks.to_string(),
            "--in-process",
        ],
        &tmp.path().join("one"),
    );
    assert_eq!(m["arrived"].as_u64(), Some(0), "{m}");
    // Every drone, every tick: no one-bend path exists anywhere in the start region.
    assert_eq!(m["no_path_commands"].as_u64(), Some(drones * ticks), "{m}");
    assert_eq!(m["collisions_drone_obstacle"].as_u64(), Some(0), "{m}");
}
