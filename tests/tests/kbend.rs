//! k-bend paths end to end: on the two-wall zigzag (no one-bend path for any drone) the
//! shipped `max_bends = 2` brings every drone to the goal without obstacle contact, with both
//! bends on the wire, in the recording and in the world's tightened check, and the same
//! scenario with `max_bends = 1` reports NoPath for every drone on every tick.
use crate::common;

use common::*;
use swarm_world::protocol::Event;

/// What the multi-process zigzag run shows of the second bends: in the recording (commands
/// with two bends whose second bend is a real point past the first) and in the metrics (bend
/// counts, and the tightened check counted from the world's live events).
fn second_bends_are_reported_and_checked(out: &std::path::Path, m: &serde_json::Value) {
    let rec = swarm_runtime::record::read_recording(&out.join("recording.mcap")).unwrap();
    let mut two_bend_commands = 0u64;
    let mut beyond_events = 0u64;
    let mut vi_events = 0u64;
    for t in &rec.ticks {
        for c in t.drones.iter().filter_map(|d| d.command.as_ref()) {
            if c.bend_count == 2 {
                two_bend_commands += 1;
                let s2 = c.later_bends_m[0];
                assert!(s2.iter().all(|x| x.is_finite()), "tick {}: {c:?}", t.tick);
                assert_ne!(s2, c.bend_m, "tick {}: S2 is a point of its own", t.tick);
                assert_eq!(c.later_bends_m[1], [0.0; 3], "unused slots are 0");
            }
            assert!(c.bend_count <= 2, "max_bends = 2: {c:?}");
        }
        for e in &t.events {
            match e {
                Event::TightenedViolation { .. } => beyond_events += 1,
                Event::ConditionViolation { .. } => vi_events += 1,
                _ => {}
            }
        }
    }
    assert!(two_bend_commands > 0, "no command carried two bends");
    let bends = &m["path_bends"];
    assert_eq!(bends["max_bend_count"].as_u64(), Some(2), "{bends}");
    assert_eq!(
        bends["commands_by_bend_count"][2].as_u64(),
        Some(two_bend_commands),
        "{bends}"
    );
    let t = &m["tightened_conditions"];
    let num = |v: &serde_json::Value| v.as_u64().unwrap_or_else(|| panic!("{t}"));
    // The tightened check ran live: the metrics count the world's events, the Section VI
    // violations are part of the tightened ones, and second bends added violations.
    assert_eq!(num(&t["beyond_section_vi"]), beyond_events, "{t}");
    assert_eq!(num(&m["condition_violations"]), vi_events, "{m}");
    assert_eq!(num(&t["violations"]), vi_events + beyond_events, "{t}");
    assert!(
        beyond_events > 0,
        "the zigzag has pairs that miss a second bend: {t}"
    );
    // Every separation loss is classified by the tightened condition, per loss class too.
    let losses = num(&m["collisions_drone_drone"]);
    assert_eq!(
        num(&t["losses_with_violation"]) + num(&t["losses_without_violation"]),
        losses,
        "{t}"
    );
    let class_sum = |k: &str| -> u64 {
        t[k].as_object()
            .unwrap()
            .values()
            .map(|v| v.as_u64().unwrap())
            .sum()
    };
    assert_eq!(
        class_sum("losses_violated_by_class"),
        num(&t["losses_with_violation"])
    );
    assert_eq!(
        class_sum("losses_held_by_class"),
        num(&t["losses_without_violation"])
    );
}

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
    second_bends_are_reported_and_checked(&tmp.path().join("two"), &two);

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
    // NoPath commands report no bend, so nothing is tightened.
    assert_eq!(m["path_bends"]["max_bend_count"].as_u64(), Some(0), "{m}");
    assert_eq!(
        m["tightened_conditions"]["beyond_section_vi"].as_u64(),
        Some(0),
        "{m}"
    );
}
