//! Sense frames: range, order, limits, who is sensed, grid = linear scan.
use nalgebra::Vector3;
use proptest::prelude::*;
use swarm_world::geometry::ObstacleField;
use swarm_world::protocol::{Neighbour, SenseFrame, MAX_NEIGHBOURS};
use swarm_world::scenario::{builtin_default, Scenario};
use swarm_world::sensing::{fill_frame, fill_frame_with, SenseGrid, SensorModel};
use swarm_world::sim::{step, Applied, SimState};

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
