//! Which drones a frame lists: the nearest `rows` in range, by (squared distance, id), and
//! how many are in range. Three ways to the same answer, bit for bit:
//! - [`nearest_by_distances`] (no grid) and [`nearest_in_cells`] (grid): last frame's nearest
//!   `rows`, still in range, bound this frame's, so one pass counts and adds the few below
//!   that bound (nearly every frame);
//! - [`every_in_range`]: every drone in range, when the cache does not give `rows` drones
//!   (the first frame, a neighbour left, full frames).
use nalgebra::Vector3;

use super::SenseGrid;
use crate::sim::SimState;

/// The key of a drone that is not a candidate (a NaN's key: no squared distance within range
/// has it).
pub(super) const NOT_SENSED: u64 = u64::MAX;

/// A key whose unsigned order is `f64::total_cmp`'s (the same transformation as the
/// standard library's).
pub(super) fn total_order_key(x: f64) -> u64 {
    let bits = x.to_bits();
    if bits >> 63 == 1 {
        !bits
    } else {
        bits | (1 << 63)
    }
}

/// The squared distance of a [`total_order_key`] of a non-negative number.
fn from_order_key(key: u64) -> f64 {
    f64::from_bits(key ^ (1 << 63))
}

/// One frame's candidates: a drone is sensed when it is airborne, not the frame's own drone,
/// and within range; its key is its squared distance's [`total_order_key`], the same bits
/// whichever way the frame is built.
pub(super) struct Ranger<'a> {
    positions_m: &'a [Vector3<f64>],
    airborne: &'a [bool],
    own_m: Vector3<f64>,
    range2_m2: f64,
    drone: usize,
}

impl<'a> Ranger<'a> {
    pub(super) fn new(
        state: &'a SimState,
        own_m: Vector3<f64>,
        range2_m2: f64,
        drone: usize,
    ) -> Self {
        // A drone without an airspace entry is not airborne (`SimState::is_airborne`).
        let m = state.positions_m.len().min(state.in_airspace.len());
        Ranger {
            positions_m: &state.positions_m[..m],
            airborne: &state.in_airspace[..m],
            own_m,
            range2_m2,
            drone,
        }
    }

    /// The squared distance to drone `j` if it is sensed, else NaN. Without branches: in a
    /// shuffled swarm the range test goes either way, and a branch mispredicted for about
    /// every other drone.
    #[inline(always)]
    fn d2_or_nan(&self, j: usize, p: &Vector3<f64>, airborne: bool) -> f64 {
        let d2 = (p - self.own_m).norm_squared();
        let sensed = (j != self.drone) & airborne & (d2 <= self.range2_m2);
        if sensed {
            d2
        } else {
            f64::NAN
        }
    }

    /// Drone `j`'s key, or [`NOT_SENSED`].
    #[inline(always)]
    pub(super) fn key(&self, j: usize) -> u64 {
        let (Some(p), Some(&airborne)) = (self.positions_m.get(j), self.airborne.get(j)) else {
            return NOT_SENSED;
        };
        let d2 = self.d2_or_nan(j, p, airborne);
        if d2.is_nan() {
            NOT_SENSED
        } else {
            total_order_key(d2)
        }
    }
}

/// The no-grid frame when last frame's nearest `rows` are all still sensed: every drone's
/// squared distance in one pass without branches (`d2s`, NaN for those not sensed), the count
/// in range, the cached drones' keys, sorted (their largest is the bound), and the drones
/// below the bound added to `seen`. Returns the number in range with `seen` the nearest
/// `rows`, sorted; None when the cache does not give `rows` distinct sensed drones.
pub(super) fn nearest_by_distances(
    ranger: &Ranger,
    last: &[u32],
    rows: usize,
    seen: &mut Vec<(u64, u32)>,
    d2s: &mut Vec<f64>,
) -> Option<usize> {
    seen.clear();
    if rows == 0 || last.len() < rows {
        return None;
    }
    d2s.clear();
    d2s.extend(
        ranger
            .positions_m
            .iter()
            .zip(ranger.airborne)
            .enumerate()
            .map(|(j, (p, &airborne))| ranger.d2_or_nan(j, p, airborne)),
    );
    let total = d2s.iter().filter(|d| !d.is_nan()).count();
    for &j in &last[..rows] {
        // Not sensed, an id of no drone, or a repeat (the cache may hold anything): a taken
        // drone's distance is set to NaN.
        let d = d2s.get_mut(j as usize).filter(|d| !d.is_nan())?;
        seen.push((total_order_key(*d), j));
        *d = f64::NAN;
    }
    // Nearly sorted: drones move little in a tick (a pair or two swap).
    insertion_sort(seen);
    let bound = seen[rows - 1];
    let bound_d2 = from_order_key(bound.0);
    // In about two frames of three no drone came closer than the bound.
    if d2s.iter().fold(false, |any, &d| any | (d <= bound_d2)) {
        for (j, &d) in d2s.iter().enumerate() {
            if d <= bound_d2 && (total_order_key(d), j as u32) < bound {
                seen.push((total_order_key(d), j as u32));
            }
        }
        insertion_sort(seen);
        seen.truncate(rows);
    }
    Some(total)
}

/// [`nearest_by_distances`] over the grid's cells around the drone: the cached drones are
/// marked in `listed` (one bit per drone) instead, since only the cells' drones are visited.
#[allow(clippy::too_many_arguments)]
pub(super) fn nearest_in_cells(
    ranger: &Ranger,
    grid: &SenseGrid,
    own_m: &Vector3<f64>,
    n: usize,
    last: &[u32],
    rows: usize,
    seen: &mut Vec<(u64, u32)>,
    listed: &mut Vec<u64>,
) -> Option<usize> {
    seen.clear();
    if rows == 0 || last.len() < rows {
        return None;
    }
    listed.resize(n.div_ceil(64), 0);
    let bit = |j: usize| (j / 64, 1u64 << (j % 64));
    for &j in &last[..rows] {
        let j = j as usize;
        let k = if j < n { ranger.key(j) } else { NOT_SENSED };
        if k == NOT_SENSED || listed[bit(j).0] & bit(j).1 != 0 {
            for &(_, i) in seen.iter() {
                listed[bit(i as usize).0] = 0;
            }
            seen.clear();
            return None;
        }
        listed[bit(j).0] |= bit(j).1;
        seen.push((k, j as u32));
    }
    insertion_sort(seen);
    let bound = seen[rows - 1];
    let mut total = 0;
    grid.visit_near(own_m, &mut |j| {
        let k = ranger.key(j);
        total += usize::from(k != NOT_SENSED);
        let unlisted = listed.get(bit(j).0).is_some_and(|w| w & bit(j).1 == 0);
        if (k, j as u32) < bound && unlisted {
            seen.push((k, j as u32));
        }
    });
    for &(_, j) in &seen[..rows] {
        listed[bit(j as usize).0] = 0;
    }
    insertion_sort(seen);
    seen.truncate(rows);
    Some(total)
}

/// Every drone in range into `seen`, last frame's first, in its order (drones move little in
/// a tick, so the list is nearly sorted and `keep_nearest_sorted` does about one comparison
/// per drone: a full sort of 63 took a third of a 64-drone tick), then those new in range;
/// the nearest `rows` are kept, sorted. The result is the same whatever the starting order:
/// (key, id) pairs are distinct. Returns the number in range.
#[allow(clippy::too_many_arguments)]
pub(super) fn every_in_range(
    ranger: &Ranger,
    grid: Option<(&SenseGrid, &Vector3<f64>)>,
    n: usize,
    keys: &mut [u64],
    near: &mut Vec<u32>,
    last: &[u32],
    rows: usize,
    seen: &mut Vec<(u64, u32)>,
) -> usize {
    // Every candidate's key, in one pass.
    near.clear();
    match grid {
        Some((g, own_m)) => g.visit_near(own_m, &mut |j| {
            keys[j] = ranger.key(j);
            near.push(j as u32);
        }),
        None => {
            for (j, k) in keys.iter_mut().enumerate() {
                *k = ranger.key(j);
            }
        }
    }
    seen.clear();
    for &j in last {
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
    let total = seen.len();
    if last.is_empty() && total > rows {
        // No order to start from (a first frame): select, then sort the kept.
        seen.select_nth_unstable(rows);
        seen.truncate(rows);
        seen.sort_unstable();
    } else {
        keep_nearest_sorted(seen, rows);
    }
    total
}

/// Sorts a short, nearly sorted list: one comparison per item when it is sorted (the
/// standard sorts do more on short lists).
fn insertion_sort<T: Ord + Copy>(items: &mut [T]) {
    for i in 1..items.len() {
        let x = items[i];
        let mut at = i;
        while at > 0 && items[at - 1] > x {
            items[at] = items[at - 1];
            at -= 1;
        }
        items[at] = x;
    }
}

/// Keeps the `k` smallest of `items`, sorted: by insertion into a sorted prefix while that
/// stays cheap (a nearly sorted list: about one comparison per item, and an item beyond the
/// prefix's last is passed over), and by the standard selection and sort once the moves pass
/// a few per item (a shuffled list, e.g. the first frame).
pub(super) fn keep_nearest_sorted<T: Ord + Copy>(items: &mut Vec<T>, k: usize) {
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
