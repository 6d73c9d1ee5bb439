//! Recorder/reader tests, and the synthetic runs the report and replay tests share.
use std::path::Path;

use swarm_world::protocol::report::{
    CommandRecord, DroneRecord, Event, TickRecord, DRONE_ARRIVED, DRONE_FLYING,
};
use swarm_world::scenario::{
    Arena, Dynamics, GoalRegion, Obstacle, OnAgentLoss, OnMiss, PolicyParams, RunParams, Scenario,
};

use super::*;

/// A small scenario: `n` drones on a line at x = 0 flying to a goal at x = 20, with one
/// obstacle of each kind in between.
pub fn synthetic_scenario(n: usize) -> Scenario {
    Scenario {
        name: "synthetic-line".into(),
        seed: 7,
        arena: Arena {
            min_m: [-5.0, -10.0, 0.0],
            max_m: [25.0, 10.0, 10.0],
        },
        obstacles: vec![
            Obstacle::Cylinder {
                base_m: [8.0, -3.0, 0.0],
                radius_m: 1.0,
                height_m: 6.0,
            },
            Obstacle::Sphere {
                centre_m: [12.0, 4.0, 3.0],
                radius_m: 1.5,
            },
            Obstacle::Box {
                centre_m: [15.0, -6.0, 2.0],
                half_extents_m: [1.0, 1.5, 2.0],
            },
        ],
        starts_m: (0..n)
            .map(|i| [0.0, i as f64 * 2.0 - n as f64 + 1.0, 2.0])
            .collect(),
        goal: GoalRegion {
            centre_m: [20.0, 0.0, 3.0],
            radius_m: 1.0,
            land_on_arrival: true,
        },
        r_min_m: 0.5,
        v_max_mps: 2.0,
        preferred_speed_mps: 2.0,
        dt_s: 0.1,
        max_ticks: 1000,
        sensing_range_m: 5.0,
        dynamics: Dynamics::Ideal,
        policy: PolicyParams {
            name: "straight".into(),
            time_horizon_s: 2.0,
            tracking_margin_m: 0.1,
            planner_samples: 64,
            fixed_compute_us: 0,
        },
        run: RunParams {
            loss_timeout_s: 1.0,
            on_agent_loss: OnAgentLoss::Hover,
            on_miss: OnMiss::Hold,
            checkpoint_every_ticks: 0,
            wake_yield_us: 0,
        },
    }
}

/// `ticks` synthetic tick records of `scenario`: every drone flies straight at the goal with
/// speed growing with its id, arriving drones are marked arrived, tick 3 has a separation loss.
pub fn synthetic_ticks(scenario: &Scenario, ticks: u64) -> Vec<TickRecord> {
    let n = scenario.drones();
    let mut pos: Vec<[f64; 3]> = scenario.starts_m.clone();
    let mut status = vec![DRONE_FLYING; n];
    let g = scenario.goal.centre_m;
    let mut out = Vec::new();
    for tick in 0..ticks {
        let mut drones = Vec::with_capacity(n);
        let mut events = Vec::new();
        let base = 1_000_000_000 + tick * 100_000_000;
        for i in 0..n {
            let p = pos[i];
            let d = [g[0] - p[0], g[1] - p[1], g[2] - p[2]];
            let dist = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
            let speed = 1.0 + 0.1 * i as f64;
            let flying = status[i] == DRONE_FLYING;
            let v = if flying && dist > 1e-9 {
                [
                    d[0] / dist * speed,
                    d[1] / dist * speed,
                    d[2] / dist * speed,
                ]
            } else {
                [0.0; 3]
            };
            let neighbours: Vec<(u32, [f64; 3])> = (0..n)
                .filter(|&j| j != i)
                .map(|j| {
                    (
                        j as u32,
                        [pos[j][0] - p[0], pos[j][1] - p[1], pos[j][2] - p[2]],
                    )
                })
                .filter(|(_, r)| (r[0] * r[0] + r[1] * r[1] + r[2] * r[2]).sqrt() <= 5.0)
                .collect();
            let send = base + i as u64 * 1000;
            drones.push(DroneRecord {
                position_m: p,
                velocity_mps: v,
                status: status[i],
                command: flying.then_some(CommandRecord {
                    velocity_mps: v,
                    bend_m: [10.0, p[1] * 0.5, 3.0],
                    status: 0,
                    alpha_mps: speed,
                    slack: 0.0,
                }),
                sensed: neighbours.len() as u32,
                neighbours,
                timestamps_ns: [
                    send,
                    send + 20_000 + i as u64 * 500,
                    send + 120_000 + tick * 37 % 5000,
                    send + 150_000 + tick * 37 % 5000,
                ],
            });
            if flying {
                pos[i] = [
                    p[0] + v[0] * scenario.dt_s,
                    p[1] + v[1] * scenario.dt_s,
                    p[2] + v[2] * scenario.dt_s,
                ];
                if dist < scenario.goal.radius_m {
                    status[i] = DRONE_ARRIVED;
                    events.push(Event::Arrived { drone: i as u32 });
                }
            }
        }
        if tick == 3 && n >= 2 {
            events.push(Event::SeparationLoss {
                a: 0,
                b: 1,
                distance_m: 0.42,
            });
        }
        let min_separation_m = min_separation(&drones);
        out.push(TickRecord {
            tick,
            sim_time_s: tick as f64 * scenario.dt_s,
            drones,
            events,
            world_step_ns: 40_000 + (tick % 7) * 1000,
            makespan_ns: 150_000 + n as u64 * 1000,
            min_separation_m,
            min_obstacle_clearance_m: if tick % 2 == 0 {
                1.0 + tick as f64 * 0.01
            } else {
                f64::INFINITY
            },
        });
    }
    out
}

fn min_separation(drones: &[DroneRecord]) -> f64 {
    let mut best = f64::INFINITY;
    for (i, a) in drones.iter().enumerate() {
        for b in &drones[i + 1..] {
            if a.status == DRONE_FLYING && b.status == DRONE_FLYING {
                let d: f64 = (0..3)
                    .map(|k| (a.position_m[k] - b.position_m[k]).powi(2))
                    .sum::<f64>()
                    .sqrt();
                best = best.min(d);
            }
        }
    }
    best
}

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
    // 10 ticks × (tick + timing + scene + 2 × 2 per-drone) + run.start + 1 separation loss
    assert_eq!(stats.message_count, 10 * 7 + 1 + 1);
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
fn recording_overhead_is_small() {
    // 16 drones × 1000 ticks with every topic on. The bound is loose (debug-ish test
    // profile, shared CI core); the release figure is printed for the docs.
    let dir = tempdir();
    let path = dir.path().join(RECORDING_FILE);
    let sc = synthetic_scenario(16);
    let ticks = synthetic_ticks(&sc, 1000);
    let start = std::time::Instant::now();
    write_recording(&path, &sc, &ticks, RecorderOptions::default());
    let took = start.elapsed();
    let size = std::fs::metadata(&path).unwrap().len();
    eprintln!(
        "16 drones x 1000 ticks: {:.0} ms, {:.1} MiB",
        took.as_secs_f64() * 1e3,
        size as f64 / 1048576.0
    );
    assert!(took.as_secs_f64() < 5.0, "took {took:?}");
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
