//! Seeded scenario families beyond the forest: a wall with one gap (`[wall]`), a box city
//! (`[city]`) and the paper's counterexample (`[counterexample]`). Each has a raw table (the
//! file), a resolved spec and a pure generator keyed by (seed, purpose). The funnel family
//! (a shared goal reached from a wide front) needs no generator: it is a wide, thin
//! `[drones.start_region]` (see `scenarios/funnel.toml`).
use std::ops::Range;

use serde::Deserialize;
use toml::Spanned;

use super::error::ScenarioError;
use super::generate::{seeded_rng, KeepOut};
use super::resolve::Ctx;
use super::types::{Arena, Obstacle, Vec3};
use rand::RngCore;
use rand_chacha::ChaCha8Rng;

/// RNG purpose: the wall's gap jitter ("wall").
pub const PURPOSE_WALL: u64 = u64::from_le_bytes(*b"wall\0\0\0\0");
/// RNG purpose: the box city ("city").
pub const PURPOSE_CITY: u64 = u64::from_le_bytes(*b"city\0\0\0\0");
/// RNG purpose: the counterexample's start jitter ("counter").
pub const PURPOSE_COUNTER: u64 = u64::from_le_bytes(*b"counter\0");

/// Most counterexample pairs (each needs a 20 m wide strip).
pub const MAX_PAIRS: usize = 12;
/// Most city lots (keeps bad input from hanging the loader).
pub const MAX_LOTS: usize = 20_000;

fn uniform(rng: &mut ChaCha8Rng, lo: f64, hi: f64) -> f64 {
    let unit = (rng.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64);
    if hi > lo {
        lo + (hi - lo) * unit
    } else {
        lo
    }
}

fn cuboid(lo: Vec3, hi: Vec3) -> Obstacle {
    Obstacle::Box {
        centre_m: std::array::from_fn(|i| 0.5 * (lo[i] + hi[i])),
        half_extents_m: std::array::from_fn(|i| 0.5 * (hi[i] - lo[i])),
    }
}

// ---------------------------------------------------------------- raw tables

/// `[wall]`: a wall across the whole arena at `x_m` with one rectangular gap.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawWall {
    pub x_m: Spanned<f64>,
    pub thickness_m: Option<Spanned<f64>>,
    pub gap_centre_m: Option<Spanned<[f64; 2]>>,
    pub gap_size_m: Option<Spanned<[f64; 2]>>,
    pub gap_jitter_m: Option<Spanned<f64>>,
}

/// `[city]`: box buildings on a lattice of lots separated by streets.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawCity {
    pub region_min_m: Spanned<[f64; 2]>,
    pub region_max_m: Spanned<[f64; 2]>,
    pub density: Spanned<f64>,
    pub block_m: Option<Spanned<f64>>,
    pub street_m: Option<Spanned<f64>>,
    pub height_m: Option<Spanned<[f64; 2]>>,
    pub clear_margin_m: Option<Spanned<f64>>,
}

/// `[counterexample]`: pairs of drones whose optimal first legs cross with each drone's bend
/// hidden from the other (the paper's Section VI conditions fail by construction).
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawCounterexample {
    pub pairs: Option<Spanned<i64>>,
    pub origin_m: Spanned<[f64; 3]>,
    pub jitter_m: Option<Spanned<f64>>,
}

// ---------------------------------------------------------------- specs

/// The resolved `[wall]`.
#[derive(Debug, Clone, PartialEq)]
pub struct WallSpec {
    /// Wall centre plane, x, metres.
    pub x_m: f64,
    /// Thickness along x, metres.
    pub thickness_m: f64,
    /// Gap centre (y, z) before jitter, metres.
    pub gap_centre_m: [f64; 2],
    /// Gap size (width in y, height in z), metres.
    pub gap_size_m: [f64; 2],
    /// The gap centre moves by a seeded uniform offset in [−j, j] on y and z, metres.
    pub gap_jitter_m: f64,
}

/// The resolved `[city]`.
#[derive(Debug, Clone, PartialEq)]
pub struct CitySpec {
    /// Region of the lots in x, y, metres.
    pub region_min_m: [f64; 2],
    /// Region of the lots in x, y, metres.
    pub region_max_m: [f64; 2],
    /// Probability that a lot holds a building (0..=1).
    pub density: f64,
    /// Side of a square lot, metres.
    pub block_m: f64,
    /// Street width between lots, metres.
    pub street_m: f64,
    /// Building height range (min, max), metres; a building taller than the arena reaches the
    /// ceiling.
    pub height_m: [f64; 2],
    /// Free margin kept around the starts and the goal beyond `r_min`, metres.
    pub clear_margin_m: f64,
}

/// The resolved `[counterexample]`.
#[derive(Debug, Clone, PartialEq)]
pub struct CounterexampleSpec {
    /// Number of pairs (stacked along +y, 20 m apart).
    pub pairs: usize,
    /// Centre of pair 0 (x, y, z), metres; the goal belongs at about `origin + (20, 0, 0)`.
    pub origin_m: Vec3,
    /// Seeded uniform start offset in [−j, j] on x and y per drone, metres (≤ 0.5).
    pub jitter_m: f64,
}

// ---------------------------------------------------------------- generators

/// The wall: four boxes around the (jittered, arena-clamped) gap, touching the arena's sides,
/// ground and ceiling.
pub fn wall(spec: &WallSpec, arena: &Arena, seed: u64) -> Vec<Obstacle> {
    let mut rng = seeded_rng(seed, PURPOSE_WALL);
    let (lo, hi) = (arena.min_m, arena.max_m);
    let [w, h] = spec.gap_size_m;
    let mut c = spec.gap_centre_m;
    c[0] += uniform(&mut rng, -spec.gap_jitter_m, spec.gap_jitter_m);
    c[1] += uniform(&mut rng, -spec.gap_jitter_m, spec.gap_jitter_m);
    c[0] = c[0].clamp(lo[1] + 0.5 * w, (hi[1] - 0.5 * w).max(lo[1] + 0.5 * w));
    c[1] = c[1].clamp(lo[2] + 0.5 * h, (hi[2] - 0.5 * h).max(lo[2] + 0.5 * h));
    let (x0, x1) = (
        spec.x_m - 0.5 * spec.thickness_m,
        spec.x_m + 0.5 * spec.thickness_m,
    );
    let (y0, y1) = (c[0] - 0.5 * w, c[0] + 0.5 * w);
    let (z0, z1) = (c[1] - 0.5 * h, c[1] + 0.5 * h);
    let mut out = Vec::new();
    let mut push = |a: Vec3, b: Vec3| {
        if (0..3).all(|i| b[i] - a[i] > 1e-9) {
            out.push(cuboid(a, b));
        }
    };
    push([x0, lo[1], lo[2]], [x1, y0, hi[2]]);
    push([x0, y1, lo[2]], [x1, hi[1], hi[2]]);
    push([x0, y0, lo[2]], [x1, y1, z0]);
    push([x0, y0, z1], [x1, y1, hi[2]]);
    out
}

/// The city: one box per built lot (seeded), standing on the ground, skipping lots that
/// come within the keep-out distances of the starts, start regions and goal (in x, y).
pub fn city(spec: &CitySpec, arena: &Arena, keep_out: &KeepOut, seed: u64) -> Vec<Obstacle> {
    let mut rng = seeded_rng(seed, PURPOSE_CITY);
    let pitch = spec.block_m + spec.street_m;
    let ground = arena.min_m[2];
    let ceiling = arena.max_m[2];
    let mut out = Vec::new();
    let nx = ((spec.region_max_m[0] - spec.region_min_m[0] + spec.street_m) / pitch).floor();
    let ny = ((spec.region_max_m[1] - spec.region_min_m[1] + spec.street_m) / pitch).floor();
    let (nx, ny) = (nx.max(0.0) as usize, ny.max(0.0) as usize);
    for iy in 0..ny {
        for ix in 0..nx {
            if out.len() >= MAX_LOTS {
                return out;
            }
            // Always two draws per lot, so one skipped lot never shifts the others' draws.
            let built = uniform(&mut rng, 0.0, 1.0) < spec.density;
            let height = uniform(&mut rng, spec.height_m[0], spec.height_m[1]);
            let x0 = spec.region_min_m[0] + ix as f64 * pitch;
            let y0 = spec.region_min_m[1] + iy as f64 * pitch;
            let (lo, hi) = (
                [x0, y0, ground],
                [
                    x0 + spec.block_m,
                    y0 + spec.block_m,
                    (ground + height).min(ceiling),
                ],
            );
            let rect = |p: [f64; 2]| {
                let dx = (lo[0] - p[0]).max(p[0] - hi[0]).max(0.0);
                let dy = (lo[1] - p[1]).max(p[1] - hi[1]).max(0.0);
                dx.hypot(dy)
            };
            let clear_points = keep_out
                .points
                .iter()
                .all(|(p, keep)| rect([p[0], p[1]]) >= *keep);
            let clear_boxes = keep_out.boxes.iter().all(|(a, b, keep)| {
                let dx = (a[0] - hi[0]).max(lo[0] - b[0]).max(0.0);
                let dy = (a[1] - hi[1]).max(lo[1] - b[1]).max(0.0);
                dx.hypot(dy) >= *keep
            });
            let inside = hi[0] <= arena.max_m[0]
                && hi[1] <= arena.max_m[1]
                && lo[0] >= arena.min_m[0]
                && lo[1] >= arena.min_m[1];
            if built && clear_points && clear_boxes && inside && hi[2] - lo[2] > 1e-9 {
                out.push(cuboid(lo, hi));
            }
        }
    }
    out
}

/// The counterexample, per pair (local frame: origin O, goal expected at O + (20, 0)):
/// drone A at O + (0, 1), drone B at O + (0, −1), a box at x 7 … 13, y −3 … 3, and two fins
/// at x 3.2 … 3.8: one over y 2.4 … 8.4 (it blocks every line from A that passes above the
/// box), one over y −8.4 … −2.4 (every line from B below it). A's only one-bend path goes
/// below the box and B's above it, so their first legs cross about 1.5 m in front of the
/// starts, and A's view of B's bend (and B's of A's) runs into a fin: the Section VI
/// conditions fail by construction. Pairs are stacked along +y, 20 m apart (the geometry of
/// the outer pairs is skewed by the shared goal). Everything is full height, so the problem
/// is planar. Returns (obstacles, starts).
pub fn counterexample(
    spec: &CounterexampleSpec,
    arena: &Arena,
    seed: u64,
) -> (Vec<Obstacle>, Vec<Vec3>) {
    let mut rng = seeded_rng(seed, PURPOSE_COUNTER);
    let [ox, oy, oz] = spec.origin_m;
    let (g, c) = (arena.min_m[2], arena.max_m[2]);
    let mut obstacles = Vec::new();
    let mut starts = Vec::new();
    for p in 0..spec.pairs {
        let y = oy + PAIR_PITCH_M * p as f64;
        for side in [1.0, -1.0] {
            let j = spec.jitter_m;
            let dx = uniform(&mut rng, -j, j);
            let dy = uniform(&mut rng, -j, j);
            starts.push([ox + dx, y + side + dy, oz]);
        }
        obstacles.push(cuboid([ox + 7.0, y - 3.0, g], [ox + 13.0, y + 3.0, c]));
        obstacles.push(cuboid([ox + 3.2, y + 2.4, g], [ox + 3.8, y + 8.4, c]));
        obstacles.push(cuboid([ox + 3.2, y - 8.4, g], [ox + 3.8, y - 2.4, c]));
    }
    (obstacles, starts)
}

/// Distance between two counterexample pairs along y, metres.
pub const PAIR_PITCH_M: f64 = 20.0;

// ---------------------------------------------------------------- resolving

fn bad(ctx: &Ctx, span: Option<Range<usize>>, key: &str, msg: String) -> ScenarioError {
    ctx.err(span, key, msg)
}

fn fin(v: f64) -> bool {
    v.is_finite()
}

/// `[wall]` with defaults (gap at the arena's centre in y, z; 3 m × 4 m; 0.5 m thick), checked.
pub(crate) fn wall_spec(ctx: &Ctx, arena: &Arena, w: RawWall) -> Result<WallSpec, ScenarioError> {
    let (lo, hi) = (arena.min_m, arena.max_m);
    let spec = WallSpec {
        x_m: *w.x_m.get_ref(),
        thickness_m: w.thickness_m.as_ref().map_or(0.5, |v| *v.get_ref()),
        gap_centre_m: w
            .gap_centre_m
            .as_ref()
            .map_or([0.5 * (lo[1] + hi[1]), 0.5 * (lo[2] + hi[2])], |v| {
                *v.get_ref()
            }),
        gap_size_m: w.gap_size_m.as_ref().map_or([3.0, 4.0], |v| *v.get_ref()),
        gap_jitter_m: w.gap_jitter_m.as_ref().map_or(0.0, |v| *v.get_ref()),
    };
    let span = |s: Option<Range<usize>>| s.or(Some(w.x_m.span()));
    if !(fin(spec.x_m) && spec.x_m > lo[0] && spec.x_m < hi[0]) {
        let msg = format!(
            "must be inside the arena in x ({} … {}), got {}",
            lo[0], hi[0], spec.x_m
        );
        return Err(bad(ctx, Some(w.x_m.span()), "wall.x_m", msg));
    }
    if !(fin(spec.thickness_m) && spec.thickness_m > 0.0) {
        let msg = format!(
            "must be a finite number > 0 metres, got {}",
            spec.thickness_m
        );
        let s = span(w.thickness_m.as_ref().map(|v| v.span()));
        return Err(bad(ctx, s, "wall.thickness_m", msg));
    }
    if !(spec.gap_size_m.iter().all(|v| fin(*v) && *v > 0.0)
        && spec.gap_centre_m.iter().all(|v| fin(*v)))
    {
        let msg = "gap_centre_m must be finite [y, z] and gap_size_m finite [width, height] > 0"
            .to_string();
        let s = span(w.gap_size_m.as_ref().map(|v| v.span()));
        return Err(bad(ctx, s, "wall.gap_size_m", msg));
    }
    // A gap wider or taller than the arena would leave no wall at all.
    let (span_y, span_z) = (hi[1] - lo[1], hi[2] - lo[2]);
    if spec.gap_size_m[0] >= span_y || spec.gap_size_m[1] >= span_z {
        let msg = format!(
            "the gap [{}, {}] m does not fit the arena ({span_y} m wide, {span_z} m high): \
             make gap_size_m smaller than the arena in y and z",
            spec.gap_size_m[0], spec.gap_size_m[1]
        );
        let s = span(w.gap_size_m.as_ref().map(|v| v.span()));
        return Err(bad(ctx, s, "wall.gap_size_m", msg));
    }
    if !(fin(spec.gap_jitter_m) && spec.gap_jitter_m >= 0.0) {
        let msg = format!(
            "must be a finite number ≥ 0 metres, got {}",
            spec.gap_jitter_m
        );
        let s = span(w.gap_jitter_m.as_ref().map(|v| v.span()));
        return Err(bad(ctx, s, "wall.gap_jitter_m", msg));
    }
    Ok(spec)
}

/// `[city]` with defaults (8 m lots, 4 m streets, 4 m … ceiling tall, 1.5 m margin), checked.
pub(crate) fn city_spec(ctx: &Ctx, arena: &Arena, c: RawCity) -> Result<CitySpec, ScenarioError> {
    let spec = CitySpec {
        region_min_m: *c.region_min_m.get_ref(),
        region_max_m: *c.region_max_m.get_ref(),
        density: *c.density.get_ref(),
        block_m: c.block_m.as_ref().map_or(8.0, |v| *v.get_ref()),
        street_m: c.street_m.as_ref().map_or(4.0, |v| *v.get_ref()),
        height_m: c
            .height_m
            .as_ref()
            .map_or([4.0, arena.max_m[2] - arena.min_m[2]], |v| *v.get_ref()),
        clear_margin_m: c.clear_margin_m.as_ref().map_or(1.5, |v| *v.get_ref()),
    };
    let region_ok = (0..2).all(|i| {
        fin(spec.region_min_m[i])
            && fin(spec.region_max_m[i])
            && spec.region_min_m[i] < spec.region_max_m[i]
    });
    if !region_ok {
        let msg = "region_min_m and region_max_m must be finite [x, y] with min < max".into();
        return Err(bad(
            ctx,
            Some(c.region_max_m.span()),
            "city.region_max_m",
            msg,
        ));
    }
    if !(fin(spec.density) && (0.0..=1.0).contains(&spec.density)) {
        let msg = format!(
            "must be a probability in 0 … 1 (share of lots built), got {}",
            spec.density
        );
        return Err(bad(ctx, Some(c.density.span()), "city.density", msg));
    }
    let sp = |v: &Option<Spanned<f64>>| v.as_ref().map(|x| x.span()).or(Some(c.density.span()));
    if !(fin(spec.block_m) && spec.block_m > 0.0) {
        let msg = format!("must be a finite number > 0 metres, got {}", spec.block_m);
        return Err(bad(ctx, sp(&c.block_m), "city.block_m", msg));
    }
    if !(fin(spec.street_m) && spec.street_m > 0.0) {
        let msg = format!("must be a finite number > 0 metres, got {}", spec.street_m);
        return Err(bad(ctx, sp(&c.street_m), "city.street_m", msg));
    }
    let [h0, h1] = spec.height_m;
    if !(fin(h0) && fin(h1) && h0 > 0.0 && h0 <= h1) {
        let msg = format!(
            "must be [min, max] with 0 < min ≤ max metres, got {:?}",
            spec.height_m
        );
        let s = c
            .height_m
            .as_ref()
            .map(|x| x.span())
            .or(Some(c.density.span()));
        return Err(bad(ctx, s, "city.height_m", msg));
    }
    if !(fin(spec.clear_margin_m) && spec.clear_margin_m >= 0.0) {
        let msg = format!(
            "must be a finite number ≥ 0 metres, got {}",
            spec.clear_margin_m
        );
        return Err(bad(ctx, sp(&c.clear_margin_m), "city.clear_margin_m", msg));
    }
    let pitch = spec.block_m + spec.street_m;
    let lots = ((spec.region_max_m[0] - spec.region_min_m[0]) / pitch + 1.0)
        * ((spec.region_max_m[1] - spec.region_min_m[1]) / pitch + 1.0);
    if lots > MAX_LOTS as f64 {
        let msg = format!("the region holds about {lots:.0} lots; at most {MAX_LOTS}: enlarge block_m or shrink the region");
        return Err(bad(ctx, sp(&c.block_m), "city.block_m", msg));
    }
    Ok(spec)
}

/// `[counterexample]` with defaults (1 pair, no jitter), checked against the arena.
pub(crate) fn counterexample_spec(
    ctx: &Ctx,
    arena: &Arena,
    c: RawCounterexample,
) -> Result<CounterexampleSpec, ScenarioError> {
    let pairs = match &c.pairs {
        None => 1,
        Some(p) => {
            let n = *p.get_ref();
            if !(1..=MAX_PAIRS as i64).contains(&n) {
                let msg = format!("must be an integer in 1 … {MAX_PAIRS}, got {n}");
                return Err(bad(ctx, Some(p.span()), "counterexample.pairs", msg));
            }
            n as usize
        }
    };
    let spec = CounterexampleSpec {
        pairs,
        origin_m: *c.origin_m.get_ref(),
        jitter_m: c.jitter_m.as_ref().map_or(0.0, |v| *v.get_ref()),
    };
    if !(fin(spec.jitter_m) && (0.0..=0.5).contains(&spec.jitter_m)) {
        let msg = format!(
            "must be a finite number in 0 … 0.5 metres, got {}",
            spec.jitter_m
        );
        let s = c.jitter_m.as_ref().map(|x| x.span());
        return Err(bad(ctx, s, "counterexample.jitter_m", msg));
    }
    let [x, y, z] = spec.origin_m;
    let (lo, hi) = (arena.min_m, arena.max_m);
    let y_top = y + PAIR_PITCH_M * (pairs as f64 - 1.0) + 8.4;
    let fits = [x, y, z].iter().all(|v| fin(*v))
        && x - 1.0 >= lo[0]
        && x + 14.0 < hi[0]
        && y - 8.4 >= lo[1]
        && y_top <= hi[1]
        && z > lo[2]
        && z < hi[2];
    if !fits {
        let msg = format!(
            "the construction spans x {} … {}, y {} … {} at z {z}: it must fit inside the arena",
            x - 1.0,
            x + 14.0,
            y - 8.4,
            y_top
        );
        return Err(bad(
            ctx,
            Some(c.origin_m.span()),
            "counterexample.origin_m",
            msg,
        ));
    }
    Ok(spec)
}

#[cfg(test)]
mod tests {
    use super::super::{load_str, validate, Overrides};
    use crate::geometry::ObstacleField;
    use nalgebra::Vector3;

    const FAMILIES: [(&str, &str); 5] = [
        ("wall", include_str!("../../../scenarios/wall.toml")),
        ("funnel", include_str!("../../../scenarios/funnel.toml")),
        ("city", include_str!("../../../scenarios/city.toml")),
        (
            "counterexample",
            include_str!("../../../scenarios/counterexample.toml"),
        ),
        ("default", include_str!("../../../scenarios/default.toml")),
    ];

    #[test]
    fn every_family_generates_valid_scenarios_for_several_seeds() {
        for (name, text) in FAMILIES {
            let mut obstacle_sets = Vec::new();
            for seed in 0..6u64 {
                let o = Overrides {
                    seed: Some(seed),
                    ..Overrides::default()
                };
                let s = load_str(text, &format!("{name}.toml"), &o)
                    .unwrap_or_else(|e| panic!("{name} seed {seed}: {e}"));
                validate(&s).unwrap_or_else(|e| panic!("{name} seed {seed}: {e}"));
                assert!(
                    s.drones() >= 2 && s.drones() <= 24,
                    "{name}: {}",
                    s.drones()
                );
                // The generated file reads back to the same scenario.
                let back = load_str(
                    &super::super::to_toml(&s),
                    "back.toml",
                    &Overrides::default(),
                )
                .unwrap_or_else(|e| panic!("{name} seed {seed} round trip: {e}"));
                assert_eq!(back, s, "{name} seed {seed}");
                obstacle_sets.push((s.obstacles.clone(), s.starts_m.clone()));
            }
            if name != "funnel" {
                assert!(
                    obstacle_sets.windows(2).any(|w| w[0] != w[1]),
                    "{name}: the seed changes nothing"
                );
            }
        }
    }

    #[test]
    fn wall_has_one_gap_and_counterexample_hides_the_bends() {
        let s = load_str(FAMILIES[0].1, "wall.toml", &Overrides::default()).expect("wall");
        assert_eq!(s.obstacles.len(), 4);
        let field = ObstacleField::new(&s.obstacles);
        // A line through the wall plane away from the gap is blocked, every start to the
        // goal straight is blocked unless it threads the gap.
        assert!(!field.segment_is_clear(
            &Vector3::new(10.0, 1.0, 1.0),
            &Vector3::new(30.0, 1.0, 1.0),
            0.01
        ));
        let s = load_str(FAMILIES[3].1, "ce.toml", &Overrides::default()).expect("ce");
        let field = ObstacleField::new(&s.obstacles);
        let (a, b) = (Vector3::from(s.starts_m[0]), Vector3::from(s.starts_m[1]));
        // Upper drone A cannot see the bend B takes above the box, B not the one below.
        let [ox, oy, oz] = [2.0, 10.0, 3.0];
        let above = Vector3::new(ox + 9.0, oy + 5.3, oz);
        let below = Vector3::new(ox + 9.0, oy - 5.3, oz);
        assert!(!field.segment_is_clear(&a, &above, s.r_min_m));
        assert!(!field.segment_is_clear(&b, &below, s.r_min_m));
        assert!(field.segment_is_clear(&a, &below, s.r_min_m));
        assert!(field.segment_is_clear(&b, &above, s.r_min_m));
    }

    #[test]
    fn bad_generator_tables_are_refused_with_the_key() {
        let base = FAMILIES[3].1;
        let e = load_str(
            &base.replace("pairs = 1", "pairs = 0"),
            "x.toml",
            &Overrides::default(),
        )
        .expect_err("pairs 0");
        assert!(e.to_string().contains("counterexample.pairs"), "{e}");
        let e = load_str(
            &format!("{base}\n[drones]\ncount = 2\n"),
            "x.toml",
            &Overrides::default(),
        )
        .expect_err("drones with counterexample");
        assert!(e.to_string().contains("places its own drones"), "{e}");
        let city = FAMILIES[2].1.replace("density = 0.5", "density = 1.5");
        let e = load_str(&city, "x.toml", &Overrides::default()).expect_err("density");
        assert!(e.to_string().contains("city.density"), "{e}");
        let wall = FAMILIES[0].1.replace("x_m = 20.0", "x_m = 99.0");
        let e = load_str(&wall, "x.toml", &Overrides::default()).expect_err("x");
        assert!(e.to_string().contains("wall.x_m"), "{e}");
    }
}
