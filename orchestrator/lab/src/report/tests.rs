use std::path::Path;

use super::html::{num, us};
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

/// The value of the card titled `key`.
fn card_value<'h>(html: &'h str, key: &str) -> &'h str {
    let title = format!("<div class=\"k\">{key}</div><div class=\"v");
    let at = html.find(&title).unwrap_or_else(|| panic!("no {key} card"));
    let value = &html[at + title.len()..];
    let value = &value[value.find('>').expect("value") + 1..];
    &value[..value.find("</div>").expect("value end")]
}

/// The header, cards, metrics table and percentiles show `m`'s figures.
fn assert_shows_metrics(html: &str, m: &Value) {
    let u = |k: &str| m[k].as_u64().unwrap_or_else(|| panic!("{k} in {m}"));
    let (drones, arrived, ticks) = (u("drones"), u("arrived"), u("ticks"));
    assert!(
        html.contains(&format!("Silent Swarm run report · {drones} drones · ")),
        "drone count in the facts"
    );
    assert!(html.contains(&format!("<b>{arrived}/{drones}</b> arrived")));
    assert_eq!(card_value(html, "Arrived"), format!("{arrived} / {drones}"));
    assert_eq!(card_value(html, "Ticks"), ticks.to_string());
    let lost = u("lost_agents");
    assert_eq!(card_value(html, "Lost agents"), lost.to_string());
    let min_sep = m["min_separation_m"].as_f64().expect("a pair flew");
    let min_sep = format!("{} m", num(min_sep));
    assert!(html.contains(&format!("min separation <b>{min_sep}</b>")));
    assert_eq!(card_value(html, "Min separation"), min_sep);
    let digest = m["digest"].as_str().unwrap();
    assert!(html.contains(&format!(
        "digest <code title=\"{digest}\">{}</code>",
        &digest[..16]
    )));
    for key in [
        "drones",
        "ticks",
        "arrived",
        "collisions_drone_drone",
        "lost_agents",
    ] {
        let row = format!(
            "<td class=\"key\">{key}</td><td class=\"n\">{}</td>",
            m[key]
        );
        assert!(html.contains(&row), "metrics row {row}");
    }
    let row = format!("<td class=\"key\">digest</td><td class=\"wrap\">{digest}</td>");
    assert!(html.contains(&row), "metrics row {row}");
    let stages = m["latency_us"].as_object().expect("latency_us");
    assert!(stages.contains_key("tick"), "{stages:?}");
    for (stage, p) in stages {
        let f = |k: &str| p[k].as_f64().unwrap();
        let row = format!(
            " {}</td><td class=\"n\">{}</td><td class=\"n\">{}</td><td class=\"n\">{}</td><td class=\"n\">{}</td>",
            stage.replace('_', " "),
            p["count"],
            us(f("p50")),
            us(f("p90")),
            us(f("p99"))
        );
        assert!(html.contains(&row), "percentiles row {row}");
    }
}

/// Each plot is drawn (an inline SVG, not a "none" box) under its title.
fn assert_plots_drawn(html: &str, titles: &[&str]) {
    for t in titles {
        assert!(
            html.contains(&format!("<h3>{t}</h3><figure><svg")),
            "no {t} plot"
        );
    }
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
    assert_plots_drawn(
        &html,
        &[
            "From above (x–y)",
            "From the side (x–z)",
            "Minimum distances",
            "Arrivals and losses",
            "Distribution",
        ],
    );
    let m: Value =
        serde_json::from_slice(&std::fs::read(dir.path().join("metrics.json")).unwrap()).unwrap();
    let events = &html[html.find("<h2>Faults and events</h2>").expect("events")..];
    let events = &events[..events.find("</section>").unwrap()];
    assert!(events.contains("<figure><svg"), "no timeline");
    let arrived = m["arrived"].as_u64().unwrap();
    assert!(arrived > 0, "the synthetic drones arrive");
    for count in [
        format!("arrived × {arrived}"),
        "fault.kill × 1".into(),
        "fault.stall × 1".into(),
    ] {
        assert!(events.contains(&count), "{count}");
    }
    assert!(
        events.contains("<td class=\"n\">12</td>"),
        "the stall's tick"
    );
    assert!(events.contains("fault.stall</td><td>drone=2, ticks=15</td>"));
    assert!(events.contains("fault.kill</td><td>drone=1, signal=SIGKILL</td>"));
    assert_eq!(m["drones"], 6);
    assert_eq!(m["ticks"], 260);
    assert_shows_metrics(&html, &m);
    // One legend entry per drone of the run, and no other; as many arrived as counted.
    for i in 0..6 {
        assert!(html.contains(&format!("</span>drone {i} · ")), "drone {i}");
    }
    assert!(!html.contains("</span>drone 6 · "));
    let arrived_in_legend = html.matches(" · arrived</span>").count() as u64;
    assert_eq!(arrived_in_legend, arrived);
    let obstacles = synthetic_scenario(6).obstacles.len();
    assert!(obstacles > 0);
    assert!(html.contains(&format!(
        "<p class=\"cap\">6 drones · {obstacles} obstacles"
    )));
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
    let note = "The recording is incomplete (the run was cut short or the file truncated): ";
    let at = html.find(note).expect("the incomplete note") + note.len();
    let read: u64 = html[at..].split(' ').next().unwrap().parse().unwrap();
    assert!(0 < read && read < 300, "{read} of 300 ticks read");
    assert!(html.contains(&format!("<td class=\"key\">ticks</td><td>{read}</td>")));
    assert!(html.contains("<span class=\"bad\">incomplete</span>"));
    // The metrics are whole: the figures are the run's, the plots those of what was read.
    assert_eq!(card_value(&html, "Ticks"), "300");
    assert_plots_drawn(&html, &["From above (x–y)", "Minimum distances"]);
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
