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
mod spec;
pub use fault::{
    distort_frame, keyed_uniform, max_delay, SensorFault, SensorFaultKind, MAX_SENSOR_DELAY_TICKS,
};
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
}

/// The key of a drone that is not a candidate (a NaN's key: no squared distance within range
/// has it).
const NOT_SENSED: u64 = u64::MAX;

/// A key whose unsigned order is `f64::total_cmp`'s (the same transformation as the
/// standard library's).
fn total_order_key(x: f64) -> u64 {
    let bits = x.to_bits();
    if bits >> 63 == 1 {
        !bits
    } else {
        bits | (1 << 63)
    }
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
    } = scratch;
    if keys.len() != n {
        keys.clear();
        keys.resize(n, NOT_SENSED);
    }
    if order.len() < n {
        order.resize_with(n, Vec::new);
    }
    let key_of = |j: usize| -> u64 {
        if j == drone || !state.is_airborne(j) {
            return NOT_SENSED;
        }
        let d2 = (state.positions_m[j] - own).norm_squared();
        if d2 <= range2 {
            total_order_key(d2)
        } else {
            NOT_SENSED
        }
    };
    // Every candidate's key, in one pass.
    near.clear();
    match grid {
        Some(g) => g.visit_near(&own, &mut |j| {
            keys[j] = key_of(j);
            near.push(j as u32);
        }),
        None => {
            for (j, k) in keys.iter_mut().enumerate() {
                *k = key_of(j);
            }
        }
    }
    // Last frame's drones first, in its order (drones move little in a tick, so the list is
    // nearly sorted and `keep_nearest_sorted` does about one comparison per drone: a full
    // sort of 63 took a third of a 64-drone tick), then those new in range. The sorted
    // result is the same whatever the starting order: (key, id) pairs are distinct.
    seen.clear();
    let last = &mut order[drone];
    for &j in last.iter() {
        if let Some(k) = keys.get_mut(j as usize) {
            if *k != NOT_SENSED {
                seen.push((*k, j));
                *k = NOT_SENSED;
            }
        }
    }
    // Taking a key resets it: between frames every key is NOT_SENSED.
    let mut take_new = |j: usize| {
        let k = std::mem::replace(&mut keys[j], NOT_SENSED);
        if k != NOT_SENSED {
            seen.push((k, j as u32));
        }
    };
    match grid {
        Some(_) => near.iter().for_each(|&j| take_new(j as usize)),
        None => (0..n).for_each(take_new),
    }
    let total_in_range = seen.len();
    // Only the nearest `rows` are kept, sorted.
    keep_nearest_sorted(seen, rows);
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

/// Keeps the `k` smallest of `items`, sorted: by insertion into a sorted prefix while that
/// stays cheap (a nearly sorted list: about one comparison per item, and an item beyond the
/// prefix's last is passed over), and by the standard selection and sort once the moves pass
/// a few per item (a shuffled list, e.g. the first frame).
fn keep_nearest_sorted<T: Ord + Copy>(items: &mut Vec<T>, k: usize) {
    let budget = 4 * items.len() + 16;
    let mut moves = 0;
    let mut m = 0; // items[..m]: the smallest so far, sorted
    for i in 0..items.len() {
        let x = items[i];
        if m == k {
            if k == 0 || x >= items[k - 1] {
                continue;
            }
            m -= 1; // the prefix's last drops out
        }
        let mut at = m;
        while at > 0 && items[at - 1] > x {
            items[at] = items[at - 1];
            at -= 1;
        }
        items[at] = x;
        m += 1;
        moves += m - 1 - at;
        if moves > budget {
            // items[..m] and items[i + 1..] still hold the smallest k: select among them.
            items.drain(m..=i);
            if items.len() > k {
                items.select_nth_unstable(k);
                items.truncate(k);
            }
            items.sort_unstable();
            return;
        }
    }
    items.truncate(m);
}

/// A uniform grid of the airborne drones with cells one sensing range wide, built once per
/// tick so each frame looks at 27 cells instead of every drone. Cells are a sorted `Vec`
/// (no hashing), so the build is deterministic.
#[derive(Debug, Clone, Default)]
pub struct SenseGrid {
    cell_m: f64,
    /// ((z, y, x) cell, drone), sorted.
    entries: Vec<([i64; 3], usize)>,
}

impl SenseGrid {
    /// Indexes the airborne drones of `state`.
    pub fn new(state: &SimState, scenario: &Scenario) -> SenseGrid {
        let mut grid = SenseGrid::default();
        grid.rebuild(state, scenario);
        grid
    }

    /// Re-indexes for `state`, reusing the entry list (no allocation once it is large enough).
    pub fn rebuild(&mut self, state: &SimState, scenario: &Scenario) {
        let r = scenario.sensing_range_m;
        // A hair wider than the range, so rounding in the division can never put two drones
        // within range two cells apart.
        let cell_m = if r.is_finite() && r > 0.0 {
            r * (1.0 + 1e-9)
        } else {
            1.0
        };
        self.cell_m = cell_m;
        self.entries.clear();
        self.entries.extend(
            (0..state.drones())
                .filter(|&i| state.is_airborne(i))
                .map(|i| {
                    let [x, y, z] = cell_of(&state.positions_m[i], cell_m);
                    ([z, y, x], i)
                }),
        );
        self.entries.sort_unstable();
    }

    /// Calls `f` with every indexed drone in the 27 cells around `p` (a superset of those
    /// within one cell width).
    fn visit_near(&self, p: &Vector3<f64>, f: &mut impl FnMut(usize)) {
        let [x, y, z] = cell_of(p, self.cell_m);
        for dz in -1..=1 {
            for dy in -1..=1 {
                // Keys are (z, y, x): the three cells x−1..x+1 of one (y, z) row are one run.
                let (Some(cz), Some(cy)) = (z.checked_add(dz), y.checked_add(dy)) else {
                    continue;
                };
                let lo = [cz, cy, x.saturating_sub(1)];
                let hi = [cz, cy, x.saturating_add(1)];
                let start = self.entries.partition_point(|(k, _)| *k < lo);
                for (k, i) in &self.entries[start..] {
                    if *k > hi {
                        break;
                    }
                    f(*i);
                }
            }
        }
    }
}

/// The (x, y, z) cell of `p`. `as` saturates, so far-away or non-finite positions still get
/// a cell.
fn cell_of(p: &Vector3<f64>, cell_m: f64) -> [i64; 3] {
    [
        (p.x / cell_m).floor() as i64,
        (p.y / cell_m).floor() as i64,
        (p.z / cell_m).floor() as i64,
    ]
}

#[cfg(test)]
mod tests {
    use super::{fill_frame, fill_frame_reusing, keep_nearest_sorted, total_order_key};
    use super::{SenseFrame, SenseGrid, SenseScratch, SensorModel};
    use crate::scenario::builtin_default;
    use crate::sim::SimState;

    /// The starting order is a cache: ids of no drone, repeats, the drone itself, drones out
    /// of range, give the same frames as an empty one, with and without the grid.
    #[test]
    fn any_cached_order_gives_the_fresh_frames() {
        let mut scenario = builtin_default();
        scenario.sensing_range_m = 12.0;
        let state = SimState::new(&scenario);
        let n = state.drones();
        assert!(n > 4, "the default scenario has drones");
        let grid = SenseGrid::new(&state, &scenario);
        for with_grid in [false, true] {
            let mut scratch = SenseScratch {
                order: (0..n)
                    .map(|i| {
                        let mut ids: Vec<u32> = (0..n as u32).rev().collect();
                        ids.extend([i as u32, 5000, 0, 0, n as u32]);
                        ids
                    })
                    .collect(),
                ..SenseScratch::default()
            };
            for i in 0..n {
                let mut cached = SenseFrame::empty(i as u32);
                let g = with_grid.then_some(&grid);
                fill_frame_reusing(
                    &state,
                    &scenario,
                    &SensorModel::Perfect,
                    g,
                    i,
                    &mut cached,
                    &mut scratch,
                );
                let mut fresh = SenseFrame::empty(i as u32);
                fill_frame(&state, &scenario, i, &mut fresh);
                assert_eq!(
                    cached.neighbours(),
                    fresh.neighbours(),
                    "drone {i}, grid {with_grid}"
                );
                assert_eq!(cached.neighbours_dropped, fresh.neighbours_dropped);
            }
        }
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
