//! The environment steps the world's own engine: a built-in policy driven through a batch
//! gives the in-process twin's digest, observations are the frames' rows, and bad input is
//! refused by name.
use std::sync::Arc;

use swarm_agent::node::command_for;
use swarm_agent::PolicyRegistry;
use swarm_env::{Batch, EnvOptions, EnvSpec};
use swarm_runtime::inprocess;
use swarm_runtime::metrics::MetricsAccumulator;
use swarm_world::protocol::SenseFrame;
use swarm_world::protocol::MAX_NEIGHBOURS;
use swarm_world::sensing::fill_frame;

fn spec(options: EnvOptions) -> EnvSpec {
    EnvSpec::new(None, options).expect("the built-in default scenario")
}

fn short() -> EnvOptions {
    EnvOptions {
        max_ticks: Some(150),
        full_metrics: true,
        ..EnvOptions::default()
    }
}

/// The in-process twin's digest of `spec`'s scenario at `seed` flown by `policy`.
fn twin_digest(spec: &EnvSpec, seed: u64, policy: &str) -> String {
    let mut scenario = spec.scenario(seed).expect("scenario");
    scenario.policy.name = policy.to_string();
    let sensor = spec.faults.iter().filter_map(|f| f.sensor()).collect();
    let mut acc = MetricsAccumulator::new(&scenario);
    inprocess::fly_with(
        Arc::new(scenario),
        &PolicyRegistry::builtin(),
        false,
        sensor,
        |r| {
            acc.absorb(r);
            Ok::<(), ()>(())
        },
    )
    .expect("policies build")
    .expect("sink");
    acc.finish().digest
}

/// Flies every environment of `batch` to the end with `policy`, computing each command from
/// the drone's full frame as its agent would.
fn fly_batch(batch: &mut Batch, policy: &str) {
    let registry = PolicyRegistry::builtin();
    let layout = batch.layout();
    let mut policies: Vec<Vec<_>> = (0..layout.envs)
        .map(|e| {
            let mut scenario = swarm_world::scenario::Scenario::clone(
                batch.episode(e).expect("reset").engine().scenario(),
            );
            scenario.policy.name = policy.to_string();
            inprocess::contexts(&scenario)
                .expect("contexts")
                .into_iter()
                .map(|c| registry.build(c).expect("policy"))
                .collect()
        })
        .collect();
    let mut scratch = Vec::with_capacity(MAX_NEIGHBOURS);
    let mut actions = vec![0.0; layout.slots() * 3];
    while !batch.all_done() {
        for e in 0..layout.envs {
            let ep = batch.episode(e).expect("reset");
            for i in 0..layout.drones {
                let slot = (e * layout.drones + i) * 3;
                let v = if ep.engine().expects_command(i) && !ep.is_done() {
                    let frame = ep.engine().frame(i);
                    // The engine builds the K observed rows: with 16 drones and K = 16 that
                    // is every drone in range, the agent's full frame.
                    assert_eq!(frame.neighbours_dropped, 0, "a full frame");
                    command_for(frame, policies[e][i].as_mut(), &mut scratch).velocity_mps
                } else {
                    [0.0; 3]
                };
                actions[slot..slot + 3].copy_from_slice(&v);
            }
        }
        batch.step(&actions).expect("step");
    }
}

#[test]
fn a_built_in_policy_through_the_batch_gives_the_twins_digest() {
    let spec = spec(short());
    let seeds = [1, 7];
    let expected: Vec<String> = seeds
        .iter()
        .map(|&s| twin_digest(&spec, s, "orca-alpha"))
        .collect();
    let mut batch = Batch::new(spec, seeds.len()).expect("batch");
    batch.reset(&seeds).expect("reset");
    fly_batch(&mut batch, "orca-alpha");
    for (e, want) in expected.iter().enumerate() {
        let ep = batch.episode(e).expect("episode");
        let metrics = ep.metrics().expect("done episodes have metrics");
        assert_eq!(&metrics.digest, want, "environment {e} (seed {})", seeds[e]);
        assert!(metrics.ticks > 0);
    }
    assert_ne!(expected[0], expected[1], "the two seeds fly differently");
}

#[test]
fn without_full_metrics_the_summary_has_the_same_digest_and_counts() {
    let full = spec(short());
    let quick = spec(EnvOptions {
        full_metrics: false,
        ..short()
    });
    let mut a = Batch::new(full, 1).expect("batch");
    let mut b = Batch::new(quick, 1).expect("batch");
    a.reset(&[4]).expect("reset");
    b.reset(&[4]).expect("reset");
    fly_batch(&mut a, "orca-alpha");
    fly_batch(&mut b, "orca-alpha");
    let m = a
        .episode(0)
        .and_then(|e| e.metrics())
        .expect("full metrics");
    let Some(swarm_env::Finished::Summary(s)) = b.episode(0).and_then(|e| e.finished()) else {
        panic!("a summary")
    };
    assert_eq!(s.digest, m.digest);
    assert_eq!((s.ticks, s.arrived), (m.ticks, m.arrived));
    assert_eq!(s.collisions_drone_drone, m.collisions_drone_drone);
    assert_eq!(s.min_separation_m, m.min_separation_m);
    assert_eq!(s.makespan_s, m.makespan_s);
}

#[test]
fn sensor_faults_apply_as_in_the_twin() {
    let spec = spec(EnvOptions {
        faults: vec!["noise:0.05@0..80".into(), "dropout:0.2".into()],
        ..short()
    });
    let want = twin_digest(&spec, 3, "orca-alpha");
    let mut batch = Batch::new(spec, 1).expect("batch");
    batch.reset(&[3]).expect("reset");
    fly_batch(&mut batch, "orca-alpha");
    assert_eq!(
        batch
            .episode(0)
            .and_then(|e| e.metrics())
            .map(|m| m.digest.clone()),
        Some(want)
    );
}

#[test]
fn observation_rows_are_the_frames_nearest_neighbours() {
    let k = 3;
    let spec = spec(EnvOptions {
        max_neighbours: Some(k),
        ..short()
    });
    let mut batch = Batch::new(spec, 1).expect("batch");
    batch.reset(&[1]).expect("reset");
    let layout = batch.layout();
    let ep = batch.episode(0).expect("episode");
    let obs = batch.obs();
    let goal = ep.engine().scenario().goal.centre_m;
    let mut some_full = false;
    for i in 0..layout.drones {
        // The full frame an agent receives (the engine builds only the K rows observed).
        let mut full = SenseFrame::empty(i as u32);
        fill_frame(ep.engine().state(), ep.engine().scenario(), i, &mut full);
        let frame = &full;
        let partial = ep.engine().frame(i);
        assert_eq!(
            partial.neighbours(),
            &frame.neighbours()[..frame.neighbours().len().min(k)]
        );
        assert_eq!(obs.own_position_m[i * 3..i * 3 + 3], frame.own_position_m);
        assert_eq!(obs.goal_m[i * 3..i * 3 + 3], goal);
        let sensed = frame.neighbours();
        for j in 0..k {
            let row = &obs.neighbours_m[(i * k + j) * 3..(i * k + j) * 3 + 3];
            match sensed.get(j) {
                Some(nb) => {
                    assert_eq!(obs.neighbour_mask[i * k + j], 1);
                    assert_eq!(row, nb.relative_position_m);
                }
                None => {
                    assert_eq!(obs.neighbour_mask[i * k + j], 0);
                    assert_eq!(row, [0.0; 3]);
                }
            }
        }
        some_full |= sensed.len() > k;
        let beyond = sensed.len().saturating_sub(k) as u32 + frame.neighbours_dropped;
        assert_eq!(obs.neighbours_dropped[i], beyond);
        assert_eq!(obs.active[i], 1);
    }
    assert!(
        some_full,
        "the default scenario has a drone with more than {k} neighbours in range"
    );
}

#[test]
fn bad_input_is_refused_by_name_and_nan_is_never_applied() {
    let e = EnvSpec::new(
        None,
        EnvOptions {
            faults: vec!["stall:1@5+3".into()],
            ..short()
        },
    )
    .expect_err("a stall needs an agent process")
    .to_string();
    assert!(e.contains("stall:1@5+3") && e.contains("swarm run"), "{e}");
    let e = EnvSpec::new(
        None,
        EnvOptions {
            max_neighbours: Some(0),
            ..short()
        },
    )
    .expect_err("0 rows")
    .to_string();
    assert!(e.contains("max_neighbours"), "{e}");
    let e = EnvSpec::new(Some(std::path::Path::new("/nonexistent/s.toml")), short())
        .expect_err("no file")
        .to_string();
    assert!(e.contains("/nonexistent/s.toml"), "{e}");

    let mut batch = Batch::new(spec(short()), 2).expect("batch");
    assert!(
        batch.step(&[0.0; 6]).is_err(),
        "shape is checked before the reset"
    );
    batch.reset(&[1, 2]).expect("reset");
    let slots = batch.layout().slots();
    let e = batch
        .step(&vec![0.0; slots * 3 - 1])
        .expect_err("short")
        .to_string();
    assert!(e.contains(&format!("{}", slots * 3)), "{e}");
    let mut actions = vec![0.0; slots * 3];
    actions[0] = f64::NAN;
    actions[4] = f64::INFINITY;
    let before = batch.obs().own_position_m.clone();
    batch.step(&actions).expect("step");
    let out = batch.out();
    assert_eq!(out.rejected[0], 1, "drone 0's NaN is rejected");
    assert_eq!(out.rejected[1], 1, "drone 1's infinity is rejected");
    assert!(batch.obs().own_position_m.iter().all(|x| x.is_finite()));
    assert_eq!(
        batch.obs().own_position_m[..6],
        before[..6],
        "a rejected command holds the drone"
    );
}

#[test]
fn a_kill_loses_the_drone_after_its_tick_and_terminates_it() {
    let spec = spec(EnvOptions {
        faults: vec!["kill:2@4".into()],
        ..short()
    });
    let mut batch = Batch::new(spec, 1).expect("batch");
    batch.reset(&[1]).expect("reset");
    let n = batch.layout().drones;
    let zeros = vec![0.0; n * 3];
    for tick in 0..=4 {
        batch.step(&zeros).expect("step");
        let lost = batch.out().terminated[2] == 1;
        assert_eq!(lost, tick == 4, "tick {tick}");
        assert_eq!(batch.obs().active[2], u8::from(tick < 4));
    }
    assert_eq!(
        batch.out().terminated.iter().filter(|&&t| t == 1).count(),
        1
    );
}
