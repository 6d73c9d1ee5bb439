//! The report's plots, as inline SVG strings drawn with plotters.
use std::collections::BTreeMap;

use hdrhistogram::Histogram;
use plotters::prelude::*;
use swarm_runtime::metrics::timing::Stage;
use swarm_world::protocol::report::{DRONE_ARRIVED, DRONE_LOST, DRONE_REMOVED};
use swarm_world::scenario::{Obstacle, Scenario};

use super::style::{
    draw_legend, drone_color, finish, legend_line, style_mesh, FONT, GRID, GRID_BOLD, INK, PALETTE,
};
use super::{RecData, TickPoint};
use swarm_runtime::record::RecordedEvent;

type Plot = Result<String, String>;

use super::style::err;

const OBSTACLE_FILL: RGBColor = RGBColor(150, 156, 168);
const GOAL: RGBColor = RGBColor(46, 160, 67);
const DANGER: RGBColor = RGBColor(214, 39, 40);
const ARENA: RGBColor = RGBColor(120, 124, 132);
const CONTACT: RGBColor = RGBColor(160, 30, 30);

/// One chart as an SVG string: the white page, the margin and label areas the report's
/// charts share (`y_label_px` wide for the y labels), axes `x` × `y`; the block draws into
/// `chart` (a macro, not a function: the chart borrows the string it writes into).
macro_rules! chart_svg {
    ($size:expr, $y_label_px:expr, $x:expr, $y:expr, |$chart:ident| $body:block) => {{
        crate::font::ensure_registered();
        let mut svg = String::new();
        {
            let root = SVGBackend::with_string(&mut svg, $size).into_drawing_area();
            root.fill(&WHITE).map_err(err)?;
            let mut chart = ChartBuilder::on(&root)
                .margin(14)
                .x_label_area_size(46)
                .y_label_area_size($y_label_px)
                .build_cartesian_2d($x, $y)
                .map_err(err)?;
            let $chart = &mut chart;
            $body
            root.present().map_err(err)?;
        }
        Ok(finish(svg))
    }};
}

/// A tidy number for an axis label.
pub(super) fn tick_label(v: f64) -> String {
    let a = v.abs();
    if a == 0.0 {
        "0".into()
    } else if a >= 100.0 {
        format!("{v:.0}")
    } else if a >= 10.0 {
        let s = format!("{v:.1}");
        s.strip_suffix(".0").map(str::to_owned).unwrap_or(s)
    } else if a >= 0.1 {
        let s = format!("{v:.2}");
        let s = s.trim_end_matches('0').trim_end_matches('.');
        s.to_owned()
    } else {
        format!("{v:.3}")
    }
}

fn circle_points(c: (f64, f64), r: f64) -> Vec<(f64, f64)> {
    (0..=64)
        .map(|k| {
            let a = k as f64 / 64.0 * std::f64::consts::TAU;
            (c.0 + r * a.cos(), c.1 + r * a.sin())
        })
        .collect()
}

fn rect_points(x0: f64, x1: f64, y0: f64, y1: f64) -> Vec<(f64, f64)> {
    vec![(x0, y0), (x1, y0), (x1, y1), (x0, y1), (x0, y0)]
}

/// The outline of an obstacle seen along the axis that is neither `ax` nor `ay`.
fn obstacle_outline(o: &Obstacle, ax: usize, ay: usize) -> Vec<(f64, f64)> {
    match o {
        Obstacle::Sphere { centre_m, radius_m } => {
            circle_points((centre_m[ax], centre_m[ay]), *radius_m)
        }
        Obstacle::Box {
            centre_m,
            half_extents_m: h,
        } => rect_points(
            centre_m[ax] - h[ax],
            centre_m[ax] + h[ax],
            centre_m[ay] - h[ay],
            centre_m[ay] + h[ay],
        ),
        Obstacle::Cylinder {
            base_m,
            radius_m,
            height_m,
        } => {
            if ay == 2 {
                rect_points(
                    base_m[ax] - radius_m,
                    base_m[ax] + radius_m,
                    base_m[2],
                    base_m[2] + height_m,
                )
            } else if ax == 2 {
                rect_points(
                    base_m[2],
                    base_m[2] + height_m,
                    base_m[ay] - radius_m,
                    base_m[ay] + radius_m,
                )
            } else {
                circle_points((base_m[ax], base_m[ay]), *radius_m)
            }
        }
    }
}

/// Data ranges that keep one metre the same length on both axes in a plot area of
/// `w × h` pixels, padding the shorter range.
fn equal_aspect(mut x: (f64, f64), mut y: (f64, f64), w: f64, h: f64) -> ((f64, f64), (f64, f64)) {
    let (dx, dy) = (x.1 - x.0, y.1 - y.0);
    let want = w / h;
    if dx / dy > want {
        let ny = dx / want;
        let pad = (ny - dy) / 2.0;
        y = (y.0 - pad, y.1 + pad);
    } else {
        let nx = dy * want;
        let pad = (nx - dx) / 2.0;
        x = (x.0 - pad, x.1 + pad);
    }
    (x, y)
}

fn bounds(points: impl Iterator<Item = (f64, f64)>) -> Option<((f64, f64), (f64, f64))> {
    let mut b: Option<((f64, f64), (f64, f64))> = None;
    for (x, y) in points {
        if !x.is_finite() || !y.is_finite() {
            continue;
        }
        b = Some(match b {
            None => ((x, x), (y, y)),
            Some(((x0, x1), (y0, y1))) => ((x0.min(x), x1.max(x)), (y0.min(y), y1.max(y))),
        });
    }
    b
}

/// A trajectory view: `ax`/`ay` are the world axes (0 = x, 1 = y, 2 = z) shown
/// horizontally/vertically. Equal scale on both axes.
pub(super) fn trajectories(
    sc: Option<&Scenario>,
    rec: &RecData,
    ax: usize,
    ay: usize,
    width: u32,
) -> Plot {
    let name = ["x", "y", "z"];
    let pts = rec
        .traj
        .iter()
        .flat_map(|t| t.iter().map(|p| (p[ax], p[ay])));
    let arena = sc.map(|s| {
        (
            (s.arena.min_m[ax], s.arena.max_m[ax]),
            (s.arena.min_m[ay], s.arena.max_m[ay]),
        )
    });
    let goal = sc.map(|s| (s.goal.centre_m[ax], s.goal.centre_m[ay], s.goal.radius_m));
    let extra = arena
        .iter()
        .flat_map(|&((x0, x1), (y0, y1))| [(x0, y0), (x1, y1)])
        .chain(
            goal.iter()
                .flat_map(|&(x, y, r)| [(x - r, y - r), (x + r, y + r)]),
        );
    let Some(((x0, x1), (y0, y1))) = bounds(pts.chain(extra)) else {
        return Err("no positions to plot".into());
    };
    let span = ((x1 - x0).max(y1 - y0)).max(1.0);
    let pad = 0.03 * span;
    let (mut xr, mut yr) = ((x0 - pad, x1 + pad), (y0 - pad, y1 + pad));
    if xr.1 - xr.0 < 1e-9 {
        xr = (xr.0 - 1.0, xr.1 + 1.0);
    }
    if yr.1 - yr.0 < 1e-9 {
        yr = (yr.0 - 1.0, yr.1 + 1.0);
    }
    // Plot area ≈ width − y labels − margins; height follows the data, within limits.
    let (label_x, label_y, margin) = (46.0, 58.0, 14.0);
    let plot_w = width as f64 - label_y - 2.0 * margin;
    let aspect = (yr.1 - yr.0) / (xr.1 - xr.0);
    let plot_h = (plot_w * aspect).clamp(170.0, 640.0);
    let height = (plot_h + label_x + 2.0 * margin).round() as u32;
    let (xr, yr) = equal_aspect(xr, yr, plot_w, plot_h);

    crate::font::ensure_registered();
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (width, height)).into_drawing_area();
        root.fill(&WHITE).map_err(err)?;
        let mut chart = ChartBuilder::on(&root)
            .margin(margin as u32)
            .x_label_area_size(label_x as u32)
            .y_label_area_size(label_y as u32)
            .build_cartesian_2d(xr.0..xr.1, yr.0..yr.1)
            .map_err(err)?;
        let fmt = |v: &f64| tick_label(*v);
        style_mesh(
            &mut chart,
            &format!("{} (m)", name[ax]),
            &format!("{} (m)", name[ay]),
            &fmt,
            &fmt,
        )?;
        if let Some(((a0, a1), (b0, b1))) = arena {
            chart
                .draw_series(DashedLineSeries::new(
                    rect_points(a0, a1, b0, b1),
                    6,
                    4,
                    ARENA.stroke_width(1),
                ))
                .map_err(err)?;
        }
        if let Some(s) = sc {
            chart
                .draw_series(s.obstacles.iter().map(|o| {
                    Polygon::new(
                        obstacle_outline(o, ax, ay),
                        OBSTACLE_FILL.mix(0.55).filled(),
                    )
                }))
                .map_err(err)?;
            chart
                .draw_series(s.obstacles.iter().map(|o| {
                    PathElement::new(obstacle_outline(o, ax, ay), OBSTACLE_FILL.stroke_width(1))
                }))
                .map_err(err)?;
        }
        if let Some((gx, gy, r)) = goal {
            chart
                .draw_series(std::iter::once(Polygon::new(
                    circle_points((gx, gy), r),
                    GOAL.mix(0.18).filled(),
                )))
                .map_err(err)?;
            chart
                .draw_series(std::iter::once(PathElement::new(
                    circle_points((gx, gy), r),
                    GOAL.stroke_width(2),
                )))
                .map_err(err)?;
            chart
                .draw_series(std::iter::once(Text::new(
                    "goal",
                    (gx + r * 0.75, gy + r * 0.75),
                    (FONT, 13).into_font().color(&GOAL),
                )))
                .map_err(err)?;
        }
        let thin = rec.traj.len() > 40;
        for (i, t) in rec.traj.iter().enumerate() {
            let c = drone_color(i);
            let line: Vec<(f64, f64)> = t.iter().map(|p| (p[ax], p[ay])).collect();
            chart
                .draw_series(LineSeries::new(
                    line,
                    c.mix(if thin { 0.6 } else { 0.9 })
                        .stroke_width(if thin { 1 } else { 2 }),
                ))
                .map_err(err)?;
        }
        // Start (hollow) and end markers: filled = arrived, × = lost, triangle = still flying.
        for (i, t) in rec.traj.iter().enumerate() {
            let (Some(first), Some(last)) = (t.first(), t.last()) else {
                continue;
            };
            let c = drone_color(i);
            chart
                .draw_series(std::iter::once(Circle::new(
                    (first[ax], first[ay]),
                    4,
                    c.stroke_width(2),
                )))
                .map_err(err)?;
            let end = (last[ax], last[ay]);
            match rec.final_status.get(i).copied().unwrap_or(0) {
                DRONE_ARRIVED => chart
                    .draw_series(std::iter::once(Circle::new(end, 4, c.filled())))
                    .map(|_| ()),
                DRONE_LOST | DRONE_REMOVED => chart
                    .draw_series(std::iter::once(Cross::new(end, 5, c.stroke_width(3))))
                    .map(|_| ()),
                _ => chart
                    .draw_series(std::iter::once(TriangleMarker::new(end, 6, c.filled())))
                    .map(|_| ()),
            }
            .map_err(err)?;
        }
        // The key: each drone's id at its end point, in its colour (up to 64 drones; beyond,
        // the labels would cover the paths), so 16+ similar colours stay tellable apart.
        if rec.traj.len() <= 64 {
            let font = (FONT, if rec.traj.len() > 24 { 10 } else { 12 }).into_font();
            chart
                .draw_series(rec.traj.iter().enumerate().filter_map(|(i, t)| {
                    let last = t.last()?;
                    Some(Text::new(
                        i.to_string(),
                        (last[ax], last[ay]),
                        font.clone().color(&drone_color(i)),
                    ))
                }))
                .map_err(err)?;
        }
        chart
            .draw_series(rec.incidents.iter().take(500).map(|inc| {
                Circle::new(
                    (inc.at_m[ax], inc.at_m[ay]),
                    if inc.obstacle { 7 } else { 9 },
                    DANGER.stroke_width(2),
                )
            }))
            .map_err(err)?;
        root.present().map_err(err)?;
    }
    Ok(finish(svg))
}

/// Minimum separation and obstacle clearance over time, with the `r_min` line.
pub(super) fn separation(series: &[TickPoint], r_min_m: Option<f64>, width: u32) -> Plot {
    let sep: Vec<(f64, f64)> = series
        .iter()
        .filter_map(|p| p.min_separation_m.map(|v| (p.t_s, v)))
        .collect();
    let clr: Vec<(f64, f64)> = series
        .iter()
        .filter_map(|p| p.min_clearance_m.map(|v| (p.t_s, v)))
        .collect();
    if sep.is_empty() && clr.is_empty() {
        return Err("no separation data (fewer than two airborne drones and no obstacles)".into());
    }
    let t1 = series.last().map_or(1.0, |p| p.t_s).max(1e-3);
    let vmax = sep
        .iter()
        .chain(clr.iter())
        .map(|p| p.1)
        .fold(0.0f64, f64::max);
    let r = r_min_m.unwrap_or(0.0);
    // The region near r_min is what matters: clip the y axis at 8 r_min when the data go
    // far above it (the minima, which are what the eye looks for, stay in view).
    let clip = r > 0.0 && vmax > 8.0 * r;
    let ymax = if clip {
        8.0 * r
    } else {
        (vmax.max(r) * 1.08).max(0.1)
    };
    let height = 330;
    chart_svg!((width, height), 58, 0.0..t1, 0.0..ymax, |chart| {
        let fmt = |v: &f64| tick_label(*v);
        style_mesh(
            chart,
            "simulated time (s)",
            if clip {
                "distance (m, clipped at 8 r_min)"
            } else {
                "distance (m)"
            },
            &fmt,
            &fmt,
        )?;
        let clip_pts = |v: &[(f64, f64)]| -> Vec<(f64, f64)> {
            v.iter().map(|&(t, d)| (t, d.min(ymax))).collect()
        };
        if !sep.is_empty() {
            chart
                .draw_series(LineSeries::new(clip_pts(&sep), PALETTE[0].stroke_width(2)))
                .map_err(err)?
                .label("min drone–drone separation")
                .legend(legend_line(PALETTE[0]));
        }
        if !clr.is_empty() {
            chart
                .draw_series(LineSeries::new(clip_pts(&clr), PALETTE[4].stroke_width(2)))
                .map_err(err)?
                .label("min drone–obstacle clearance")
                .legend(legend_line(PALETTE[4]));
        }
        if r > 0.0 {
            chart
                .draw_series(DashedLineSeries::new(
                    vec![(0.0, r), (t1, r)],
                    8,
                    5,
                    DANGER.stroke_width(2),
                ))
                .map_err(err)?
                .label(format!("r_min = {} m", tick_label(r)))
                .legend(legend_line(DANGER));
        }
        // Mark the overall minimum of the separation.
        if let Some(&(t, d)) = sep.iter().min_by(|a, b| a.1.total_cmp(&b.1)) {
            chart
                .draw_series(std::iter::once(Circle::new((t, d), 5, PALETTE[0].filled())))
                .map_err(err)?;
            chart
                .draw_series(std::iter::once({
                    let label = format!("min {} m at {} s", tick_label(d), tick_label(t));
                    // Right of the point, or left of it near the right edge.
                    let dx = if t > 0.6 * t1 {
                        -(label.chars().count() as i32) * 7 - 8
                    } else {
                        8
                    };
                    EmptyElement::at((t, d))
                        + Text::new(label, (dx, -34), (FONT, 13).into_font().color(&INK))
                }))
                .map_err(err)?;
        }
        draw_legend(chart, SeriesLabelPosition::UpperRight)?;
    })
}

/// Drones arrived and lost over time.
pub(super) fn arrivals(series: &[TickPoint], drones: usize, width: u32) -> Plot {
    if series.is_empty() {
        return Err("no ticks".into());
    }
    let t1 = series.last().map_or(1.0, |p| p.t_s).max(1e-3);
    let n = drones.max(1) as f64;
    chart_svg!((width, 330), 58, 0.0..t1, 0.0..n * 1.05, |chart| {
        let fx = |v: &f64| tick_label(*v);
        let fy = |v: &f64| {
            if (v - v.round()).abs() < 1e-9 {
                format!("{v:.0}")
            } else {
                String::new()
            }
        };
        style_mesh(chart, "simulated time (s)", "drones", &fx, &fy)?;
        let step = |f: &dyn Fn(&TickPoint) -> usize| -> Vec<(f64, f64)> {
            let mut v = vec![(0.0, 0.0)];
            let mut last = 0.0;
            for p in series {
                let y = f(p) as f64;
                v.push((p.t_s, last));
                v.push((p.t_s, y));
                last = y;
            }
            v
        };
        chart
            .draw_series(LineSeries::new(step(&|p| p.arrived), GOAL.stroke_width(2)))
            .map_err(err)?
            .label("arrived")
            .legend(legend_line(GOAL));
        if series.iter().any(|p| p.lost > 0) {
            chart
                .draw_series(LineSeries::new(step(&|p| p.lost), DANGER.stroke_width(2)))
                .map_err(err)?
                .label("lost")
                .legend(legend_line(DANGER));
        }
        chart
            .draw_series(DashedLineSeries::new(
                vec![(0.0, n), (t1, n)],
                6,
                4,
                ARENA.stroke_width(1),
            ))
            .map_err(err)?;
        draw_legend(chart, SeriesLabelPosition::LowerRight)?;
    })
}

/// Colour of a latency stage.
pub(super) fn stage_color(stage: &str) -> RGBColor {
    match stage {
        "transport_out" => PALETTE[0],
        "compute" => PALETTE[1],
        "transport_back" => PALETTE[2],
        "round_trip" => PALETTE[3],
        "world_step" => PALETTE[4],
        "tick" => PALETTE[5],
        _ => PALETTE[8],
    }
}

/// Latency distributions per stage: share of samples per log-spaced bin (µs).
/// Stages in [`Stage::ALL`]'s order (the map's own).
pub(super) fn latency(stages: &BTreeMap<Stage, Histogram<u64>>, width: u32) -> Plot {
    let present: Vec<(&str, &Histogram<u64>)> = stages
        .iter()
        .filter(|(_, h)| !h.is_empty())
        .map(|(k, h)| (k.name(), h))
        .collect();
    if present.is_empty() {
        return Err("not profiled".into());
    }
    let lo_ns = present
        .iter()
        .map(|(_, h)| h.min())
        .min()
        .unwrap_or(1)
        .max(1);
    let hi_ns = present
        .iter()
        .map(|(_, h)| h.max())
        .max()
        .unwrap_or(10)
        .max(lo_ns + 1);
    let lo = (lo_ns as f64 / 1000.0).log10().floor();
    let hi = (hi_ns as f64 / 1000.0).log10().ceil().max(lo + 1.0);
    const PER_DECADE: f64 = 12.0;
    let nbins = ((hi - lo) * PER_DECADE).round() as usize;
    let edge = |k: usize| 10f64.powf(lo + k as f64 / PER_DECADE);
    let mut curves = Vec::new();
    let mut ymax = 0.0f64;
    for (stage, h) in &present {
        let mut counts = vec![0u64; nbins];
        for v in h.iter_recorded() {
            let us = v.value_iterated_to() as f64 / 1000.0;
            let k = (((us.max(1e-9)).log10() - lo) * PER_DECADE).floor();
            let k = (k.max(0.0) as usize).min(nbins - 1);
            counts[k] += v.count_at_value();
        }
        let total = h.len().max(1) as f64;
        let mut pts = vec![(edge(0), 0.0)];
        for (k, c) in counts.iter().enumerate() {
            let y = 100.0 * *c as f64 / total;
            ymax = ymax.max(y);
            pts.push((edge(k), y));
            pts.push((edge(k + 1), y));
        }
        pts.push((edge(nbins), 0.0));
        curves.push((*stage, pts));
    }
    let x = (edge(0)..edge(nbins)).log_scale();
    chart_svg!((width, 330), 58, x, 0.0..(ymax * 1.1).max(1.0), |chart| {
        let fx = |v: &f64| {
            if *v >= 1000.0 {
                tick_label(*v / 1000.0) + " ms"
            } else {
                tick_label(*v)
            }
        };
        let fy = |v: &f64| format!("{}%", tick_label(*v));
        style_mesh(
            chart,
            "latency (µs, log scale)",
            "share of samples",
            &fx,
            &fy,
        )?;
        for (stage, pts) in curves {
            let c = stage_color(stage);
            chart
                .draw_series(LineSeries::new(pts, c.stroke_width(2)))
                .map_err(err)?
                .label(stage.replace('_', " "))
                .legend(legend_line(c));
        }
        draw_legend(chart, SeriesLabelPosition::UpperRight)?;
    })
}

/// Order of the timeline's lanes: orchestrator events (faults) first, then world events.
fn lane_rank(kind: &str, source: &str) -> (u8, String) {
    let world = [
        "agent_lost",
        "command_rejected",
        "intruder_refused",
        "separation_loss",
        "obstacle_contact",
        "arrived",
    ];
    if source == "orchestrator" {
        (0, kind.to_string())
    } else if let Some(i) = world.iter().position(|w| *w == kind) {
        (1 + i as u8, String::new())
    } else {
        (20, kind.to_string())
    }
}

/// Colour of an event kind.
pub(super) fn event_color(kind: &str, source: &str) -> RGBColor {
    match kind {
        "arrived" => GOAL,
        "separation_loss" => DANGER,
        "obstacle_contact" => CONTACT,
        // The palette's own colours (the one palette, `style::PALETTE`).
        "agent_lost" => PALETTE[1],
        "command_rejected" => PALETTE[4],
        "intruder_refused" => PALETTE[3],
        _ if source == "orchestrator" => PALETTE[3],
        _ => PALETTE[8],
    }
}

/// How long an event lasted, in ticks, if its payload says so (e.g. a stall).
fn duration_ticks(e: &RecordedEvent) -> Option<f64> {
    ["ticks", "duration_ticks", "for_ticks"]
        .iter()
        .find_map(|k| e.payload.get(*k).and_then(serde_json::Value::as_f64))
        .filter(|v| *v > 0.0)
}

/// The fault and event timeline: one lane per event kind.
pub(super) fn timeline(events: &[RecordedEvent], t_end_s: f64, dt_s: f64, width: u32) -> Plot {
    if events.is_empty() {
        return Err("no events".into());
    }
    let mut lanes: Vec<((u8, String), String, String)> = Vec::new();
    for e in events {
        let rank = lane_rank(&e.kind, &e.source);
        if !lanes.iter().any(|(_, k, s)| *k == e.kind && *s == e.source) {
            lanes.push((rank, e.kind.clone(), e.source.clone()));
        }
    }
    lanes.sort();
    let k = lanes.len();
    // Segment 0 is at the bottom: put the first lane (faults) on top.
    let lane_of = |e: &RecordedEvent| {
        k - 1
            - lanes
                .iter()
                .position(|(_, kind, s)| *kind == e.kind && *s == e.source)
                .unwrap_or(0)
    };
    let t1 = events
        .iter()
        .map(|e| e.sim_time_s)
        .fold(t_end_s, f64::max)
        .max(1e-3);
    let height = (90 + 34 * k) as u32;
    let names: Vec<String> = lanes
        .iter()
        .rev()
        .map(|(_, kind, _)| kind.replace('_', " "))
        .collect();
    chart_svg!(
        (width, height),
        150,
        0.0..t1 * 1.01,
        (0..k).into_segmented(),
        |chart| {
            let fx = |v: &f64| tick_label(*v);
            let fy = |v: &SegmentValue<usize>| match v {
                SegmentValue::CenterOf(i) => names.get(*i).cloned().unwrap_or_default(),
                _ => String::new(),
            };
            chart
                .configure_mesh()
                .x_desc("simulated time (s)")
                .x_label_formatter(&fx)
                .y_label_formatter(&fy)
                .y_labels(k.max(1))
                .label_style((FONT, 13).into_font().color(&INK))
                .axis_desc_style((FONT, 14).into_font().color(&INK))
                .axis_style(INK.mix(0.8))
                .bold_line_style(GRID_BOLD.mix(0.7))
                .light_line_style(GRID.mix(0.6))
                .x_labels(10)
                .draw()
                .map_err(err)?;
            // Bars for events with a duration (stalls, bursts), then markers at every event.
            chart
                .draw_series(events.iter().filter_map(|e| {
                    let d = duration_ticks(e)?;
                    let lane = lane_of(e);
                    let c = event_color(&e.kind, &e.source);
                    Some(Rectangle::new(
                        [
                            (e.sim_time_s, SegmentValue::Exact(lane)),
                            (
                                e.sim_time_s + d * dt_s.max(1e-9),
                                SegmentValue::Exact(lane + 1),
                            ),
                        ],
                        c.mix(0.25).filled(),
                    ))
                }))
                .map_err(err)?;
            chart
                .draw_series(events.iter().map(|e| {
                    let c = event_color(&e.kind, &e.source);
                    let at = (e.sim_time_s, SegmentValue::CenterOf(lane_of(e)));
                    EmptyElement::at(at)
                        + Polygon::new(vec![(0, -6), (6, 0), (0, 6), (-6, 0)], c.mix(0.85).filled())
                }))
                .map_err(err)?;
        }
    )
}
