//! One sweep figure, ready for a paper as it comes out: a metric against the family's
//! parameter, a line per policy in the policy's own colour and marker (the same in every
//! figure and every sweep: `report::style::policy_style`), 95 % interval bars clipped by the
//! caller at the quantity's physical bounds, the policies' points side by side at each value
//! (1.4 % of the axis apart, so that intervals do not hide each other), an optional
//! reference line (`r_min`), labelled
//! axes with units, the legend in its own panel beside the plot (never over the data), no
//! title (the caption belongs to the paper). SVG at 7.9 × 4.6 in; under the `png` feature
//! also a 300 dpi PNG of the same physical size, every length scaled.
use crate::report::style::{policy_style, Marker, DANGER, FONT};

/// A point with its 95 % interval: (x, y, y low, y high).
pub type Point = (f64, f64, f64, f64);

/// A horizontal reference the data are read against, such as `r_min`.
#[derive(Debug, Clone)]
pub struct Reference {
    /// Its legend entry.
    pub label: String,
    /// (x, y) points: one value is drawn across the plot, several as a dashed line through
    /// them (a reference that changes with the parameter).
    pub points: Vec<(f64, f64)>,
}

/// What one figure shows.
#[derive(Debug, Clone, Copy)]
pub struct Figure<'a> {
    /// The y axis: quantity and unit.
    pub y_label: &'a str,
    /// The x axis: parameter and unit.
    pub x_label: &'a str,
    /// One series per policy: its name and its points.
    pub series: &'a [(String, Vec<Point>)],
    /// A reference line, if the metric has one.
    pub reference: Option<&'a Reference>,
    /// The policies of the whole sweep that are not built in, in order of first appearance
    /// (their colours and markers).
    pub user_policies: &'a [String],
}

/// The SVG figures' size in CSS pixels (96 per inch: 7.92 × 4.58 in).
pub const SVG_PX: (u32, u32) = (760, 440);
/// Width of the legend panel at the right, CSS px.
pub const LEGEND_PX: u32 = 170;
/// Tick labels, CSS px (11.25 pt at the SVG's size; 8 pt at 5.6 in wide).
const LABEL_PX: f64 = 15.0;
/// Axis descriptions and legend, CSS px.
const DESC_PX: f64 = 16.0;

/// PNG pixels per SVG pixel: 300 dpi over CSS's 96, so the PNG has the SVG's physical size.
#[cfg(feature = "png")]
pub const PNG_SCALE: f64 = 300.0 / 96.0;

/// The PNG figures' size: the SVG's at 300 dpi, rounded up (2375 × 1375 px).
#[cfg(feature = "png")]
pub fn png_px() -> (u32, u32) {
    let up = |v: u32| (f64::from(v) * PNG_SCALE).ceil() as u32;
    (up(SVG_PX.0), up(SVG_PX.1))
}

/// The figure as an SVG document.
pub fn plot_svg(fig: &Figure) -> Result<String, String> {
    use plotters::prelude::*;
    crate::font::ensure_registered();
    let mut svg = String::new();
    draw(
        SVGBackend::with_string(&mut svg, SVG_PX).into_drawing_area(),
        1.0,
        fig,
    )?;
    Ok(svg)
}

/// The same figure as [`plot_svg`] written to `path` as a 300 dpi PNG: every length (fonts,
/// strokes, margins, markers) scaled by [`PNG_SCALE`].
#[cfg(feature = "png")]
pub fn plot_png(path: &std::path::Path, fig: &Figure) -> Result<(), String> {
    use plotters::prelude::*;
    crate::font::ensure_registered();
    draw(
        BitMapBackend::new(path, png_px()).into_drawing_area(),
        PNG_SCALE,
        fig,
    )
}

/// A range of an axis: (low, high).
type Span = (f64, f64);

/// The data ranges: every point and interval, the reference, 0 on the y axis.
fn ranges(fig: &Figure) -> Result<(Span, Span), String> {
    let pts: Vec<Point> = fig
        .series
        .iter()
        .flat_map(|(_, p)| p.iter().copied())
        .collect();
    if pts.is_empty() {
        return Err("no data".into());
    }
    let refs = fig.reference.map_or(&[][..], |r| &r.points[..]);
    let (mut x0, mut x1) = pts.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |a, p| {
        (a.0.min(p.0), a.1.max(p.0))
    });
    let (mut y0, mut y1) = pts.iter().fold((0.0f64, f64::NEG_INFINITY), |a, p| {
        (a.0.min(p.2.min(p.1)), a.1.max(p.3.max(p.1)))
    });
    for &(_, y) in refs {
        y1 = y1.max(y);
    }
    if !(y0.is_finite() && y1.is_finite() && x0.is_finite() && x1.is_finite()) {
        return Err("no finite data".into());
    }
    // Room for the interval caps and the side-by-side policies at the ends.
    let side = 0.007 * fig.series.len().saturating_sub(1) as f64;
    let pad = if x1 - x0 < 1e-9 {
        0.5
    } else {
        (0.04 + side) * (x1 - x0)
    };
    x0 -= pad;
    x1 += pad;
    if y1 - y0 < 1e-9 {
        y1 = y0 + 1.0;
    }
    y1 += 0.08 * (y1 - y0);
    y0 = y0.min(0.0);
    Ok(((x0, x1), (y0, y1)))
}

/// Draws one figure on `root`, every length in SVG pixels times `scale`.
fn draw<DB: plotters::prelude::DrawingBackend>(
    root: plotters::prelude::DrawingArea<DB, plotters::coord::Shift>,
    scale: f64,
    fig: &Figure,
) -> Result<(), String> {
    use plotters::prelude::*;
    let px = |v: f64| (v * scale).round() as i32;
    let upx = |v: f64| (v * scale).round() as u32;
    let ((x0, x1), (y0, y1)) = ranges(fig)?;
    let cap = 0.008 * (x1 - x0);
    let e = |e: DrawingAreaErrorKind<DB::ErrorType>| e.to_string();
    root.fill(&WHITE).map_err(e)?;
    let (plot, legend) = root.split_horizontally(px(f64::from(SVG_PX.0 - LEGEND_PX)));
    let mut chart = ChartBuilder::on(&plot)
        .margin(px(14.0))
        .x_label_area_size(px(52.0))
        .y_label_area_size(px(72.0))
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(e)?;
    let label = (FONT, LABEL_PX * scale).into_font();
    let desc = (FONT, DESC_PX * scale).into_font();
    chart
        .configure_mesh()
        .x_desc(fig.x_label)
        .y_desc(fig.y_label)
        .label_style(label)
        .axis_desc_style(desc.clone())
        .set_all_tick_mark_size(px(5.0))
        .x_labels(8)
        .y_labels(7)
        .axis_style(BLACK.stroke_width(upx(1.0)))
        .bold_line_style(BLACK.mix(0.15).stroke_width(upx(1.0)))
        .light_line_style(BLACK.mix(0.06).stroke_width(upx(1.0)))
        .draw()
        .map_err(e)?;
    if let Some(r) = fig.reference {
        let line: Vec<(f64, f64)> = match r.points[..] {
            [(_, y)] => vec![(x0, y), (x1, y)],
            _ => r.points.clone(),
        };
        chart
            .draw_series(DashedLineSeries::new(
                line,
                px(8.0).max(1) as u32,
                px(5.0).max(1) as u32,
                DANGER.stroke_width(upx(2.0)),
            ))
            .map_err(e)?;
    }
    // Each policy's points a little apart along x, so that intervals at one value do not
    // hide each other.
    let m = fig.series.len() as f64;
    let dodge = 0.014 * (x1 - x0);
    for (k, (name, p)) in fig.series.iter().enumerate() {
        let (c, marker) = policy_style(name, fig.user_policies);
        let dx = (k as f64 - (m - 1.0) / 2.0) * dodge;
        let p: Vec<Point> = p.iter().map(|q| (q.0 + dx, q.1, q.2, q.3)).collect();
        chart
            .draw_series(LineSeries::new(
                p.iter().map(|q| (q.0, q.1)),
                c.stroke_width(upx(2.0)),
            ))
            .map_err(e)?;
        for &(x, _, lo, hi) in &p {
            if hi > lo {
                let bar = [
                    vec![(x, lo), (x, hi)],
                    vec![(x - cap, lo), (x + cap, lo)],
                    vec![(x - cap, hi), (x + cap, hi)],
                ];
                chart
                    .draw_series(
                        bar.into_iter()
                            .map(|l| PathElement::new(l, c.stroke_width(upx(1.5)))),
                    )
                    .map_err(e)?;
            }
        }
        for q in &p {
            draw_marker(chart.plotting_area(), (q.0, q.1), marker, px(4.5), c)?;
        }
    }
    // The legend: its own panel right of the plot.
    let text = (FONT, DESC_PX * scale).into_font();
    legend
        .draw(&Text::new("policy", (px(8.0), px(28.0)), text.clone()))
        .map_err(e)?;
    legend
        .draw(&Text::new(
            "bars: 95 % CI",
            (px(8.0), px(48.0)),
            (FONT, LABEL_PX * scale).into_font().color(&BLACK.mix(0.6)),
        ))
        .map_err(e)?;
    let mut y = px(78.0);
    for (name, _) in fig.series {
        let (c, marker) = policy_style(name, fig.user_policies);
        legend
            .draw(&PathElement::new(
                vec![(px(8.0), y), (px(34.0), y)],
                c.stroke_width(upx(2.0)),
            ))
            .map_err(e)?;
        draw_marker(&legend, (px(21.0), y), marker, px(4.5), c)?;
        legend
            .draw(&Text::new(
                name.clone(),
                (px(42.0), y - px(8.0)),
                text.clone(),
            ))
            .map_err(e)?;
        y += px(24.0);
    }
    if let Some(r) = fig.reference {
        legend
            .draw(&PathElement::new(
                vec![(px(8.0), y), (px(16.0), y)],
                DANGER.stroke_width(upx(2.0)),
            ))
            .map_err(e)?;
        legend
            .draw(&PathElement::new(
                vec![(px(22.0), y), (px(34.0), y)],
                DANGER.stroke_width(upx(2.0)),
            ))
            .map_err(e)?;
        legend
            .draw(&Text::new(r.label.clone(), (px(42.0), y - px(8.0)), text))
            .map_err(e)?;
    }
    root.present().map_err(e)
}

/// Draws `marker` of half-size `r` pixels in `c` at `at` (a data point of a chart's plotting
/// area, or a pixel of the legend panel).
fn draw_marker<DB, CT>(
    area: &plotters::prelude::DrawingArea<DB, CT>,
    at: CT::From,
    marker: Marker,
    r: i32,
    c: plotters::style::RGBColor,
) -> Result<(), String>
where
    DB: plotters::prelude::DrawingBackend,
    CT: plotters::coord::CoordTranslate,
{
    use plotters::prelude::*;
    let fill = c.filled();
    let here = EmptyElement::at(at);
    match marker {
        Marker::Circle => area.draw(&(here + Circle::new((0, 0), r, fill))),
        Marker::Square => area.draw(&(here + Rectangle::new([(-r, -r), (r, r)], fill))),
        Marker::Triangle => {
            let t = r + 1;
            area.draw(&(here + Polygon::new(vec![(0, -t), (t, r), (-t, r)], fill)))
        }
        Marker::Diamond => {
            let d = r + 1;
            area.draw(&(here + Polygon::new(vec![(0, -d), (d, 0), (0, d), (-d, 0)], fill)))
        }
        Marker::Cross => {
            let w = (f64::from(r) / 2.5).round().max(1.0) as u32;
            area.draw(&(here + Cross::new((0, 0), r, c.stroke_width(w))))
        }
    }
    .map_err(|e| e.to_string())
}
