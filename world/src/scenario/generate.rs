//! Seeded generators: the cylinder forest and start positions sampled in a region.
//!
//! Every draw comes from a `ChaCha8Rng` keyed by (scenario seed, purpose), and floats are made
//! from raw `u64`s here rather than through `rand`'s distributions, so the same seed gives the
//! same scenario in every process and across `rand` releases.
use nalgebra::Vector3;
use rand::{RngCore, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::types::{Arena, Obstacle, Vec3};
use crate::geometry::ObstacleField;

/// RNG purpose: the forest generator ("forest").
pub const PURPOSE_FOREST: u64 = u64::from_le_bytes(*b"forest\0\0");
/// RNG purpose: start positions sampled in a region ("starts").
pub const PURPOSE_STARTS: u64 = u64::from_le_bytes(*b"starts\0\0");

/// The RNG for `purpose` in a run with `seed`: the seed and the purpose are the key.
pub fn seeded_rng(seed: u64, purpose: u64) -> ChaCha8Rng {
    let mut key = [0u8; 32];
    key[..8].copy_from_slice(&seed.to_le_bytes());
    key[8..16].copy_from_slice(&purpose.to_le_bytes());
    ChaCha8Rng::from_seed(key)
}

/// Uniform in [lo, hi) from 53 random bits (lo when the range is empty).
fn uniform(rng: &mut ChaCha8Rng, lo: f64, hi: f64) -> f64 {
    let unit = (rng.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64);
    if hi > lo {
        lo + (hi - lo) * unit
    } else {
        lo
    }
}

/// Largest number of trees a forest may ask for (keeps bad input from hanging the loader).
pub const MAX_TREES: usize = 20_000;

/// The resolved `[forest]` parameters.
#[derive(Debug, Clone, PartialEq)]
pub struct ForestSpec {
    /// Region of the tree centres in x, y, metres.
    pub region_min_m: [f64; 2],
    /// Region of the tree centres in x, y, metres.
    pub region_max_m: [f64; 2],
    /// Trees per 100 m² of region.
    pub density: f64,
    /// Radius range (min, max), metres.
    pub radius_m: [f64; 2],
    /// Height of every tree from the ground, metres.
    pub height_m: f64,
    /// Free margin kept around the starts and the goal region beyond `r_min`, metres.
    pub clear_margin_m: f64,
    /// Smallest gap between two tree surfaces, metres.
    pub min_gap_m: f64,
}

/// What the forest must keep clear of.
#[derive(Debug, Clone, Default)]
pub struct KeepOut {
    /// Points (starts), with the distance to keep from them in x, y, metres.
    pub points: Vec<(Vec3, f64)>,
    /// Boxes (start regions), with the distance to keep in x, y, metres.
    pub boxes: Vec<(Vec3, Vec3, f64)>,
}

/// Distance in x, y from `p` to the rectangle [lo, hi] (0 inside).
fn xy_to_rect(p: [f64; 2], lo: &Vec3, hi: &Vec3) -> f64 {
    let dx = (lo[0] - p[0]).max(p[0] - hi[0]).max(0.0);
    let dy = (lo[1] - p[1]).max(p[1] - hi[1]).max(0.0);
    dx.hypot(dy)
}

/// Number of trees the forest asks for: `density` per 100 m² of region, rounded.
pub fn tree_target(spec: &ForestSpec) -> f64 {
    let area = (spec.region_max_m[0] - spec.region_min_m[0]).max(0.0)
        * (spec.region_max_m[1] - spec.region_min_m[1]).max(0.0);
    (spec.density * area / 100.0).round()
}

/// Places up to the target number of trees by rejection sampling (a bounded number of
/// attempts, so a crowded region gets fewer trees, never a hang). Trees stand on the
/// ground, lie inside the arena in x, y, and keep `min_gap_m` from each other and from
/// `existing` obstacles.
pub fn forest(
    spec: &ForestSpec,
    arena: &Arena,
    keep_out: &KeepOut,
    existing: &ObstacleField,
    seed: u64,
) -> Vec<Obstacle> {
    let target = tree_target(spec).clamp(0.0, MAX_TREES as f64) as usize;
    let mut rng = seeded_rng(seed, PURPOSE_FOREST);
    let mut trees: Vec<([f64; 2], f64)> = Vec::with_capacity(target);
    let ground = arena.min_m[2];
    let mid_z = ground + spec.height_m / 2.0;
    let attempts = 50 * target + 100;
    for _ in 0..attempts {
        if trees.len() >= target {
            break;
        }
        // Always three draws per attempt, so one rejection never shifts the others' draws.
        let r = uniform(&mut rng, spec.radius_m[0], spec.radius_m[1]);
        let x = uniform(&mut rng, spec.region_min_m[0], spec.region_max_m[0]);
        let y = uniform(&mut rng, spec.region_min_m[1], spec.region_max_m[1]);
        let inside = x - r >= arena.min_m[0]
            && x + r <= arena.max_m[0]
            && y - r >= arena.min_m[1]
            && y + r <= arena.max_m[1];
        let clear_points = keep_out
            .points
            .iter()
            .all(|(p, keep)| (p[0] - x).hypot(p[1] - y) >= r + keep);
        let clear_boxes = keep_out
            .boxes
            .iter()
            .all(|(lo, hi, keep)| xy_to_rect([x, y], lo, hi) >= r + keep);
        let clear_trees = trees
            .iter()
            .all(|(c, rc)| (c[0] - x).hypot(c[1] - y) >= r + rc + spec.min_gap_m);
        let clear_existing =
            existing.point_is_clear(&Vector3::new(x, y, mid_z), r + spec.min_gap_m);
        if inside && clear_points && clear_boxes && clear_trees && clear_existing {
            trees.push(([x, y], r));
        }
    }
    trees
        .into_iter()
        .map(|(c, r)| Obstacle::Cylinder {
            base_m: [c[0], c[1], ground],
            radius_m: r,
            height_m: spec.height_m,
        })
        .collect()
}

/// The resolved `[drones.start_region]`.
#[derive(Debug, Clone, PartialEq)]
pub struct StartRegionSpec {
    /// Lower corner, metres.
    pub min_m: Vec3,
    /// Upper corner, metres.
    pub max_m: Vec3,
    /// Smallest centre distance between two starts (and clearance to obstacles), metres.
    pub min_spacing_m: f64,
}

/// Samples `count` starts in the region, at least `min_spacing_m` apart and from obstacles,
/// and `margin_m` inside the arena. Accepted points are a prefix-stable sequence: asking for
/// fewer drones gives the first ones of a larger draw. Err(placed) when the region cannot
/// hold them within the attempt budget.
pub fn sample_starts(
    region: &StartRegionSpec,
    count: usize,
    margin_m: f64,
    arena: &Arena,
    field: &ObstacleField,
    seed: u64,
) -> Result<Vec<Vec3>, usize> {
    let (lo, hi, spacing_m) = (&region.min_m, &region.max_m, region.min_spacing_m);
    let mut rng = seeded_rng(seed, PURPOSE_STARTS);
    let grid = Grid::new(lo, hi, spacing_m);
    let mut cells: Vec<Vec<usize>> = vec![Vec::new(); grid.len()];
    let mut starts: Vec<Vec3> = Vec::with_capacity(count);
    let attempts = 1000 * count + 1000;
    for _ in 0..attempts {
        if starts.len() >= count {
            break;
        }
        let p = [
            uniform(&mut rng, lo[0], hi[0]),
            uniform(&mut rng, lo[1], hi[1]),
            uniform(&mut rng, lo[2], hi[2]),
        ];
        let v = Vector3::from(p);
        if !arena.contains_with_margin(&v, margin_m) || !field.point_is_clear(&v, spacing_m) {
            continue;
        }
        let c = grid.cell(&p);
        let crowded = grid.around(c).any(|k| {
            cells[k]
                .iter()
                .any(|&j| (Vector3::from(starts[j]) - v).norm() < spacing_m)
        });
        if !crowded {
            cells[grid.index(c)].push(starts.len());
            starts.push(p);
        }
    }
    if starts.len() == count {
        Ok(starts)
    } else {
        Err(starts.len())
    }
}

/// A uniform grid over a box with cells at least `cell_m` wide (capped in count).
struct Grid {
    lo: Vec3,
    cell_m: [f64; 3],
    n: [usize; 3],
}

impl Grid {
    fn new(lo: &Vec3, hi: &Vec3, cell_m: f64) -> Grid {
        let mut n = [1usize; 3];
        let mut size = [1.0; 3];
        for i in 0..3 {
            let ext = (hi[i] - lo[i]).max(0.0);
            // At most 64 cells per axis: enough to make the check local, bounded memory.
            let k = if cell_m > 0.0 {
                (ext / cell_m).floor()
            } else {
                1.0
            };
            n[i] = (k as usize).clamp(1, 64);
            size[i] = (ext / n[i] as f64).max(cell_m).max(f64::MIN_POSITIVE);
        }
        Grid {
            lo: *lo,
            cell_m: size,
            n,
        }
    }

    fn len(&self) -> usize {
        self.n[0] * self.n[1] * self.n[2]
    }

    fn cell(&self, p: &Vec3) -> [usize; 3] {
        let mut c = [0usize; 3];
        for i in 0..3 {
            let k = ((p[i] - self.lo[i]) / self.cell_m[i]).floor();
            c[i] = (k.max(0.0) as usize).min(self.n[i] - 1);
        }
        c
    }

    fn index(&self, c: [usize; 3]) -> usize {
        (c[2] * self.n[1] + c[1]) * self.n[0] + c[0]
    }

    /// Indices of the cells within one step of `c` (cells are ≥ the spacing wide).
    fn around(&self, c: [usize; 3]) -> impl Iterator<Item = usize> + '_ {
        let span = move |i: usize| c[i].saturating_sub(1)..=(c[i] + 1).min(self.n[i] - 1);
        span(2).flat_map(move |z| {
            span(1).flat_map(move |y| span(0).map(move |x| self.index([x, y, z])))
        })
    }
}
