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
    // The script names the SVG namespace (createElementNS); nothing else is a URL.
    let rest = html.replace("\"http://www.w3.org/2000/svg\"", "");
    assert!(!rest.contains("http://"), "network reference");
    assert!(!rest.contains("https://"), "network reference");
    assert!(!html.contains("<script src"), "external script");
    for call in ["fetch(", "XMLHttpRequest", "WebSocket", "import(", "src="] {
        assert!(!html.contains(call), "{call}: a network or file load");
    }
    assert!(!html.contains("<link"), "external resource");
    assert!(!html.contains("@import"), "external CSS");
    assert!(!html.contains("url("), "external CSS resource");
}

/// The player's data embedded in the page.
fn flight_data(html: &str) -> Value {
    let open = "<script type=\"application/json\" id=\"flight-data\">";
    let at = html.find(open).expect("the player's data") + open.len();
    let end = html[at..].find("</script>").expect("its end") + at;
    serde_json::from_str(&html[at..end]).expect("valid JSON")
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
    // Every event is in the player's data, with its tick, kind and details.
    let data = flight_data(&html);
    let kinds = data["kinds"].as_array().expect("kinds");
    let listed: Vec<(u64, String, String)> = data["events"]
        .as_array()
        .expect("events")
        .iter()
        .map(|e| {
            (
                e[0].as_u64().expect("tick"),
                kinds[e[2].as_u64().expect("kind") as usize]
                    .as_str()
                    .expect("kind")
                    .to_string(),
                e[4].as_str().expect("detail").to_string(),
            )
        })
        .collect();
    assert!(listed.contains(&(12, "fault.stall".into(), "drone=2, ticks=15".into())));
    assert!(listed.contains(&(60, "fault.kill".into(), "drone=1, signal=SIGKILL".into())));
    assert_eq!(
        listed.len() as u64,
        data["eventsTotal"].as_u64().expect("total")
    );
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
    // straight solves no avoidance problem and uses no slack: n/a, not 0.
    for key in ["infeasible_commands", "slack_commands"] {
        assert!(
            html.contains(&format!(
                "<td class=\"key\">{key}</td><td class=\"n\">n/a (the policy does not produce it)</td>"
            )),
            "{key} n/a"
        );
    }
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

/// A run folder whose recording has `pairs_per_tick` separation losses at every tick.
fn eventful_run(dir: &Path, drones: usize, ticks: u64, pairs_per_tick: u32) {
    let sc = synthetic_scenario(drones);
    let mut records = synthetic_ticks(&sc, ticks);
    for r in &mut records {
        for k in 0..pairs_per_tick {
            r.events.push(Event::SeparationLoss {
                a: 2 * k,
                b: 2 * k + 1,
                distance_m: 0.4,
            });
        }
    }
    swarm_runtime::record::tests::write_recording(
        &dir.join(RECORDING_FILE),
        &sc,
        &records,
        RecorderOptions::default(),
    );
}

use swarm_world::protocol::report::Event;

#[test]
fn the_report_lists_every_event_and_plays_the_flight() {
    let dir = tempfile::tempdir().unwrap();
    // 2 losses per tick for 150 ticks: 300 losses, far more than one page (and than the
    // 200 the list used to show), plus the arrivals.
    eventful_run(dir.path(), 6, 150, 2);
    let html = render_report(dir.path()).unwrap();
    assert_self_contained(&html);
    for id in [
        "id=\"slider\"",
        "id=\"play\"",
        "id=\"ev-rows\"",
        "id=\"ev-next\"",
    ] {
        assert!(html.contains(id), "{id}");
    }
    // The views carry their pixel maps for the script, and the time plots theirs.
    assert!(html.contains("data-view=\"top\" data-ax=\"0\" data-ay=\"1\" data-map=\""));
    assert!(html.contains("data-view=\"side\" data-ax=\"0\" data-ay=\"2\" data-map=\""));
    assert_eq!(html.matches("data-view=\"time\"").count(), 2);
    let data = flight_data(&html);
    let events = data["events"].as_array().expect("events");
    let losses = events
        .iter()
        .filter(|e| data["kinds"][e[2].as_u64().unwrap() as usize] == "separation_loss")
        .count();
    assert_eq!(
        losses,
        300 + 1,
        "ours and the synthetic run's own at tick 3"
    );
    assert_eq!(events.len() as u64, data["eventsTotal"].as_u64().unwrap());
    // Every tick is a frame, with every drone's position.
    let frames = &data["frames"];
    assert_eq!(frames["tick"].as_array().unwrap().len(), 150);
    assert_eq!(frames["pos"][0].as_array().unwrap().len(), 6 * 3);
    assert_eq!(
        frames["pos"][0][1],
        serde_json::json!(-5.0),
        "drone 0 starts at y = -5"
    );
    // A loss's legs: both drones, each position → bend → goal, from the tick's commands.
    let loss = events
        .iter()
        .find(|e| e[0] == 40 && e[5] == serde_json::json!([2, 3]))
        .expect("the loss of drones 2 and 3 at tick 40");
    assert_eq!(loss[6], 1, "a loss is an incident");
    let legs = loss[7].as_array().expect("legs");
    assert_eq!(legs.len(), 2);
    let sc = synthetic_scenario(6);
    let records = synthetic_ticks(&sc, 41);
    for (leg, drone) in legs.iter().zip([2usize, 3]) {
        assert_eq!(leg[0], drone);
        assert_eq!(leg[1], true, "commanded");
        let d = &records[40].drones[drone];
        let bend = d.command.as_ref().unwrap().bend_m;
        let path: Vec<[f64; 3]> = serde_json::from_value(leg[2].clone()).unwrap();
        let mm = |p: [f64; 3]| p.map(|v| (v * 1000.0).round() / 1000.0);
        assert_eq!(path, vec![mm(d.position_m), mm(bend), sc.goal.centre_m]);
    }
}

#[test]
fn a_big_run_keeps_a_bounded_number_of_frames_and_the_last_tick() {
    let sc = synthetic_scenario(40);
    let records = synthetic_ticks(&sc, 2000);
    let mut f = super::flight::Flight::new(2000, sc.goal.centre_m);
    for r in records {
        f.tick(r);
    }
    f.finish();
    let points = f.ticks.len() as u64 * 40;
    assert!(points <= super::flight::MAX_FRAME_POINTS + 40, "{points}");
    assert!(f.ticks.len() > 100, "{} frames", f.ticks.len());
    assert_eq!(f.ticks.last(), Some(&1999), "the last tick is a frame");
}

#[test]
fn an_event_before_its_tick_gets_its_legs_when_the_tick_comes() {
    let sc = synthetic_scenario(3);
    let records = synthetic_ticks(&sc, 10);
    let mut f = super::flight::Flight::new(10, sc.goal.centre_m);
    let kill = RecordedEvent {
        tick: 5,
        sim_time_s: 0.5,
        source: "orchestrator".into(),
        kind: "fault.kill".into(),
        payload: serde_json::json!({"drone": 1}),
    };
    let world_wide = RecordedEvent {
        payload: serde_json::json!({"drone": u32::MAX}),
        ..kill.clone()
    };
    for r in records.iter().take(5) {
        f.tick(r.clone());
    }
    f.event(0, &kill);
    f.event(1, &world_wide);
    for r in records.iter().skip(5) {
        f.tick(r.clone());
    }
    f.finish();
    let legs = f.legs[0].as_ref().expect("legs at tick 5");
    assert_eq!(legs[0].drone, 1);
    assert_eq!(legs[0].path_m[0], records[5].drones[1].position_m);
    assert_eq!(f.legs[1], None, "NO_DRONE names no drone");
}

/// `tests/report_slider.sh` renders the report in headless Chromium at `#t=0` and `#t=end`
/// and checks that the two screenshots are non-blank and differ. Skipped (with a note) when
/// Chromium or python3 is missing; `.ci/run` installs Chromium and runs the script itself.
#[test]
fn chromium_shows_the_flight_at_two_slider_positions() {
    let have = |exe: &str| {
        std::process::Command::new("sh")
            .args(["-c", &format!("command -v {exe}")])
            .output()
            .is_ok_and(|o| o.status.success())
    };
    if !have("chromium") || !have("python3") {
        eprintln!("skipped: no chromium or python3 on PATH");
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    synthetic_run(dir.path(), 8, 200);
    write_report(dir.path()).unwrap();
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tests/report_slider.sh");
    let out = std::process::Command::new("bash")
        .arg(&script)
        .arg(dir.path())
        .arg(dir.path().join("shots"))
        .output()
        .expect("run tests/report_slider.sh");
    assert!(
        out.status.success(),
        "{}\n{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    for png in ["start.png", "end.png"] {
        assert!(dir.path().join("shots").join(png).is_file(), "{png}");
    }
}
