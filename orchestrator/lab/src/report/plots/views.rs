//! The trajectory views: from above and from the side, equal scale on both axes.
use plotters::prelude::*;
use swarm_world::protocol::report::{DRONE_ARRIVED, DRONE_CRASHED, DRONE_LOST, DRONE_REMOVED};
use swarm_world::scenario::{Obstacle, Scenario};

use super::super::style::{drone_color, err, finish, style_mesh, DANGER, FONT};
use super::super::RecData;
use super::{pixel_map, tick_label, with_attrs, Plot, ARENA, GOAL, OBSTACLE_FILL};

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
pub(in crate::report) fn trajectories(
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
    let map;
    {
        let root = SVGBackend::with_string(&mut svg, (width, height)).into_drawing_area();
        root.fill(&WHITE).map_err(err)?;
        let mut chart = ChartBuilder::on(&root)
            .margin(margin as u32)
            .x_label_area_size(label_x as u32)
            .y_label_area_size(label_y as u32)
            .build_cartesian_2d(xr.0..xr.1, yr.0..yr.1)
            .map_err(err)?;
        map = pixel_map(&chart, xr, yr);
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
                DRONE_CRASHED => chart
                    .draw_series(std::iter::once(Cross::new(end, 7, BLACK.stroke_width(3))))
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
    let view = if ay == 2 { "side" } else { "top" };
    Ok(with_attrs(
        finish(svg),
        &format!(
            "data-view=\"{view}\" data-ax=\"{ax}\" data-ay=\"{ay}\" data-map=\"{} {} {} {}\"",
            map[0], map[1], map[2], map[3]
        ),
    ))
}
