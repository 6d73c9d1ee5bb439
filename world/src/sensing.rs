//! Per-drone sense frames: the drone's own position and the relative positions of the
//! airborne drones within sensing range, nearest first (ties by id), at most
//! [`MAX_NEIGHBOURS`]. Pure: the frame depends only on the state, so every mode builds the
//! same bytes.
//!
//! Arrived-and-landed and removed drones are not sensed; hovering or drifting lost drones
//! are (they are still in the air). [`SensorModel`] is the hook for noise, dropout and delay.
use nalgebra::Vector3;

use crate::protocol::{Neighbour, SenseFrame, MAX_NEIGHBOURS};
use crate::scenario::Scenario;
use crate::sim::SimState;

mod fault;
mod grid;
mod select;
mod spec;
pub use fault::{
    distort_frame, keyed_uniform, max_delay, SensorFault, SensorFaultKind, MAX_SENSOR_DELAY_TICKS,
};
pub use grid::SenseGrid;
use select::{every_in_range, nearest_by_distances, nearest_in_cells, Ranger, NOT_SENSED};
pub use spec::{SensorFaultError, SensorFaultProblem, SENSOR_FAULT_GRAMMAR};

/// How the sensor distorts what it sees. Only `Perfect` exists today; noise, dropout and
/// delay will be variants whose draws are keyed by (scenario seed, drone, tick), applied in
/// [`SensorModel::observe`] after range selection.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum SensorModel {
    /// Exact relative positions, nothing dropped.
    #[default]
    Perfect,
}

impl SensorModel {
    /// What drone `drone` reports for neighbour `other` at relative position `rel`, or None
    /// if the sensor misses it this tick.
    fn observe(&self, _drone: usize, _other: usize, rel: Vector3<f64>) -> Option<[f64; 3]> {
        match self {
            SensorModel::Perfect => Some([rel.x, rel.y, rel.z]),
        }
    }
}

/// Fills `frame` for `drone` with a perfect sensor; see [`fill_frame_with`].
pub fn fill_frame(state: &SimState, scenario: &Scenario, drone: usize, frame: &mut SenseFrame) {
    fill_frame_with(state, scenario, &SensorModel::Perfect, None, drone, frame);
}

/// Fills `frame` for `drone`: tick, sim time, own position, neighbours in range (nearest
/// first, ties by id), `neighbours_dropped` for those that did not fit. Leaves
/// `world_send_ns` and `flags` to the caller. With a [`SenseGrid`] built for this state the
/// search is local; without it, a linear scan. Both give identical frames.
pub fn fill_frame_with(
    state: &SimState,
    scenario: &Scenario,
    model: &SensorModel,
    grid: Option<&SenseGrid>,
    drone: usize,
    frame: &mut SenseFrame,
) {
    let mut scratch = SenseScratch::default();
    fill_frame_reusing(state, scenario, model, grid, drone, frame, &mut scratch);
}

/// The candidate list of [`fill_frame_reusing`], kept across frames so that building a frame
/// allocates nothing once it has grown to the largest neighbourhood.
#[derive(Debug, Clone, Default)]
pub struct SenseScratch {
    /// (order key of the squared distance, drone) of the drones in range: sorting 16-byte
    /// integer pairs is the order of `(d², drone)` under `f64::total_cmp`, at half the cost
    /// of sorting the positions along.
    seen: Vec<(u64, u32)>,
    /// Per drone j, the order key of its squared distance to the drone whose frame is being
    /// built, or [`NOT_SENSED`] (out of range, not airborne, itself, or already listed).
    keys: Vec<u64>,
    /// The drones the grid offered (with a grid only).
    near: Vec<u32>,
    /// Per drone, the ids of its last frame's drones in range, nearest first: this frame's
    /// starting order (a cache: any content gives the same frames).
    order: Vec<Vec<u32>>,
    /// One bit per drone: the cached drones of the frame being built (grid frames).
    listed: Vec<u64>,
    /// Per drone, the squared distance to the frame's drone, NaN when not sensed (frames
    /// without a grid).
    d2s: Vec<f64>,
}

/// [`fill_frame_with`] with a reusable candidate list (the same frame, bit for bit).
pub fn fill_frame_reusing(
    state: &SimState,
    scenario: &Scenario,
    model: &SensorModel,
    grid: Option<&SenseGrid>,
    drone: usize,
    frame: &mut SenseFrame,
    scratch: &mut SenseScratch,
) {
    fill_frame_rows(
        state,
        scenario,
        model,
        grid,
        drone,
        frame,
        scratch,
        MAX_NEIGHBOURS,
    );
}

/// [`fill_frame_reusing`] keeping only the nearest `rows` (at most [`MAX_NEIGHBOURS`]): the
/// first `rows` rows of the full frame, bit for bit, with the others counted in
/// `neighbours_dropped`. A learner's environment that observes K neighbours builds K rows
/// instead of every drone in range (with a [`SensorModel`] that drops rows, the nearest
/// `rows` kept are not the full frame's first `rows`: use [`MAX_NEIGHBOURS`] then).
#[allow(clippy::too_many_arguments)]
pub fn fill_frame_rows(
    state: &SimState,
    scenario: &Scenario,
    model: &SensorModel,
    grid: Option<&SenseGrid>,
    drone: usize,
    frame: &mut SenseFrame,
    scratch: &mut SenseScratch,
    rows: usize,
) {
    let rows = rows.min(MAX_NEIGHBOURS);
    let previous = (frame.neighbour_count as usize).min(MAX_NEIGHBOURS);
    frame.tick = state.tick;
    frame.sim_time_s = state.sim_time_s;
    frame.drone = drone as u32;
    let Some(own) = state.positions_m.get(drone).copied() else {
        frame.neighbour_count = 0;
        frame.neighbours_dropped = 0;
        frame.neighbours[..previous].fill(Neighbour::EMPTY);
        return;
    };
    frame.own_position_m = [own.x, own.y, own.z];
    let range2 = scenario.sensing_range_m * scenario.sensing_range_m;
    let n = state.drones();
    let SenseScratch {
        seen,
        keys,
        near,
        order,
        listed,
        d2s,
    } = scratch;
    if keys.len() != n {
        keys.clear();
        keys.resize(n, NOT_SENSED);
    }
    if order.len() < n {
        order.resize_with(n, Vec::new);
    }
    let ranger = Ranger::new(state, own, range2, drone);
    let last = &mut order[drone];
    let cached = match grid {
        Some(g) => nearest_in_cells(&ranger, g, &own, n, last, rows, seen, listed),
        None => nearest_by_distances(&ranger, last, rows, seen, d2s),
    };
    let total_in_range = cached.unwrap_or_else(|| {
        let grid = grid.map(|g| (g, &own));
        every_in_range(&ranger, grid, n, keys, near, last, rows, seen)
    });
    last.clear();
    last.extend(seen.iter().map(|&(_, j)| j));
    let mut count = 0;
    for &(_, j) in seen.iter() {
        let j = j as usize;
        // The same subtraction as when it was measured: the same bits.
        let rel = state.positions_m[j] - own;
        if let Some(relative_position_m) = model.observe(drone, j, rel) {
            frame.neighbours[count] = Neighbour {
                id: j as u32,
                _reserved: 0,
                relative_position_m,
            };
            count += 1;
        }
    }
    frame.neighbour_count = count as u32;
    frame.neighbours_dropped = total_in_range.saturating_sub(rows) as u32;
    if previous > count {
        frame.neighbours[count..previous].fill(Neighbour::EMPTY);
    }
}

#[cfg(test)]
mod tests {
    use super::select::{keep_nearest_sorted, total_order_key};
    use super::{fill_frame, fill_frame_rows};
    use super::{SenseFrame, SenseGrid, SenseScratch, SensorModel, MAX_NEIGHBOURS};
    use crate::scenario::builtin_default;
    use crate::sim::SimState;

    /// The starting order is a cache: ids of no drone, repeats, the drone itself, drones out
    /// of range, give the same frames as an empty one, with and without the grid, for full
    /// frames and for the nearest K (whose threshold path reads the cache's first K).
    #[test]
    fn any_cached_order_gives_the_fresh_frames() {
        let mut scenario = builtin_default();
        scenario.sensing_range_m = 12.0;
        let state = SimState::new(&scenario);
        let n = state.drones();
        assert!(n > 4, "the default scenario has drones");
        let grid = SenseGrid::new(&state, &scenario);
        let caches: [&dyn Fn(usize) -> Vec<u32>; 4] = [
            &|i| {
                let mut ids: Vec<u32> = (0..n as u32).rev().collect();
                ids.extend([i as u32, 5000, 0, 0, n as u32]);
                ids
            },
            &|_| (0..2 * n as u32).map(|k| k / 2).collect(),
            &|i| [i as u32, 5000].into_iter().chain(0..n as u32).collect(),
            &|i| (0..n as u32).filter(|&j| j != i as u32).collect(),
        ];
        let mut threshold_frames = 0;
        for cache in caches {
            for with_grid in [false, true] {
                for rows in [MAX_NEIGHBOURS, 1, 3, n / 2] {
                    let mut scratch = SenseScratch {
                        order: (0..n).map(cache).collect(),
                        ..SenseScratch::default()
                    };
                    for i in 0..n {
                        let mut cached = SenseFrame::empty(i as u32);
                        let g = with_grid.then_some(&grid);
                        let model = SensorModel::Perfect;
                        fill_frame_rows(
                            &state,
                            &scenario,
                            &model,
                            g,
                            i,
                            &mut cached,
                            &mut scratch,
                            rows,
                        );
                        let mut fresh = SenseFrame::empty(i as u32);
                        fill_frame(&state, &scenario, i, &mut fresh);
                        let kept = fresh.neighbours().len().min(rows);
                        assert_eq!(
                            cached.neighbours(),
                            &fresh.neighbours()[..kept],
                            "drone {i}, grid {with_grid}, {rows} rows"
                        );
                        assert_eq!(
                            cached.neighbours_dropped as usize,
                            fresh.neighbours_dropped as usize + fresh.neighbours().len() - kept
                        );
                        threshold_frames += usize::from(kept == rows);
                    }
                    assert!(scratch.listed.iter().all(|&w| w == 0), "bits cleared");
                }
            }
        }
        assert!(
            threshold_frames > 0,
            "some frames have at least as many drones in range as rows (the bound's path)"
        );
    }

    #[test]
    fn the_nearest_are_kept_sorted_from_every_order() {
        // Sorted, one swap, a block moved, reversed, and pseudo-random shuffles of each
        // length, kept whole or in part: the insertion path, the budget's fallback, and
        // both at the edges.
        let mut state = 0x9E37_79B9_7F4A_7C15u64;
        let mut next = move || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            state
        };
        for len in 0..80usize {
            let sorted: Vec<(u64, u32)> = (0..len).map(|k| (k as u64 / 3, k as u32)).collect();
            let mut cases = vec![sorted.clone(), sorted.iter().rev().copied().collect()];
            if len > 1 {
                let mut swapped = sorted.clone();
                swapped.swap(len / 2, len / 2 - 1);
                cases.push(swapped);
                let mut rotated = sorted.clone();
                rotated.rotate_left(len / 3);
                cases.push(rotated);
            }
            for _ in 0..4 {
                let mut shuffled = sorted.clone();
                for i in (1..len).rev() {
                    shuffled.swap(i, (next() % (i as u64 + 1)) as usize);
                }
                cases.push(shuffled);
            }
            for case in cases {
                for k in [0, 1, len / 2, len.saturating_sub(1), len, len + 3] {
                    let mut kept = case.clone();
                    keep_nearest_sorted(&mut kept, k);
                    assert_eq!(kept, sorted[..k.min(len)], "length {len}, k {k}");
                }
            }
        }
    }

    #[test]
    fn the_order_key_sorts_as_total_cmp() {
        let xs = [
            0.0,
            -0.0,
            1e-300,
            f64::MIN_POSITIVE,
            0.5,
            1.0,
            2.25,
            1e300,
            f64::INFINITY,
            f64::NAN,
            -1.0,
            f64::NEG_INFINITY,
            -f64::NAN,
        ];
        for a in xs {
            for b in xs {
                assert_eq!(
                    total_order_key(a).cmp(&total_order_key(b)),
                    a.total_cmp(&b),
                    "{a} vs {b}"
                );
            }
        }
    }
}
