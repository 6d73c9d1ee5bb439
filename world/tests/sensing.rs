//! Sense frames: range, order, limits, who is sensed, grid = linear scan.
use nalgebra::Vector3;
use proptest::prelude::*;
use swarm_world::geometry::ObstacleField;
use swarm_world::protocol::{Neighbour, SenseFrame, MAX_NEIGHBOURS};
use swarm_world::scenario::{builtin_default, Scenario};
use swarm_world::sensing::{
    fill_frame, fill_frame_reusing, fill_frame_rows, fill_frame_with, SenseGrid, SenseScratch,
    SensorModel,
};
use swarm_world::sim::{step, Applied, SimState};

/// Each position moved by its step.
fn moved_by(positions: &[[f64; 3]], steps: &[[f64; 3]]) -> Vec<[f64; 3]> {
    positions
        .iter()
        .zip(steps)
        .map(|(p, d)| [p[0] + d[0], p[1] + d[1], p[2] + d[2]])
        .collect()
}

fn with_positions(positions: &[[f64; 3]], range_m: f64) -> (Scenario, SimState) {
    let mut s = builtin_default();
    s.obstacles.clear();
    s.starts_m = positions.to_vec();
    s.sensing_range_m = range_m;
    let st = SimState::new(&s);
    (s, st)
}

#[test]
fn nearest_first_ties_by_id_and_range_inclusive() {
    let (s, mut st) = with_positions(
        &[
            [10.0, 10.0, 5.0],
            [13.0, 10.0, 5.0],
            [10.0, 12.0, 5.0],
            [10.0, 8.0, 5.0],
            [10.0, 20.0, 5.0],
            [10.0, 20.01, 5.0],
        ],
        10.0,
    );
    st.tick = 7;
    st.sim_time_s = 0.7;
    let mut f = SenseFrame::empty(0);
    fill_frame(&st, &s, 0, &mut f);
    assert_eq!(f.tick, 7);
    assert_eq!(f.sim_time_s, 0.7);
    assert_eq!(f.own_position_m, [10.0, 10.0, 5.0]);
    let ids: Vec<u32> = f.neighbours().iter().map(|n| n.id).collect();
    assert_eq!(
        ids,
        vec![2, 3, 1, 4],
        "2 and 3 tie at 2 m; 4 is exactly at range; 5 beyond"
    );
    assert_eq!(f.neighbours()[0].relative_position_m, [0.0, 2.0, 0.0]);
    assert_eq!(f.neighbours_dropped, 0);
}

#[test]
fn landed_and_removed_are_not_sensed_lost_hovering_are() {
    let mut s = builtin_default();
    s.obstacles.clear();
    s.starts_m = vec![
        [10.0, 10.0, 5.0],
        [11.0, 10.0, 5.0],
        [12.0, 10.0, 5.0],
        [13.0, 10.0, 5.0],
    ];
    s.goal.centre_m = [11.0, 10.0, 5.0];
    s.goal.radius_m = 0.1;
    let field = ObstacleField::new(&s.obstacles);
    let mut st = SimState::new(&s);
    st.mark_lost(2);
    step(&mut st, &s, &field, &[Applied::Missing; 4]);
    assert!(!st.is_airborne(1), "drone 1 started in the goal and landed");
    let mut f = SenseFrame::empty(0);
    fill_frame(&st, &s, 0, &mut f);
    let ids: Vec<u32> = f.neighbours().iter().map(|n| n.id).collect();
    assert_eq!(ids, vec![2, 3]);
}

#[test]
fn crowds_are_cut_at_the_limit_and_counted() {
    let positions: Vec<[f64; 3]> = (0..300)
        .map(|k| {
            [
                5.0 + (k % 20) as f64 * 0.6,
                5.0 + (k / 20) as f64 * 0.6,
                5.0,
            ]
        })
        .collect();
    let (s, st) = with_positions(&positions, 100.0);
    let mut f = SenseFrame::empty(0);
    fill_frame(&st, &s, 150, &mut f);
    assert_eq!(f.neighbour_count as usize, MAX_NEIGHBOURS);
    assert_eq!(f.neighbours_dropped, 299 - MAX_NEIGHBOURS as u32);
    let d: Vec<f64> = f
        .neighbours()
        .iter()
        .map(|n| Vector3::from(n.relative_position_m).norm())
        .collect();
    assert!(d.windows(2).all(|w| w[0] <= w[1]));
    // The dropped ones are the farthest.
    let own = Vector3::from(positions[150]);
    let farthest_kept = d[d.len() - 1];
    let beyond = positions
        .iter()
        .filter(|p| (Vector3::from(**p) - own).norm() > farthest_kept)
        .count();
    assert!(beyond <= f.neighbours_dropped as usize);
    // A smaller frame later clears the stale slots.
    let (s2, st2) = with_positions(&positions[..3], 100.0);
    fill_frame(&st2, &s2, 0, &mut f);
    assert_eq!(f.neighbour_count, 2);
    assert!(f.neighbours[2..].iter().all(|n| *n == Neighbour::EMPTY));
}

#[test]
fn out_of_range_drone_gives_an_empty_frame() {
    let (s, st) = with_positions(&[[10.0, 10.0, 5.0], [11.0, 10.0, 5.0]], 10.0);
    let mut f = SenseFrame::empty(9);
    fill_frame(&st, &s, 9, &mut f);
    assert_eq!(f.neighbour_count, 0);
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    #[test]
    fn grid_and_linear_scan_agree(
        pts in prop::collection::vec(prop::array::uniform3(0.0..40.0f64), 2..200),
        range in 0.5..15.0f64,
        landed in prop::collection::vec(any::<bool>(), 200),
    ) {
        let (s, mut st) = with_positions(&pts, range);
        for (i, &l) in landed.iter().enumerate().take(pts.len()) {
            st.in_airspace[i] = !l || i == 0;
        }
        let grid = SenseGrid::new(&st, &s);
        for i in 0..pts.len() {
            let mut a = SenseFrame::empty(i as u32);
            let mut b = SenseFrame::empty(i as u32);
            fill_frame(&st, &s, i, &mut a);
            fill_frame_with(&st, &s, &SensorModel::Perfect, Some(&grid), i, &mut b);
            prop_assert_eq!(a.neighbours(), b.neighbours());
            prop_assert_eq!(a.neighbours_dropped, b.neighbours_dropped);
            let brute = (0..pts.len())
                .filter(|&j| j != i && st.in_airspace[j])
                .filter(|&j| (st.positions_m[j] - st.positions_m[i]).norm_squared() <= range * range)
                .count();
            prop_assert_eq!(a.neighbour_count as usize, brute.min(MAX_NEIGHBOURS));
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    /// A frame is built over last tick's, with the scratch's cached order of last tick (its
    /// neighbours are tried first, for a cheap sort): whatever the old frame held, and
    /// however far the drones moved, the new frame is the fresh one byte for byte.
    #[test]
    fn a_frame_rebuilt_over_the_last_one_is_the_fresh_frame(
        pts in prop::collection::vec(prop::array::uniform3(0.0..40.0f64), 2..120),
        moves in prop::collection::vec(prop::array::uniform3(-3.0..3.0f64), 120),
        garbage_ids in prop::collection::vec(0u32..300, 0..40),
        range in 0.5..30.0f64,
    ) {
        let (s, st) = with_positions(&pts, range);
        let moved = moved_by(&pts, &moves);
        let (s2, st2) = with_positions(&moved, range);
        let mut scratch = SenseScratch::default();
        for i in 0..pts.len() {
            let mut reused = SenseFrame::empty(i as u32);
            fill_frame_reusing(&st, &s, &SensorModel::Perfect, None, i, &mut reused, &mut scratch);
            if i % 2 == 1 {
                // An old frame with ids of no drone, repeats and the drone itself.
                for (k, &id) in garbage_ids.iter().enumerate() {
                    reused.neighbours[k].id = id;
                }
                reused.neighbours[garbage_ids.len()].id = i as u32;
                reused.neighbour_count = reused.neighbour_count.max(garbage_ids.len() as u32 + 1);
            }
            fill_frame_reusing(&st2, &s2, &SensorModel::Perfect, None, i, &mut reused, &mut scratch);
            let mut fresh = SenseFrame::empty(i as u32);
            fill_frame(&st2, &s2, i, &mut fresh);
            prop_assert_eq!(reused.neighbours(), fresh.neighbours());
            prop_assert_eq!(reused.neighbour_count, fresh.neighbour_count);
            prop_assert_eq!(reused.neighbours_dropped, fresh.neighbours_dropped);
            prop_assert!(reused.neighbours[reused.neighbour_count as usize..]
                .iter()
                .all(|nb| *nb == Neighbour::EMPTY));
        }
    }

    /// Frames of the nearest K built over last tick's cache (the threshold path: last tick's
    /// K nearest bound this tick's), as drones move, land and leave range, with and without
    /// the grid: each is the fresh full frame's first K rows, and the rest are counted.
    #[test]
    fn k_rows_over_last_ticks_cache_are_the_fresh_frames_first_rows(
        pts in prop::collection::vec(prop::array::uniform3(0.0..30.0f64), 2..150),
        moves in prop::collection::vec(prop::array::uniform3(-2.0..2.0f64), 150),
        landed in prop::collection::vec(0..8u8, 150),
        range in 2.0..25.0f64,
        rows in 1..20usize,
        with_grid in any::<bool>(),
    ) {
        let (s, st) = with_positions(&pts, range);
        let moved = moved_by(&pts, &moves);
        let (s2, mut st2) = with_positions(&moved, range);
        for (i, &l) in landed.iter().enumerate().take(pts.len()) {
            st2.in_airspace[i] = l != 0;
        }
        let (g1, g2) = (SenseGrid::new(&st, &s), SenseGrid::new(&st2, &s2));
        let mut scratch = SenseScratch::default();
        for i in 0..pts.len() {
            let mut frame = SenseFrame::empty(i as u32);
            let grid = |g| with_grid.then_some(g);
            let p = SensorModel::Perfect;
            fill_frame_rows(&st, &s, &p, grid(&g1), i, &mut frame, &mut scratch, rows);
            fill_frame_rows(&st2, &s2, &p, grid(&g2), i, &mut frame, &mut scratch, rows);
            let mut fresh = SenseFrame::empty(i as u32);
            fill_frame(&st2, &s2, i, &mut fresh);
            let kept = fresh.neighbours().len().min(rows);
            prop_assert_eq!(frame.neighbours(), &fresh.neighbours()[..kept]);
            prop_assert_eq!(
                frame.neighbours_dropped as usize,
                fresh.neighbours_dropped as usize + fresh.neighbours().len() - kept
            );
            prop_assert!(frame.neighbours[kept..].iter().all(|nb| *nb == Neighbour::EMPTY));
        }
    }
}

/// At N = 1024 with about 260 drones in range of each (the 255 cap applies) the grid gives
/// the linear scan's frames. Its speed is `world/benches/world.rs`'s `sensing` case.
#[test]
fn a_thousand_frames_with_the_grid_are_the_linear_scans() {
    let positions: Vec<[f64; 3]> = (0..1024)
        .map(|k| {
            [
                5.0 + (k % 32) as f64 * 1.5,
                5.0 + (k / 32 % 32) as f64 * 0.8,
                5.0,
            ]
        })
        .collect();
    let (s, st) = with_positions(&positions, 10.0);
    let grid = SenseGrid::new(&st, &s);
    let mut capped = 0;
    for i in 0..1024 {
        let mut a = SenseFrame::empty(i as u32);
        let mut b = SenseFrame::empty(i as u32);
        fill_frame(&st, &s, i, &mut a);
        fill_frame_with(&st, &s, &SensorModel::Perfect, Some(&grid), i, &mut b);
        assert_eq!(a.neighbours(), b.neighbours(), "drone {i}");
        assert_eq!(a.neighbours_dropped, b.neighbours_dropped, "drone {i}");
        capped += usize::from(b.neighbours_dropped > 0);
    }
    assert!(capped > 0, "the workload reaches the 255-neighbour cap");
}

/// Frames of the nearest K (a learner's environment, `Engine::set_frame_rows`) are a full
/// frame's first K rows, with the same dropped count and records, under noise, dropout
/// and delay bursts, as both engines fly the same commands.
#[test]
fn partial_frames_are_the_full_frames_first_rows() {
    use std::sync::Arc;
    use swarm_world::engine::{Engine, Stamps};
    use swarm_world::protocol::Command;
    use swarm_world::scenario::{load_str, Overrides, DEFAULT_TOML};
    use swarm_world::sensing::SensorFault;

    let overrides = Overrides {
        agents: Some(24),
        ..Overrides::default()
    };
    let scenario = Arc::new(load_str(DEFAULT_TOML, "default.toml", &overrides).expect("default"));
    let faults: Vec<SensorFault> = ["noise:0.05@0..40", "dropout:0.3@20..60", "delay:2@50..90"]
        .iter()
        .map(|f| {
            SensorFault::parse(f)
                .expect("parses")
                .expect("a sensor fault")
        })
        .collect();
    let rows = 5;
    let mut full = Engine::new(scenario.clone(), false);
    let mut partial = Engine::new(scenario.clone(), false);
    partial.set_frame_rows(rows);
    for e in [&mut full, &mut partial] {
        e.set_sensor_faults(faults.clone());
    }
    let n = scenario.drones();
    let stamps = vec![Stamps::default(); n];
    let mut truncated = 0;
    for _ in 0..100 {
        full.build_frames();
        partial.build_frames();
        let mut commands = Vec::with_capacity(n);
        for i in 0..n {
            let (a, b) = (full.frame(i), partial.frame(i));
            // What an observation of K rows takes (while dropout acts, both frames are full).
            let kept = a.neighbours().len().min(rows);
            assert_eq!(
                &a.neighbours()[..kept],
                &b.neighbours()[..kept.min(b.neighbours().len())],
                "drone {i} at tick {}",
                a.tick
            );
            assert!(b.neighbours().len() <= rows || (20..60).contains(&a.tick));
            let beyond = |f: &swarm_world::protocol::SenseFrame| {
                f.neighbours_dropped as usize + f.neighbours().len() - kept
            };
            assert_eq!(
                beyond(a),
                beyond(b),
                "drone {i}'s neighbours beyond the rows"
            );
            truncated += usize::from(a.neighbours().len() > rows);
            let goal = scenario.goal.centre_m;
            let p = a.own_position_m;
            let v = [goal[0] - p[0], goal[1] - p[1], goal[2] - p[2]].map(|x| x.clamp(-1.0, 1.0));
            commands.push(full.expects_command(i).then(|| Command {
                velocity_mps: v,
                ..Command::zero(i as u32, a.tick)
            }));
        }
        let (ra, _) = full.apply(&commands, &stamps, &[], 0);
        let (rb, _) = partial.apply(&commands, &stamps, &[], 0);
        let sensed = |r: &swarm_world::protocol::TickRecord| -> Vec<u32> {
            r.drones.iter().map(|d| d.sensed).collect()
        };
        assert_eq!(
            sensed(&ra),
            sensed(&rb),
            "the records' sensed counts at tick {}",
            ra.tick
        );
        assert_eq!(
            ra.drones.iter().map(|d| d.position_m).collect::<Vec<_>>(),
            rb.drones.iter().map(|d| d.position_m).collect::<Vec<_>>()
        );
        if full.is_finished() {
            break;
        }
    }
    assert!(
        truncated > 0,
        "some frames hold more than {rows} neighbours"
    );
}
