//! `swarm bench` end to end, small: it flies every case multi-process and in-process, writes
//! `bench.md` and `bench.json` with one row per case, the multi-process flights match their
//! in-process twins, and `--realtime-hz` counts misses. No timing is asserted.
use crate::common;

use std::process::Stdio;
use std::time::Duration;

use common::*;

fn bench(args: &[&str], out: &std::path::Path) -> Vec<serde_json::Value> {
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
    // Header, separator, one line per case.
    assert_eq!(table.lines().count(), 2 + rows.len(), "{table}");
    assert!(table.lines().next().unwrap().contains("overhead ratio"));
    rows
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
