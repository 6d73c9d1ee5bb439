//! The report's plots, as inline SVG strings drawn with plotters: the trajectory views
//! ([`views`]), the time series and latency (here), the event timeline ([`timeline`]).
use std::collections::BTreeMap;

use hdrhistogram::Histogram;
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;
use swarm_runtime::metrics::timing::Stage;

use super::style::{draw_legend, finish, legend_line, style_mesh, DANGER, FONT, INK, PALETTE};
use super::TickPoint;

type Plot = Result<String, String>;

use super::style::err;

const OBSTACLE_FILL: RGBColor = RGBColor(150, 156, 168);
const GOAL: RGBColor = RGBColor(46, 160, 67);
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

mod timeline;
mod views;
pub(in crate::report) use timeline::{event_color, timeline};
pub(in crate::report) use views::trajectories;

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

/// The chart's map from data to SVG pixels, `[sx, ox, sy, oy]` (pixel = s · value + o), from
/// the corners of its ranges (for the page's script to draw over the plot).
fn pixel_map<DB: DrawingBackend>(
    chart: &ChartContext<'_, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>,
    x: (f64, f64),
    y: (f64, f64),
) -> [f64; 4] {
    let (px0, py0) = chart.backend_coord(&(x.0, y.0));
    let (px1, py1) = chart.backend_coord(&(x.1, y.1));
    let sx = f64::from(px1 - px0) / (x.1 - x.0);
    let sy = f64::from(py1 - py0) / (y.1 - y.0);
    [sx, f64::from(px0) - sx * x.0, sy, f64::from(py0) - sy * y.0]
}

/// `svg` with `attrs` on its root element.
fn with_attrs(svg: String, attrs: &str) -> String {
    svg.replacen("<svg ", &format!("<svg {attrs} "), 1)
}

/// The attributes of a time plot for the page's time cursor: its map and the pixel rows of
/// the y range's ends.
fn time_attrs(m: [f64; 4], y: (f64, f64)) -> String {
    let (top, bottom) = (m[2] * y.1 + m[3], m[2] * y.0 + m[3]);
    format!(
        "data-view=\"time\" data-map=\"{} {} {} {} {top} {bottom}\"",
        m[0], m[1], m[2], m[3]
    )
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
    let map;
    let plot: Plot = chart_svg!((width, height), 58, 0.0..t1, 0.0..ymax, |chart| {
        map = pixel_map(chart, (0.0, t1), (0.0, ymax));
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
    });
    plot.map(|svg| with_attrs(svg, &time_attrs(map, (0.0, ymax))))
}

/// Drones arrived and lost over time.
pub(super) fn arrivals(series: &[TickPoint], drones: usize, width: u32) -> Plot {
    if series.is_empty() {
        return Err("no ticks".into());
    }
    let t1 = series.last().map_or(1.0, |p| p.t_s).max(1e-3);
    let n = drones.max(1) as f64;
    let map;
    let plot: Plot = chart_svg!((width, 330), 58, 0.0..t1, 0.0..n * 1.05, |chart| {
        map = pixel_map(chart, (0.0, t1), (0.0, n * 1.05));
        let fx = |v: &f64| tick_label(*v);
        let fy = |v: &f64| {
            if (v - v.round()).abs() < 1e-9 {
                format!("{v:.0}")
            } else {
                String::new()
            }
        };
        style_mesh(chart, "simulated time (s)", "drones (count)", &fx, &fy)?;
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
    });
    plot.map(|svg| with_attrs(svg, &time_attrs(map, (0.0, n * 1.05))))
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
            "share of samples (%)",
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
