//! Per-tick latency profiling end to end: a multi-process run reports every stage
//! (transport out, compute, transport back, world step, tick) with ordered percentiles, the
//! in-process twin reports the same `tick` and `compute` fields, ticks.csv has one row per
//! tick, and profiling never changes the flight (same digest in both modes).
use crate::common;

use common::*;

fn stage<'a>(m: &'a serde_json::Value, name: &str) -> &'a serde_json::Value {
    let s = &m["latency_us"][name];
    assert!(
        s.is_object(),
        "latency_us.{name} missing in {}",
        m["latency_us"]
    );
    s
}

fn assert_ordered(s: &serde_json::Value, name: &str) {
    let q: Vec<f64> = ["p50", "p90", "p99", "p999", "max"]
        .iter()
        .map(|k| s[*k].as_f64().unwrap())
        .collect();
    assert!(
        q.windows(2).all(|w| w[0] <= w[1]),
        "{name}: percentiles not ordered: {q:?}"
    );
    assert!(q[0] > 0.0, "{name}: zero median");
}

#[test]
fn every_stage_is_profiled_and_both_modes_compare_field_by_field() {
    let _shared = common::run_shared();
    let tmp = tempfile::tempdir().unwrap();
    let s = scenario("open.toml");
    let s = s.to_str().unwrap();
    let args = [
        s,
        "--agents",
        "6",
        "--max-ticks",
        "60",
        "--policy",
        "straight",
    ];
    let multi = run_swarm(&args, &tmp.path().join("multi"));
    let mut single_args = args.to_vec();
    single_args.push("--in-process");
    let single = run_swarm(&single_args, &tmp.path().join("single"));
    for name in [
        "transport_out",
        "compute",
        "transport_back",
        "world_step",
        "tick",
    ] {
        let st = stage(&multi, name);
        assert_ordered(st, name);
    }
    for name in ["compute", "world_step", "tick"] {
        assert_ordered(stage(&single, name), name);
    }
    let ticks = multi["ticks"].as_u64().unwrap();
    assert_eq!(
        stage(&multi, "tick")["count"].as_u64(),
        Some(ticks),
        "one tick sample per tick"
    );
    assert_eq!(
        multi["digest"], single["digest"],
        "the profiled multi-process run flew otherwise than its in-process twin"
    );
    assert_eq!(multi["deadline_misses"], 0);
    let per_drone = multi["latency_per_drone_us"].as_array().unwrap();
    assert_eq!(per_drone.len(), 6, "one latency summary per drone");
    let csv = std::fs::read_to_string(tmp.path().join("multi/ticks.csv")).unwrap();
    let mut lines = csv.lines();
    assert!(lines
        .next()
        .unwrap()
        .starts_with("tick,makespan_us,slowest_drone"));
    assert_eq!(lines.count() as u64, ticks, "ticks.csv: one row per tick");
    assert_nothing_left(&tmp.path().join("multi"));
}
