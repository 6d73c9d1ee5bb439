//! Resolving the layout: starts (listed or sampled, with `--agents`), obstacle entries and
//! the forest parameters.
use std::ops::Range;

use toml::Spanned;

use super::defaults as d;
use super::error::ScenarioError;
use super::file::{RawDrones, RawForest, RawObstacle, RawStartRegion, V3};
use super::generate::{self, ForestSpec, StartRegionSpec};
use super::resolve::{Ctx, Spans};
use super::types::*;
use super::validate::At;
use super::Overrides;
use crate::geometry::ObstacleField;
use crate::protocol::MAX_DRONES;

/// What the forest keeps clear of: every listed start and the sampling region.
pub(super) struct StartKeepOut {
    pub points: Vec<Vec3>,
    pub region: Option<(Vec3, Vec3)>,
}

impl StartKeepOut {
    /// What a generator must keep `margin_m` away from: the starts, the start region, and
    /// the goal region.
    pub fn with_goal(&self, goal: &GoalRegion, margin_m: f64) -> generate::KeepOut {
        let mut points: Vec<(Vec3, f64)> = self.points.iter().map(|p| (*p, margin_m)).collect();
        points.push((goal.centre_m, goal.radius_m + margin_m));
        generate::KeepOut {
            points,
            boxes: self
                .region
                .iter()
                .map(|(lo, hi)| (*lo, *hi, margin_m))
                .collect(),
        }
    }
}

pub(super) fn starts(
    ctx: &Ctx,
    spans: &mut Spans,
    s: &mut Scenario,
    raw: RawDrones,
    overrides: &Overrides,
    field: &ObstacleField,
) -> Result<StartKeepOut, ScenarioError> {
    let count_span = raw.count.as_ref().map(|c| c.span());
    if let Some(span) = &count_span {
        spans.key("drones.count", span.clone());
    }
    let count = match &raw.count {
        Some(c) => Some(usize::try_from(*c.get_ref()).map_err(|_| {
            ctx.err(
                count_span.clone(),
                "drones.count",
                format!("must be an integer ≥ 1, got {}", c.get_ref()),
            )
        })?),
        None => None,
    };
    let wanted = overrides.agents.or(count);
    if wanted.is_some_and(|n| n > MAX_DRONES) {
        let n = wanted.unwrap_or_default();
        let what = if overrides.agents.is_some() {
            "--agents"
        } else {
            "drones.count"
        };
        return Err(ctx.err(
            count_span,
            "drones.count",
            format!("{what} asks for {n} drones, more than the protocol holds ({MAX_DRONES})"),
        ));
    }
    match (raw.starts_m, raw.start_region) {
        (Some(_), Some(region)) => {
            let msg = "give either `starts_m` or `[drones.start_region]`, not both";
            Err(ctx.err(Some(region.span()), "drones.start_region", msg))
        }
        (None, None) => {
            let msg = "no starts: add `starts_m = [[x, y, z], ...]` \
                       or a `[drones.start_region]` with `min_m`, `max_m`";
            Err(ctx.err(spans.find(At::Key("drones")), "drones", msg))
        }
        (Some(list), None) => listed(ctx, spans, s, list, wanted, overrides),
        (None, Some(region)) => sampled(ctx, spans, s, region, wanted, field),
    }
}

/// `starts_m`: the first `wanted` of the list (all when not asked).
fn listed(
    ctx: &Ctx,
    spans: &mut Spans,
    s: &mut Scenario,
    list: Spanned<Vec<Spanned<V3>>>,
    wanted: Option<usize>,
    overrides: &Overrides,
) -> Result<StartKeepOut, ScenarioError> {
    spans.key("drones.starts_m", list.span());
    let list = list.into_inner();
    let all: Vec<Vec3> = list.iter().map(|p| *p.get_ref()).collect();
    let n = wanted.unwrap_or(list.len());
    if n > list.len() {
        let what = if overrides.agents.is_some() {
            format!("--agents {n}")
        } else {
            format!("drones.count = {n}")
        };
        let msg = format!(
            "{what} asks for more drones than `starts_m` lists ({}): \
             list more starts or ask for fewer",
            list.len()
        );
        let span = spans.find(At::Key("drones.starts_m"));
        return Err(ctx.err(span, "drones.starts_m", msg));
    }
    spans.starts = list.iter().take(n).map(|p| Some(p.span())).collect();
    s.starts_m = all[..n].to_vec();
    Ok(StartKeepOut {
        points: all,
        region: None,
    })
}

/// `[drones.start_region]`: `wanted` starts sampled with the run's seed.
fn sampled(
    ctx: &Ctx,
    spans: &mut Spans,
    s: &mut Scenario,
    region: Spanned<RawStartRegion>,
    wanted: Option<usize>,
    field: &ObstacleField,
) -> Result<StartKeepOut, ScenarioError> {
    let span = region.span();
    spans.key("drones.start_region", span.clone());
    let region = region.into_inner();
    let Some(n) = wanted else {
        let msg = "a start region needs `count` in [drones] (or --agents)";
        return Err(ctx.err(Some(span), "drones.count", msg));
    };
    let spacing_default = d::START_SPACING_FACTOR * s.r_min_m;
    let spec = StartRegionSpec {
        min_m: *region.min_m.get_ref(),
        max_m: *region.max_m.get_ref(),
        min_spacing_m: region
            .min_spacing_m
            .as_ref()
            .map_or(spacing_default, |v| *v.get_ref()),
    };
    let spacing_span = region.min_spacing_m.as_ref().map(|v| v.span());
    let min_spacing = d::MIN_START_SPACING_FACTOR * s.r_min_m;
    if !(spec.min_spacing_m.is_finite() && spec.min_spacing_m >= min_spacing) {
        let msg = format!(
            "must be ≥ 1.5·r_min_m = {min_spacing:.2} m, got {}",
            spec.min_spacing_m
        );
        let key = "drones.start_region.min_spacing_m";
        return Err(ctx.err(spacing_span.or(Some(span)), key, msg));
    }
    let corners_ok = (0..3).all(|i| {
        spec.min_m[i].is_finite() && spec.max_m[i].is_finite() && spec.min_m[i] <= spec.max_m[i]
    });
    if !corners_ok {
        let msg = "min_m and max_m must be finite with min_m ≤ max_m on every axis";
        return Err(ctx.err(Some(region.max_m.span()), "drones.start_region", msg));
    }
    let sampled = generate::sample_starts(&spec, n, s.r_min_m, &s.arena, field, s.seed);
    s.starts_m = sampled.map_err(|placed| {
        let msg = format!(
            "could place only {placed} of {n} starts {:.2} m apart (and clear of obstacles, \
             r_min_m inside the arena): enlarge the region or lower min_spacing_m",
            spec.min_spacing_m
        );
        ctx.err(Some(span.clone()), "drones.start_region", msg)
    })?;
    spans.starts = vec![None; n];
    Ok(StartKeepOut {
        points: Vec::new(),
        region: Some((spec.min_m, spec.max_m)),
    })
}

/// One `[[obstacles]]` entry, checked against its kind's keys.
pub(super) fn obstacle(
    ctx: &Ctx,
    k: usize,
    span: Range<usize>,
    o: RawObstacle,
) -> Result<Obstacle, ScenarioError> {
    let kind = o.kind.get_ref().as_str();
    let field = &format!("obstacles[{k}]");
    // Keys that belong to each kind; anything else given is refused, not ignored.
    let given: [(&str, bool); 7] = [
        ("centre_m", o.centre_m.is_some()),
        ("radius_m", o.radius_m.is_some()),
        ("half_extents_m", o.half_extents_m.is_some()),
        ("min_m", o.min_m.is_some()),
        ("max_m", o.max_m.is_some()),
        ("base_m", o.base_m.is_some()),
        ("height_m", o.height_m.is_some()),
    ];
    let allowed: &[&str] = match kind {
        "sphere" => &["centre_m", "radius_m"],
        "box" => &["centre_m", "half_extents_m", "min_m", "max_m"],
        "cylinder" => &["base_m", "radius_m", "height_m"],
        other => {
            return Err(ctx.err(
                Some(o.kind.span()),
                field,
                format!(
                "unknown obstacle kind \"{other}\" (expected \"sphere\", \"box\" or \"cylinder\")"
            ),
            ))
        }
    };
    if let Some((key, _)) = given.iter().find(|(k, g)| *g && !allowed.contains(k)) {
        return Err(ctx.err(
            Some(span),
            field,
            format!(
                "`{key}` does not apply to a {kind} (its keys: {})",
                allowed.join(", ")
            ),
        ));
    }
    let need3 = |v: Option<Spanned<V3>>, key: &str| {
        v.map(Spanned::into_inner)
            .ok_or_else(|| ctx.err(Some(span.clone()), field, format!("a {kind} needs `{key}`")))
    };
    let need = |v: Option<Spanned<f64>>, key: &str| {
        v.map(Spanned::into_inner)
            .ok_or_else(|| ctx.err(Some(span.clone()), field, format!("a {kind} needs `{key}`")))
    };
    Ok(match kind {
        "sphere" => Obstacle::Sphere {
            centre_m: need3(o.centre_m, "centre_m")?,
            radius_m: need(o.radius_m, "radius_m")?,
        },
        "cylinder" => Obstacle::Cylinder {
            base_m: need3(o.base_m, "base_m")?,
            radius_m: need(o.radius_m, "radius_m")?,
            height_m: need(o.height_m, "height_m")?,
        },
        _ => {
            match (o.centre_m, o.half_extents_m, o.min_m, o.max_m) {
                (Some(c), Some(h), None, None) => Obstacle::Box {
                    centre_m: c.into_inner(),
                    half_extents_m: h.into_inner(),
                },
                (None, None, Some(lo), Some(hi)) => {
                    let (lo, hi) = (lo.into_inner(), hi.into_inner());
                    Obstacle::Box {
                        centre_m: std::array::from_fn(|i| 0.5 * (lo[i] + hi[i])),
                        half_extents_m: std::array::from_fn(|i| 0.5 * (hi[i] - lo[i])),
                    }
                }
                _ => return Err(ctx.err(
                    Some(span),
                    field,
                    "a box needs either `centre_m` and `half_extents_m`, or `min_m` and `max_m`",
                )),
            }
        }
    })
}

/// The `[forest]` table with defaults, checked.
pub(super) fn forest_spec(
    ctx: &Ctx,
    s: &Scenario,
    f: RawForest,
) -> Result<ForestSpec, ScenarioError> {
    let height_default = s.arena.max_m[2] - s.arena.min_m[2];
    let spec = ForestSpec {
        region_min_m: *f.region_min_m.get_ref(),
        region_max_m: *f.region_max_m.get_ref(),
        density: *f.density.get_ref(),
        radius_m: f
            .radius_m
            .as_ref()
            .map_or(d::TREE_RADIUS_M, |v| *v.get_ref()),
        height_m: f.height_m.as_ref().map_or(height_default, |v| *v.get_ref()),
        clear_margin_m: f
            .clear_margin_m
            .as_ref()
            .map_or(d::FOREST_CLEAR_MARGIN_M, |v| *v.get_ref()),
        min_gap_m: f
            .min_gap_m
            .as_ref()
            .map_or(d::FOREST_GAP_FACTOR * s.r_min_m, |v| *v.get_ref()),
    };
    let fin = |v: f64| v.is_finite();
    let bad = |span: Option<Range<usize>>, key: &str, msg: String| {
        Err(ctx.err(span, &format!("forest.{key}"), msg))
    };
    let region_ok = (0..2).all(|i| {
        fin(spec.region_min_m[i])
            && fin(spec.region_max_m[i])
            && spec.region_min_m[i] < spec.region_max_m[i]
    });
    if !region_ok {
        return bad(
            Some(f.region_max_m.span()),
            "region_max_m",
            "region_min_m and region_max_m must be finite [x, y] with min < max".into(),
        );
    }
    if !(fin(spec.density) && spec.density >= 0.0) {
        return bad(
            Some(f.density.span()),
            "density",
            format!(
                "must be a finite number ≥ 0 (trees per 100 m²), got {}",
                spec.density
            ),
        );
    }
    if generate::tree_target(&spec) > generate::MAX_TREES as f64 {
        return bad(
            Some(f.density.span()),
            "density",
            format!(
                "asks for {} trees; at most {} are generated: lower the density or the region",
                generate::tree_target(&spec),
                generate::MAX_TREES
            ),
        );
    }
    let span_of = |v: &Option<Spanned<f64>>| v.as_ref().map(|x| x.span());
    let [lo, hi] = spec.radius_m;
    if !(fin(lo) && fin(hi) && lo > 0.0 && lo <= hi) {
        return bad(
            f.radius_m.as_ref().map(|x| x.span()),
            "radius_m",
            format!(
                "must be [min, max] with 0 < min ≤ max metres, got {:?}",
                spec.radius_m
            ),
        );
    }
    if !(fin(spec.height_m) && spec.height_m > 0.0) {
        return bad(
            span_of(&f.height_m),
            "height_m",
            format!("must be a finite number > 0 metres, got {}", spec.height_m),
        );
    }
    if !(fin(spec.clear_margin_m) && spec.clear_margin_m >= 0.0) {
        return bad(
            span_of(&f.clear_margin_m),
            "clear_margin_m",
            format!(
                "must be a finite number ≥ 0 metres, got {}",
                spec.clear_margin_m
            ),
        );
    }
    if !(fin(spec.min_gap_m) && spec.min_gap_m >= 0.0) {
        return bad(
            span_of(&f.min_gap_m),
            "min_gap_m",
            format!("must be a finite number ≥ 0 metres, got {}", spec.min_gap_m),
        );
    }
    Ok(spec)
}
