//! The loss metrics on hand-built tick records: each class constructed on purpose, the onset
//! taken at the window's start, the depth of an episode, the clearance check.
use swarm_world::monitor::LossClass;
use swarm_world::protocol::{CommandRecord, DroneRecord, Event, TickRecord, DRONE_FLYING};
use swarm_world::scenario::{load_str, Overrides, Scenario};

use crate::metrics::{Metrics, MetricsAccumulator};

fn scenario(obstacles: &str) -> Scenario {
    let text = format!(
        "dt_s = 0.1\nr_min_m = 0.5\nv_max_mps = 2.0\n[arena]\nmin_m = [0.0, 0.0, 0.0]\nmax_m = [100.0, 100.0, 20.0]\n[drones]\nstarts_m = [[10.0, 10.0, 5.0], [10.0, 20.0, 5.0]]\n[goal]\ncentre_m = [90.0, 50.0, 5.0]\nradius_m = 1.0\n[policy]\ntracking_margin_m = 0.1\n{obstacles}"
    );
    load_str(&text, "t.toml", &Overrides::default()).unwrap_or_else(|e| panic!("{e}"))
}

type Leg = ([f64; 3], [f64; 3]);

fn record(tick: u64, legs: [Leg; 2], events: Vec<Event>) -> TickRecord {
    TickRecord {
        tick,
        sim_time_s: tick as f64 * 0.1,
        drones: legs
            .iter()
            .map(|(from, bend)| DroneRecord {
                position_m: *from,
                velocity_mps: [0.0; 3],
                status: DRONE_FLYING,
                command: Some(CommandRecord {
                    velocity_mps: [0.0; 3],
                    bend_m: *bend,
                    status: 0,
                    alpha_mps: 0.0,
                    slack: 0.0,
                    later_bends_m: [[0.0; 3]; 3],
                    bend_count: 1,
                }),
                sensed: 0,
                neighbours: Vec::new(),
                timestamps_ns: [0; 4],
            })
            .collect(),
        events,
        world_step_ns: 0,
        makespan_ns: 0,
        min_separation_m: f64::INFINITY,
        min_obstacle_clearance_m: f64::INFINITY,
    }
}

fn loss(distance_m: f64) -> Event {
    Event::SeparationLoss {
        a: 0,
        b: 1,
        distance_m,
    }
}

/// Legs `onset` for ticks 0..5, then legs 3 m apart (class `apart` had they been used) and a
/// loss at tick 5, then the pair at `after_m` centre distances.
fn fly(s: &Scenario, onset: [Leg; 2], after_m: &[f64]) -> Metrics {
    let mut acc = MetricsAccumulator::new(s);
    for t in 0..5 {
        acc.absorb(&record(t, onset, Vec::new()));
    }
    let late = [
        ([50.0, 50.0, 5.0], [60.0, 50.0, 5.0]),
        ([50.0, 53.0, 5.0], [60.0, 53.0, 5.0]),
    ];
    acc.absorb(&record(5, late, vec![loss(0.45)]));
    for (k, d) in after_m.iter().enumerate() {
        let legs = [
            ([50.0, 50.0, 5.0], [60.0, 50.0, 5.0]),
            ([50.0, 50.0 + d, 5.0], [60.0, 50.0 + d, 5.0]),
        ];
        acc.absorb(&record(6 + k as u64, legs, Vec::new()));
    }
    acc.finish()
}

fn one_loss_of(onset: [Leg; 2]) -> LossClass {
    let m = fly(&scenario(""), onset, &[]);
    assert_eq!(m.collisions_drone_drone, 1);
    assert_eq!(m.monitor.loss_classes.total(), m.collisions_drone_drone);
    let r = &m.monitor.loss_records[0];
    assert_eq!(
        r.onset_tick,
        Some(0),
        "the window's first tick is the onset"
    );
    assert_eq!(m.monitor.loss_classes.get(r.class), 1);
    r.class
}

#[test]
fn each_loss_class_is_recognised_at_the_onset() {
    // An X in the plane z = 5.
    let crossing = [
        ([0.0, 0.0, 5.0], [8.0, 8.0, 5.0]),
        ([0.0, 8.0, 5.0], [8.0, 0.0, 5.0]),
    ];
    assert_eq!(one_loss_of(crossing), LossClass::Crossing);
    // Both to the goal from 10 m apart.
    let shared = [
        ([10.0, 10.0, 5.0], [90.0, 50.0, 5.0]),
        ([10.0, 20.0, 5.0], [90.0, 50.0, 5.0]),
    ];
    assert_eq!(one_loss_of(shared), LossClass::SharedBend);
    // Converging legs whose bends are 0.3 m apart: near, not crossing.
    let near = [
        ([10.0, 10.0, 5.0], [30.0, 15.0, 5.0]),
        ([10.0, 20.0, 5.0], [30.0, 15.3, 5.0]),
    ];
    assert_eq!(one_loss_of(near), LossClass::NearLegs);
    // Parallel legs 2 m apart.
    let apart = [
        ([10.0, 10.0, 5.0], [30.0, 10.0, 5.0]),
        ([10.0, 12.0, 5.0], [30.0, 12.0, 5.0]),
    ];
    assert_eq!(one_loss_of(apart), LossClass::Apart);
}

#[test]
fn an_episode_has_depth_and_ends_above_the_hysteresis() {
    let onset = [
        ([10.0, 10.0, 5.0], [90.0, 50.0, 5.0]),
        ([10.0, 20.0, 5.0], [90.0, 50.0, 5.0]),
    ];
    // 0.3 and 0.4 below r_min, 0.52 inside the band, 0.6 ends it; 0.2 later is no new
    // episode of the metrics (the world would have sent a new loss event).
    let m = fly(&scenario(""), onset, &[0.3, 0.52, 0.4, 0.6, 0.2]);
    let r = &m.monitor.loss_records[0];
    assert_eq!(r.episode_ticks, 3, "{r:?}");
    assert!((r.episode_min_distance_m - 0.3).abs() < 1e-9, "{r:?}");
    let d = m.monitor.loss_depth;
    assert_eq!(d.pair_ticks, 3);
    assert_eq!(d.max_episode_ticks, 3);
    assert_eq!(
        (d.below_0_9_r_min, d.below_0_7_r_min, d.below_0_5_r_min),
        (1, 1, 0)
    );
}

#[test]
fn visibility_is_checked_at_the_clearance_as_well() {
    // Crossing legs; a sphere whose surface is 0.55 m from D_1 → S_0: D_1 sees S_0 at r_min
    // (0.5) but not at the planner's clearance (0.6).
    let crossing = [
        ([0.0, 0.0, 5.0], [8.0, 8.0, 5.0]),
        ([0.0, 8.0, 5.0], [8.0, 0.0, 5.0]),
    ];
    // D_1 → S_0 is (0, 8, 5) → (8, 8, 5), the line y = 8: a ball at y = 9.05, r = 0.5.
    let ball = "[[obstacles]]\nkind = \"sphere\"\ncentre_m = [4.0, 9.05, 5.0]\nradius_m = 0.5\n";
    let m = fly(&scenario(ball), crossing, &[]);
    let c = m.monitor.clearance_conditions;
    assert!((c.clearance_m - 0.6).abs() < 1e-12);
    assert_eq!(c.violations, 5, "five ticks of the crossing legs: {c:?}");
    assert_eq!(c.violation_pairs, 1);
    assert_eq!(c.losses_with_violation, 1);
    assert!(m.monitor.loss_records[0].clearance_violation);
    // Without the ball, no violation at either radius.
    let m = fly(&scenario(""), crossing, &[]);
    assert_eq!(m.monitor.clearance_conditions.violations, 0);
}

#[test]
fn the_summary_sentence_names_every_class() {
    let mut c = super::LossClasses::default();
    for k in [
        LossClass::SharedBend,
        LossClass::SharedBend,
        LossClass::NearLegs,
        LossClass::Crossing,
    ] {
        c.add(k);
    }
    assert_eq!(
        c.sentence(),
        "4 losses: 1 crossing, 2 shared bend, 1 near legs, 0 apart"
    );
    c.add(LossClass::NoLegs);
    assert!(c.sentence().ends_with(", 1 no legs"), "{}", c.sentence());
}
