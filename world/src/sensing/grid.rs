//! The sensing grid: a uniform grid of the airborne drones, for frames at large N.
use nalgebra::Vector3;

use crate::scenario::Scenario;
use crate::sim::SimState;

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
    pub(super) fn visit_near(&self, p: &Vector3<f64>, f: &mut impl FnMut(usize)) {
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
