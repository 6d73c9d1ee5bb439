//! Recorder/reader tests; the synthetic runs the report and replay tests share come from
//! `synthetic.rs` (re-exported here).
use std::path::Path;

use swarm_world::protocol::report::TickRecord;
use swarm_world::scenario::Scenario;

pub use super::synthetic::{synthetic_scenario, synthetic_ticks};
use super::*;

/// Writes a finished recording of `records` to `path`.
pub fn write_recording(
    path: &Path,
    scenario: &Scenario,
    records: &[TickRecord],
    options: RecorderOptions,
) {
    let mut rec = Recorder::create_with_options(path, scenario, "test-run", options).unwrap();
    rec.write_event(
        0,
        0.0,
        "run.start",
        &serde_json::json!({ "drones": scenario.drones() }),
    )
    .unwrap();
    for r in records {
        rec.write_tick(r).unwrap();
        if r.tick == 10 {
            rec.write_event(
                r.tick,
                r.sim_time_s,
                "fault.stall",
                &serde_json::json!({ "drone": 1, "ticks": 5 }),
            )
            .unwrap();
        }
    }
    rec.finish().unwrap();
}

fn tempdir() -> tempfile::TempDir {
    tempfile::tempdir().unwrap()
}

#[test]
fn recording_reads_back_every_tick() {
    let dir = tempdir();
    let path = dir.path().join(RECORDING_FILE);
    let sc = synthetic_scenario(4);
    let ticks = synthetic_ticks(&sc, 120);
    write_recording(&path, &sc, &ticks, RecorderOptions::default());

    let rec = read_recording(&path).unwrap();
    assert!(rec.status.complete, "{:?}", rec.status.stopped_by);
    assert_eq!(rec.status.stopped_by, None);
    assert_eq!(rec.ticks, ticks);
    assert_eq!(rec.status.ticks, 120);
    assert_eq!(rec.status.run_id(), Some("test-run"));
    assert_eq!(rec.status.scenario().as_ref(), Some(&sc));
    let c = &rec.status.topic_counts;
    assert_eq!(c[TOPIC_TIMING], 120);
    assert_eq!(c[TOPIC_SCENE], 120);
    for i in 0..4 {
        assert_eq!(c[&sense_topic(i)], 120);
        assert_eq!(c[&command_topic(i)], 120);
    }
    let world_events: usize = ticks.iter().map(|t| t.events.len()).sum();
    assert_eq!(c[TOPIC_EVENTS] as usize, world_events + 2);
    assert!(rec
        .events
        .iter()
        .any(|e| e.kind == "fault.stall" && e.source == "orchestrator" && e.tick == 10));
    assert!(rec
        .events
        .iter()
        .any(|e| e.kind == "separation_loss" && e.source == "world" && e.tick == 3));
    assert!(rec.status.chunks >= 4, "chunks: {}", rec.status.chunks);
}

#[test]
fn frames_per_drone_and_log_times_at_the_wall_clock_start() {
    let dir = tempdir();
    let path = dir.path().join(RECORDING_FILE);
    let sc = synthetic_scenario(2);
    let ticks = synthetic_ticks(&sc, 5);
    write_recording(&path, &sc, &ticks, RecorderOptions::default());
    let bytes = std::fs::read(&path).unwrap();
    let mut start_ns = None;
    for r in mcap::read::LinearReader::new(&bytes).unwrap() {
        if let Ok(mcap::records::Record::Metadata(m)) = r {
            if let Some(v) = m.metadata.get("start_unix_ns") {
                start_ns = v.parse::<u64>().ok();
            }
        }
    }
    let start_ns = start_ns.expect("start_unix_ns in the run metadata");
    // After 2020-01-01: a wall clock, not 1970.
    assert!(start_ns > 1_577_836_800_000_000_000, "{start_ns}");
    let mut tf = 0;
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        assert!(m.log_time >= start_ns, "log time before the run's start");
        if m.channel.topic == TOPIC_TF {
            let schema = m.channel.schema.as_ref().expect("schema");
            assert_eq!(schema.name, "foxglove.FrameTransforms");
            let v: serde_json::Value = serde_json::from_slice(&m.data).unwrap();
            let t = &ticks[tf];
            assert_eq!(m.log_time - start_ns, sim_time_ns(t.sim_time_s));
            let tr = v["transforms"].as_array().expect("transforms");
            assert_eq!(tr.len(), 2);
            assert_eq!(tr[1]["child_frame_id"], "drone/1");
            assert_eq!(tr[1]["parent_frame_id"], FRAME_ID);
            assert_eq!(tr[1]["translation"]["x"], t.drones[1].position_m[0]);
            assert_eq!(tr[1]["rotation"]["w"], 1.0);
            tf += 1;
        }
    }
    assert_eq!(tf, 5, "one FrameTransforms per tick");
}

#[test]
fn summary_section_is_written() {
    let dir = tempdir();
    let path = dir.path().join(RECORDING_FILE);
    let sc = synthetic_scenario(2);
    write_recording(
        &path,
        &sc,
        &synthetic_ticks(&sc, 10),
        RecorderOptions::default(),
    );
    let bytes = std::fs::read(&path).unwrap();
    let summary = mcap::Summary::read(&bytes).unwrap().expect("summary");
    let stats = summary.stats.expect("statistics");
    // 10 ticks × (tick + timing + scene + tf + 2 × 2 per-drone) + run.start + 1 separation loss
    assert_eq!(stats.message_count, 10 * 8 + 1 + 1);
    let topics: Vec<&str> = summary
        .channels
        .values()
        .map(|c| c.topic.as_str())
        .collect();
    assert!(topics.contains(&TOPIC_SCENE));
    let scene = summary
        .channels
        .values()
        .find(|c| c.topic == TOPIC_SCENE)
        .unwrap();
    let schema = scene.schema.as_ref().unwrap();
    assert_eq!(schema.name, "foxglove.SceneUpdate");
    assert_eq!(schema.encoding, "jsonschema");
    assert_eq!(scene.message_encoding, "json");
}

#[test]
fn options_disable_per_drone_topics_and_scene() {
    let dir = tempdir();
    let path = dir.path().join(RECORDING_FILE);
    let sc = synthetic_scenario(3);
    let ticks = synthetic_ticks(&sc, 20);
    let opts = RecorderOptions {
        per_drone_topics: false,
        scene: false,
    };
    write_recording(&path, &sc, &ticks, opts);
    let rec = read_recording(&path).unwrap();
    assert_eq!(rec.ticks, ticks);
    let topics: Vec<&String> = rec.status.topic_counts.keys().collect();
    assert_eq!(topics, vec![TOPIC_TIMING, TOPIC_EVENTS, TOPIC_TICK]);
    assert_eq!(rec.status.run_value("per_drone_topics"), Some("false"));
}

#[test]
fn truncated_recording_yields_ticks_of_completed_chunks() {
    let dir = tempdir();
    let path = dir.path().join(RECORDING_FILE);
    let sc = synthetic_scenario(4);
    let ticks = synthetic_ticks(&sc, 300);
    write_recording(&path, &sc, &ticks, RecorderOptions::default());
    let bytes = std::fs::read(&path).unwrap();
    let full = read_recording(&path).unwrap();
    assert!(full.status.chunks >= 4);

    for cut in [bytes.len() / 2, bytes.len() / 3, 2 * bytes.len() / 3] {
        let cut_path = dir.path().join(format!("cut-{cut}.mcap"));
        std::fs::write(&cut_path, &bytes[..cut]).unwrap();
        let rec = read_recording(&cut_path).unwrap();
        assert!(!rec.status.complete);
        assert!(rec.status.stopped_by.is_some());
        let n = rec.ticks.len();
        assert!(n > 0 && n < ticks.len(), "cut {cut}: {n} ticks");
        // Only whole chunks are used: the ticks read are exactly the first ones.
        assert_eq!(rec.ticks[..], ticks[..n]);
        assert_eq!(rec.status.ticks as usize, n);
        // Chunks close at tick boundaries: every per-tick topic has the same count.
        assert_eq!(rec.status.topic_counts[TOPIC_TIMING] as usize, n);
        assert_eq!(rec.status.topic_counts[&sense_topic(3)] as usize, n);
        assert_eq!(rec.status.topic_counts[TOPIC_SCENE] as usize, n);
    }
    // A cut in the summary section loses nothing of the data.
    let cut_path = dir.path().join("cut-summary.mcap");
    std::fs::write(&cut_path, &bytes[..bytes.len() - 100]).unwrap();
    let rec = read_recording(&cut_path).unwrap();
    assert!(rec.status.complete);
    assert_eq!(rec.ticks, ticks);
}

#[test]
fn a_killed_run_leaves_a_readable_file() {
    // A recorder that is never finished (the process was killed): everything up to the last
    // closed chunk is on disk.
    let dir = tempdir();
    let path = dir.path().join(RECORDING_FILE);
    let sc = synthetic_scenario(2);
    let ticks = synthetic_ticks(&sc, 100);
    let mut rec = Recorder::create(&path, &sc, "killed").unwrap();
    for r in &ticks {
        rec.write_tick(r).unwrap();
    }
    let on_disk = std::fs::read(&path).unwrap();
    std::mem::forget(rec); // no destructor runs on SIGKILL either
    let copy = dir.path().join("killed.mcap");
    std::fs::write(&copy, &on_disk).unwrap();
    let got = read_recording(&copy).unwrap();
    assert!(!got.status.complete);
    assert!(got.ticks.len() > ticks.len() - CHUNK_MAX_TICKS as usize);
    assert_eq!(got.ticks[..], ticks[..got.ticks.len()]);
    assert_eq!(got.status.run_id(), Some("killed"));
}

#[test]
fn not_an_mcap_file_is_an_error() {
    let dir = tempdir();
    let path = dir.path().join("junk.mcap");
    std::fs::write(&path, b"hello, this is not mcap").unwrap();
    let err = read_recording(&path).unwrap_err();
    assert!(err.to_string().contains("junk.mcap"), "{err}");
    assert!(read_recording(&dir.path().join("missing.mcap")).is_err());
}

#[test]
fn scene_message_is_a_scene_update() {
    let sc = synthetic_scenario(3);
    let ticks = synthetic_ticks(&sc, 2);
    let mut b = super::scene::SceneBuilder::new(&sc);
    let mut out = Vec::new();
    b.write_tick(&ticks[1], 100_000_000, &mut out);
    let v: serde_json::Value = serde_json::from_slice(&out).unwrap();
    let entities = v["entities"].as_array().unwrap();
    // arena, obstacles, goal, 3 drones
    assert_eq!(entities.len(), 6);
    let obstacles = &entities[1];
    assert_eq!(obstacles["cylinders"].as_array().unwrap().len(), 1);
    assert_eq!(obstacles["spheres"].as_array().unwrap().len(), 1);
    assert_eq!(obstacles["cubes"].as_array().unwrap().len(), 1);
    let cyl = &obstacles["cylinders"][0];
    assert_eq!(cyl["pose"]["position"]["z"], 3.0);
    assert_eq!(cyl["size"]["z"], 6.0);
    let d0 = &entities[3];
    assert_eq!(d0["id"], "drone/0");
    assert_eq!(d0["frame_id"], FRAME_ID);
    assert_eq!(d0["timestamp"]["nsec"], 100_000_000);
    assert_eq!(d0["spheres"][0]["size"]["x"], sc.r_min_m);
    let plan = d0["lines"][0]["points"].as_array().unwrap();
    assert_eq!(plan.len(), 3, "drone -> bend -> goal");
    assert_eq!(plan[2]["x"], sc.goal.centre_m[0]);
}

#[test]
fn repeated_ticks_are_recorded_once() {
    // A world restarted from a checkpoint at tick 20 re-sends ticks 20..40.
    let dir = tempdir();
    let path = dir.path().join(RECORDING_FILE);
    let sc = synthetic_scenario(2);
    let ticks = synthetic_ticks(&sc, 60);
    let mut rec = Recorder::create(&path, &sc, "restarted").unwrap();
    for r in ticks[..40].iter().chain(&ticks[20..]) {
        rec.write_tick(r).unwrap();
    }
    assert_eq!(rec.ticks_written(), 60);
    assert_eq!(rec.ticks_skipped(), 20);
    rec.finish().unwrap();
    assert_eq!(read_recording(&path).unwrap().ticks, ticks);
}

#[test]
fn the_scene_draws_every_bend_of_a_k_bend_path_and_the_recording_keeps_them() {
    let sc = synthetic_scenario(3);
    let mut ticks = synthetic_ticks(&sc, 2);
    let c = ticks[1].drones[0].command.as_mut().expect("drone 0 flies");
    c.later_bends_m[0] = [12.0, 4.0, 3.0];
    c.later_bends_m[1] = [14.0, 6.0, 3.0];
    c.bend_count = 3;
    let mut b = super::scene::SceneBuilder::new(&sc);
    let mut out = Vec::new();
    b.write_tick(&ticks[1], 100_000_000, &mut out);
    let v: serde_json::Value = serde_json::from_slice(&out).unwrap();
    let d0 = &v["entities"][3];
    let plan = d0["lines"][0]["points"].as_array().unwrap();
    assert_eq!(plan.len(), 5, "drone -> S1 -> S2 -> S3 -> goal");
    assert_eq!(
        (plan[2]["x"].as_f64(), plan[3]["y"].as_f64()),
        (Some(12.0), Some(6.0))
    );
    // The drone's sphere and one per bend.
    assert_eq!(d0["spheres"].as_array().unwrap().len(), 4);
    // A one-bend drone draws one line of three points (position, bend, goal).
    let d1 = &v["entities"][4];
    assert_eq!(d1["lines"][0]["points"].as_array().unwrap().len(), 3);
    // The recording round-trips the later bends.
    let dir = tempdir();
    let path = dir.path().join(RECORDING_FILE);
    write_recording(&path, &sc, &ticks, RecorderOptions::default());
    let got = read_recording(&path).unwrap();
    assert_eq!(got.ticks[1].drones[0].command, ticks[1].drones[0].command);
}
