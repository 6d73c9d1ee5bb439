//! `swarm bench` end to end, small: it flies every case multi-process and in-process, writes
//! `bench.md` and `bench.json` with one row per case, the multi-process flights match their
//! in-process twins, and `--realtime-hz` counts misses. No timing is asserted.
use crate::common;

use std::path::Path;
use std::process::Stdio;
use std::time::Duration;

use common::*;
use serde_json::Value;

fn bench(args: &[&str], out: &Path) -> Vec<Value> {
    let child = swarm()
        .arg("bench")
        .args(args)
        .arg("--out")
        .arg(out)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let done = wait_bounded(child, Duration::from_secs(300), "swarm bench");
    assert!(
        done.status.success(),
        "swarm bench {args:?} failed: {}",
        String::from_utf8_lossy(&done.stderr)
    );
    let table = std::fs::read_to_string(out.join("bench.md")).unwrap();
    let rows = read_json(&out.join("bench.json"));
    assert!(
        rows["provenance"]["code"]["commit"].is_string(),
        "bench.json names the code: {rows}"
    );
    let rows = rows["rows"]
        .as_array()
        .expect("bench.json has a list of rows")
        .clone();
    // Header, separator, one line per case, each naming its row's case.
    assert_eq!(table.lines().count(), 2 + rows.len(), "{table}");
    assert!(table.lines().next().unwrap().contains("overhead ratio"));
    for (line, r) in table.lines().skip(2).zip(&rows) {
        let case = format!(
            "| {} | {} | {} |",
            r["policy"].as_str().unwrap(),
            r["wake_yield_us"],
            r["agents"]
        );
        assert!(line.starts_with(&case), "{line} is not {case}");
    }
    rows
}

/// The metrics of a case's run folder (`swarm bench` names them
/// `POLICY<µs>-N-y<wake>-multi` and `…-in`).
fn case_metrics(out: &Path, policy: &str, agents: u64, tag: &str) -> Value {
    read_json(&out.join(format!("{policy}0-{agents}-y0-{tag}/metrics.json")))
}

/// (tick, misses) of every row of a run folder's ticks.csv.
fn tick_misses(dir: &Path) -> Vec<(u64, u64)> {
    let text = std::fs::read_to_string(dir.join("ticks.csv")).expect("ticks.csv");
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().expect("header").split(',').collect();
    let col = |name: &str| header.iter().position(|c| *c == name).expect(name);
    let (tick, misses) = (col("tick"), col("misses"));
    lines
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            (f[tick].parse().unwrap(), f[misses].parse().unwrap())
        })
        .collect()
}

fn assert_close(a: f64, b: f64, what: &str) {
    assert!(
        (a - b).abs() <= 1e-9 * a.abs().max(b.abs()),
        "{what}: {a} vs {b}"
    );
}

/// A row against the two run folders it was measured from: `policy` (the scenario's policy
/// name) flew `agents` drones for `ticks` ticks in both; the row's counts are the
/// multi-process run's, its percentiles the runs' tick latencies, and its derived figures
/// follow from its measured ones.
fn assert_row_is_its_runs(out: &Path, r: &Value, policy: &str, agents: u64, ticks: u64) {
    assert_eq!(r["agents"], agents, "{r}");
    assert_eq!(r["wake_yield_us"], 0, "the default wake-up: {r}");
    let multi = case_metrics(out, policy, agents, "multi");
    let inproc = case_metrics(out, policy, agents, "in");
    for m in [&multi, &inproc] {
        assert_eq!(m["drones"], agents, "{m}");
        assert_eq!(m["ticks"], ticks, "{m}");
        assert_eq!(m["provenance"]["policy"], policy, "{m}");
        // The goal is out of reach and the space open.
        assert_eq!(m["arrived"], 0, "{m}");
        assert_eq!(m["collisions_drone_drone"], 0, "{m}");
    }
    assert_eq!(inproc["deadline_misses"], 0, "the twin is lockstep");
    assert_eq!(r["deadline_misses"], multi["deadline_misses"], "{r}");
    assert_eq!(r["lost_agents"], multi["lost_agents"], "{r}");
    assert_eq!(
        r["digests_equal"],
        multi["digest"] == inproc["digest"],
        "{r}"
    );
    let per_tick = tick_misses(&out.join(format!("{policy}0-{agents}-y0-multi")));
    let listed: Vec<u64> = per_tick.iter().map(|&(t, _)| t).collect();
    assert_eq!(listed, (0..ticks).collect::<Vec<_>>(), "ticks.csv");
    let misses: u64 = per_tick.iter().map(|&(_, m)| m).sum();
    assert_eq!(r["deadline_misses"], misses, "ticks.csv's misses: {r}");
    let with_misses = per_tick.iter().filter(|&&(_, m)| m > 0).count() as u64;
    assert_eq!(r["ticks_with_misses"], with_misses, "{r}");
    let f = |v: &Value, k: &str| v[k].as_f64().unwrap_or_else(|| panic!("{k}: {v}"));
    let tick = |m: &Value, q: &str| f(&m["latency_us"]["tick"], q) / 1000.0;
    assert_close(f(r, "tick_p50_ms"), tick(&multi, "p50"), "tick p50");
    assert_close(f(r, "tick_p99_ms"), tick(&multi, "p99"), "tick p99");
    assert_close(
        f(r, "inproc_tick_p50_ms"),
        tick(&inproc, "p50"),
        "in-process p50",
    );
    assert_close(
        f(r, "overhead_ratio"),
        f(r, "inproc_ticks_per_s") / f(r, "ticks_per_s"),
        "overhead ratio",
    );
    assert_close(
        f(r, "transport_us_per_agent"),
        (f(r, "tick_p50_ms") - f(r, "inproc_tick_p50_ms")) * 1000.0 / agents as f64,
        "transport per agent",
    );
}

#[test]
fn bench_writes_one_row_per_case_and_every_flight_matches_its_twin() {
    let _shared = common::run_shared();
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("bench");
    let rows = bench(
        &[
            "--agents",
            "1,4",
            "--ticks",
            "30",
            "--policies",
            "fixed-compute:0,orca-alpha",
        ],
        &out,
    );
    assert_eq!(rows.len(), 4, "2 policies × 2 sizes");
    let mut cases: Vec<(String, u64)> = rows
        .iter()
        .map(|r| {
            (
                r["policy"].as_str().unwrap().to_string(),
                r["agents"].as_u64().unwrap(),
            )
        })
        .collect();
    cases.sort();
    assert_eq!(
        cases,
        vec![
            ("fixed 0 µs".to_string(), 1),
            ("fixed 0 µs".to_string(), 4),
            ("orca-alpha".to_string(), 1),
            ("orca-alpha".to_string(), 4),
        ]
    );
    for r in &rows {
        assert_eq!(r["digests_equal"], true, "multi-process = in-process: {r}");
        assert_eq!(r["lost_agents"], 0, "{r}");
        assert_eq!(r["deadline_misses"], 0, "lockstep never misses: {r}");
        assert!(r["ticks_per_s"].as_f64().unwrap() > 0.0, "{r}");
        assert!(r["inproc_ticks_per_s"].as_f64().unwrap() > 0.0, "{r}");
        assert!(r["tick_p50_ms"].as_f64().unwrap() <= r["tick_p99_ms"].as_f64().unwrap());
        let policy = match r["policy"].as_str().unwrap() {
            "fixed 0 µs" => "fixed-compute",
            other => other,
        };
        assert_row_is_its_runs(&out, r, policy, r["agents"].as_u64().unwrap(), 30);
    }
    // Every case left its run folders beside the table, and nothing behind in the system.
    let folders = std::fs::read_dir(&out)
        .unwrap()
        .flatten()
        .filter(|e| e.path().join("metrics.json").exists())
        .count();
    assert_eq!(
        folders, 8,
        "one multi-process and one in-process folder per case"
    );
    let mut multi = 0;
    for e in std::fs::read_dir(&out).unwrap().flatten() {
        if e.path().join("pids.json").exists() {
            assert_nothing_left(&e.path());
            multi += 1;
        }
    }
    assert_eq!(multi, 4, "every multi-process case was checked");
}

#[test]
fn realtime_bench_counts_misses_per_tick() {
    let _shared = common::run_shared();
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("bench");
    let rows = bench(
        &[
            "--agents",
            "2",
            "--ticks",
            "40",
            "--policies",
            "fixed-compute:0",
            "--realtime-hz",
            "100",
        ],
        &out,
    );
    assert_eq!(rows.len(), 1);
    let r = &rows[0];
    assert_eq!(r["policy"], "fixed 0 µs", "{r}");
    assert_row_is_its_runs(&out, r, "fixed-compute", 2, 40);
    let misses = r["deadline_misses"].as_u64().unwrap();
    let ticks = r["ticks_with_misses"].as_u64().unwrap();
    // A tick with a miss has between one and two (drones) of them.
    assert!(ticks <= 40 && misses >= ticks && misses <= 2 * ticks, "{r}");
    assert!(r["host_stalls"].is_u64() && r["host_max_gap_ms"].as_f64().unwrap() >= 1.0);
    // Every miss is classified, host or emulator.
    let (host, emulator) = (
        r["misses_host"].as_u64().unwrap(),
        r["misses_emulator"].as_u64().unwrap(),
    );
    assert_eq!(host + emulator, misses, "{r}");
    assert!(r["misses_host_steal"].as_u64().unwrap() <= host, "{r}");
    assert!(r["emulator_miss_ticks"].as_array().unwrap().len() as u64 <= emulator);
    // The world's pacing thread tried each realtime priority (applied or refused).
    let p = r["realtime_priorities"].as_object().unwrap();
    for k in ["sched_fifo", "cpu_affinity", "mlockall"] {
        let v = p.get(k).and_then(|v| v.as_str()).unwrap_or("");
        assert!(
            v.starts_with("applied") || v.starts_with("refused ("),
            "{k}: {p:?}"
        );
    }
    assert_eq!(p.len(), 3, "{p:?}");
    // The realtime run really ran on the clock: 40 ticks at 100 Hz.
    let multi = std::fs::read_dir(&out)
        .unwrap()
        .flatten()
        .find(|e| e.file_name().to_string_lossy().ends_with("-multi"))
        .expect("the multi-process run folder");
    let info = read_json(&multi.path().join("supervision.json"));
    assert_eq!(info["realtime_hz"], 100.0, "{info}");
    // What the probe saw is kept beside the run: its gaps (the counted stalls among them)
    // and the steal counter's rises, each an ordered interval.
    let probe = read_json(&multi.path().join("probe.json"));
    assert_eq!(probe["stalls"], r["host_stalls"], "{probe}");
    let windows = probe["windows"].as_array().expect("windows");
    assert!(windows.len() as u64 >= r["host_stalls"].as_u64().unwrap());
    for w in windows
        .iter()
        .chain(probe["steal_rises"].as_array().expect("steal rises"))
    {
        assert!(
            w["start_ns"].as_u64().unwrap() < w["end_ns"].as_u64().unwrap(),
            "{w}"
        );
    }
    // Every miss tick is listed with its class, and the classes add up to the row's counts.
    let listed = probe["miss_ticks"].as_array().expect("miss ticks");
    assert_eq!(listed.len() as u64, ticks, "{probe}");
    let from_probe: Vec<(u64, u64)> = listed
        .iter()
        .map(|t| (t["tick"].as_u64().unwrap(), t["misses"].as_u64().unwrap()))
        .collect();
    let from_csv: Vec<(u64, u64)> = tick_misses(&multi.path())
        .into_iter()
        .filter(|&(_, m)| m > 0)
        .collect();
    assert_eq!(
        from_probe, from_csv,
        "the probe's miss ticks are ticks.csv's"
    );
    let emulator_ticks: Vec<u64> = listed
        .iter()
        .filter(|t| t["class"] == "emulator")
        .map(|t| t["tick"].as_u64().unwrap())
        .take(32)
        .collect();
    assert_eq!(
        r["emulator_miss_ticks"],
        serde_json::json!(emulator_ticks),
        "{r}"
    );
    let sum = |pred: &dyn Fn(&str) -> bool| -> u64 {
        listed
            .iter()
            .filter(|t| pred(t["class"].as_str().unwrap()))
            .map(|t| t["misses"].as_u64().unwrap())
            .sum()
    };
    assert_eq!(sum(&|c| c.starts_with("host")), host, "{probe}");
    assert_eq!(sum(&|c| c == "emulator"), emulator, "{probe}");
    assert_eq!(
        sum(&|c| c == "host (steal)"),
        r["misses_host_steal"].as_u64().unwrap()
    );
    let bad = swarm()
        .args(["bench", "--agents", "1", "--realtime-hz", "0", "--out"])
        .arg(tmp.path().join("bad"))
        .output()
        .unwrap();
    assert!(!bad.status.success());
    assert!(
        String::from_utf8_lossy(&bad.stderr).contains("--realtime-hz must be a positive"),
        "{}",
        String::from_utf8_lossy(&bad.stderr)
    );
}
