use std::path::Path;

use super::*;
use swarm_runtime::metrics::MetricsAccumulator;
use swarm_runtime::record::synthetic::{synthetic_scenario, synthetic_ticks};
use swarm_runtime::record::{Recorder, RecorderOptions};

const TOML: &str = "# resolved scenario <script>alert(1)</script> & co\nname = \"synthetic-line\"\nseed = 7\n\n[drones]\nstarts_m = [[0.0, -4.0, 2.0]]\n";

/// Writes a complete synthetic run folder into `dir`: recording, metrics, scenario, run.json.
pub(crate) fn synthetic_run(dir: &Path, drones: usize, ticks: u64) {
    let sc = synthetic_scenario(drones);
    let records = synthetic_ticks(&sc, ticks);
    let mut rec = Recorder::create_with_options(
        &dir.join(RECORDING_FILE),
        &sc,
        "20250101-120000-synthetic",
        RecorderOptions::default(),
    )
    .unwrap();
    let mut acc = MetricsAccumulator::new(&sc);
    for r in &records {
        rec.write_tick(r).unwrap();
        acc.absorb(r);
        if r.tick == 12 {
            rec.write_event(
                r.tick,
                r.sim_time_s,
                "fault.stall",
                &serde_json::json!({ "drone": 2, "ticks": 15 }),
            )
            .unwrap();
        }
        if r.tick == 60 {
            rec.write_event(
                r.tick,
                r.sim_time_s,
                "fault.kill",
                &serde_json::json!({ "drone": 1, "signal": "SIGKILL" }),
            )
            .unwrap();
        }
    }
    rec.finish().unwrap();
    let m = acc.finish();
    std::fs::write(
        dir.join("metrics.json"),
        serde_json::to_vec_pretty(&m).unwrap(),
    )
    .unwrap();
    std::fs::write(dir.join("scenario.toml"), TOML).unwrap();
    std::fs::write(
        dir.join("run.json"),
        serde_json::to_vec_pretty(&serde_json::json!({
            "run_id": "20250101-120000-synthetic",
            "mode": "in-process",
            "command": "swarm run scenarios/synthetic.toml",
            "started_unix_s": 1735732800,
        }))
        .unwrap(),
    )
    .unwrap();
}

fn assert_self_contained(html: &str) {
    assert!(html.starts_with("<!DOCTYPE html>"));
    assert!(html.contains("<svg"), "no inline SVG");
    assert!(!html.contains("http://"), "network reference");
    assert!(!html.contains("https://"), "network reference");
    assert!(!html.contains("<script"), "script");
    assert!(!html.contains("<link"), "external resource");
    assert!(!html.contains("@import"), "external CSS");
    assert!(!html.contains("url("), "external CSS resource");
}

#[test]
fn report_is_self_contained_and_complete() {
    let dir = tempfile::tempdir().unwrap();
    synthetic_run(dir.path(), 6, 260);
    let path = write_report(dir.path()).unwrap();
    assert_eq!(path, dir.path().join(REPORT_FILE));
    let html = std::fs::read_to_string(&path).unwrap();
    assert_self_contained(&html);
    assert!(html.contains("synthetic-line"));
    assert!(html.contains("run 20250101-120000-synthetic"));
    assert!(html.contains("arrived"));
    assert!(html.contains("From above (x–y)"));
    assert!(html.contains("From the side (x–z)"));
    assert!(
        html.contains("r_min = 0.5 m"),
        "r_min line in the separation plot"
    );
    assert!(html.contains("fault.stall"));
    assert!(html.contains("compute"));
    // The TOML is escaped, not injected.
    assert!(html.contains("&lt;script&gt;alert(1)&lt;/script&gt; &amp; co"));
    // Six SVGs: two views, separation, arrivals, latency, timeline.
    assert_eq!(html.matches("<svg").count(), 6, "{}", html.len());
}

#[test]
fn report_without_timings_says_not_profiled() {
    let dir = tempfile::tempdir().unwrap();
    let sc = synthetic_scenario(3);
    let mut records = synthetic_ticks(&sc, 40);
    for r in &mut records {
        r.world_step_ns = 0;
        r.makespan_ns = 0;
        for d in &mut r.drones {
            d.timestamps_ns = [0; 4];
        }
    }
    swarm_runtime::record::tests::write_recording(
        &dir.path().join(RECORDING_FILE),
        &sc,
        &records,
        RecorderOptions {
            per_drone_topics: false,
            scene: false,
        },
    );
    let html = render_report(dir.path()).unwrap();
    assert_self_contained(&html);
    assert!(html.contains("Not profiled"));
    assert!(html.contains("metrics.json is missing"));
}

#[test]
fn report_from_metrics_only() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(
        dir.path().join("metrics.json"),
        r#"{"drones": 4, "ticks": 10, "arrived": 4, "collisions_drone_drone": 0, "collisions_drone_obstacle": 0,
            "min_separation_m": null, "digest": "abc123", "latency_us": {}}"#,
    )
    .unwrap();
    let html = render_report(dir.path()).unwrap();
    assert!(html.contains("No recording"));
    assert!(html.contains("4/4"));
    assert!(html.contains("— (no pair)"));
    assert!(!html.contains("http"));
}

#[test]
fn report_of_a_cut_recording_says_so() {
    let dir = tempfile::tempdir().unwrap();
    synthetic_run(dir.path(), 4, 300);
    let p = dir.path().join(RECORDING_FILE);
    let bytes = std::fs::read(&p).unwrap();
    std::fs::write(&p, &bytes[..bytes.len() / 2]).unwrap();
    let html = render_report(dir.path()).unwrap();
    assert!(html.contains("The recording is incomplete"));
    assert!(html.contains("<svg"));
}

#[test]
fn nothing_to_report_is_an_error() {
    let dir = tempfile::tempdir().unwrap();
    let err = write_report(dir.path()).unwrap_err();
    assert!(err.to_string().contains("nothing to report"), "{err}");
}

/// `SWARM_REPORT_SAMPLE=DIR cargo test -p swarm-lab --lib -- --ignored report_sample`
/// leaves a synthetic run folder with its report in DIR (for `tests/report_screenshot.sh`);
/// without the variable, in a kept temporary folder whose path it prints.
#[test]
#[ignore = "writes a sample report for eyeballing: SWARM_REPORT_SAMPLE=DIR cargo test -- --ignored report_sample"]
fn report_sample() {
    let dir = match std::env::var_os("SWARM_REPORT_SAMPLE") {
        Some(dir) => std::path::PathBuf::from(dir),
        None => tempfile::Builder::new()
            .prefix("swarm-report-sample-")
            .tempdir()
            .unwrap()
            .keep(),
    };
    std::fs::create_dir_all(&dir).unwrap();
    synthetic_run(&dir, 8, 400);
    write_report(&dir).unwrap();
    let report = dir.join(REPORT_FILE);
    assert!(report.is_file(), "{} written", report.display());
    eprintln!("sample report: {}", report.display());
}

#[test]
fn trajectories_of_sixteen_drones_carry_each_drone_id_as_a_key() {
    let dir = tempfile::tempdir().expect("tempdir");
    synthetic_run(dir.path(), 16, 60);
    let data = super::gather(dir.path()).expect("gather");
    let rec = data.rec.as_ref().expect("recording");
    let svg = super::plots::trajectories(data.scenario.as_ref(), rec, 0, 1, 900).expect("plot");
    for i in 0..16 {
        let c = crate::report::style::drone_color(i);
        let fill = format!("fill=\"#{:02X}{:02X}{:02X}\"", c.0, c.1, c.2);
        // A text element in the drone's colour whose content is its id.
        let labelled = svg.split("<text").any(|t| {
            t.contains(&fill)
                && t.split('>')
                    .nth(1)
                    .is_some_and(|b| b.trim_start().starts_with(&format!("{i}\n</text")))
        });
        assert!(labelled, "drone {i} has no label in its colour");
    }
}
