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
    let mut seen: Vec<(f64, usize, Vector3<f64>)> = Vec::new();
    let mut consider = |j: usize| {
        if j != drone && state.is_airborne(j) {
            let rel = state.positions_m[j] - own;
            let d2 = rel.norm_squared();
            if d2 <= range2 {
                seen.push((d2, j, rel));
            }
        }
    };
    match grid {
        Some(g) => g.visit_near(&own, &mut consider),
        None => (0..state.drones()).for_each(&mut consider),
    }
    let order = |a: &(f64, usize, Vector3<f64>), b: &(f64, usize, Vector3<f64>)| {
        a.0.total_cmp(&b.0).then(a.1.cmp(&b.1))
    };
    let total_in_range = seen.len();
    // Only the nearest MAX_NEIGHBOURS need sorting.
    if seen.len() > MAX_NEIGHBOURS {
        seen.select_nth_unstable_by(MAX_NEIGHBOURS, order);
        seen.truncate(MAX_NEIGHBOURS);
    }
    seen.sort_unstable_by(order);
    let mut count = 0;
    for &(_, j, rel) in seen.iter().take(MAX_NEIGHBOURS) {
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
    frame.neighbours_dropped = total_in_range.saturating_sub(MAX_NEIGHBOURS) as u32;
    if previous > count {
        frame.neighbours[count..previous].fill(Neighbour::EMPTY);
    }
}

/// A uniform grid of the airborne drones with cells one sensing range wide, built once per
/// tick so each frame looks at 27 cells instead of every drone. Cells are a sorted `Vec`
/// (no hashing), so the build is deterministic.
#[derive(Debug, Clone)]
pub struct SenseGrid {
    cell_m: f64,
    /// ((z, y, x) cell, drone), sorted.
    entries: Vec<([i64; 3], usize)>,
}

impl SenseGrid {
    /// Indexes the airborne drones of `state`.
    pub fn new(state: &SimState, scenario: &Scenario) -> SenseGrid {
        let r = scenario.sensing_range_m;
        // A hair wider than the range, so rounding in the division can never put two drones
        // within range two cells apart.
        let cell_m = if r.is_finite() && r > 0.0 {
            r * (1.0 + 1e-9)
        } else {
            1.0
        };
        let mut entries: Vec<([i64; 3], usize)> = (0..state.drones())
            .filter(|&i| state.is_airborne(i))
            .map(|i| {
                let [x, y, z] = cell_of(&state.positions_m[i], cell_m);
                ([z, y, x], i)
            })
            .collect();
        entries.sort_unstable();
        SenseGrid { cell_m, entries }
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
