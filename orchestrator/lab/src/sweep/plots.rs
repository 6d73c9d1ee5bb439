//! The sweep's figures: each metric against the family's parameter, a line per policy.
use std::path::Path;

use super::csv::Row;
use super::shard::CaseLabel;
use super::shard::Manifest;
use super::stats::Estimate;
use super::summary::{group, summary_markdown, Group};
use super::{io, SweepError};

/// The provenance section of summary.md: code, sweep hash, shard, command, and every
/// distinct code version found in the rows (a resumed folder may mix them).
fn provenance_markdown(m: &Manifest, rows: &[Row]) -> String {
    let mut codes: Vec<String> = Vec::new();
    for r in rows {
        let c = format!(
            "{} ({}, dirty {})",
            r.get("provenance.code.version").map_or("?", String::as_str),
            r.get("provenance.code.commit").map_or("?", String::as_str),
            r.get("provenance.code.dirty")
                .filter(|d| !d.is_empty())
                .map_or("unknown", String::as_str),
        );
        if !codes.contains(&c) {
            codes.push(c);
        }
    }
    format!(
        "## Provenance\n\n* sweep `{}`, shard {}, {} of {} cases in this folder\n* sweep hash (sweep file and every resolved scenario, SHA-256): `{}`\n* code: {} (commit `{}`)\n* code of the rows: {}\n* command: `{}`\n* per run: `provenance.*` columns of results.csv (scenario, scenario hash, policy, seed)\n",
        m.name,
        m.shard,
        rows.len(),
        m.grid.len(),
        m.sweep_sha256,
        m.code.label(),
        m.code.commit,
        if codes.is_empty() { "–".to_string() } else { codes.join("; ") },
        m.command,
    )
}

/// A point with its 95 % interval: (x, y, y low, y high).
pub type Point = (f64, f64, f64, f64);

type Metric = (
    &'static str,
    &'static str,
    fn(&Group) -> Option<(f64, f64, f64)>,
);

fn with_ci(e: &Option<Estimate>) -> Option<(f64, f64, f64)> {
    e.map(|e| {
        let (lo, hi) = e.bounds();
        (e.mean, lo, hi)
    })
}

/// Each figure: file slug, y axis label with its unit, the value and its interval.
const PLOTS: [Metric; 7] = [
    (
        "success",
        "success rate (share of runs, Wilson 95 %)",
        |g| g.success_ci.map(|(lo, hi)| (g.success, lo, hi)),
    ),
    ("collisions", "drone–drone losses per run (count)", |g| {
        with_ci(&g.collisions)
    }),
    ("min-separation", "minimum separation per run (m)", |g| {
        with_ci(&g.min_sep)
    }),
    ("makespan", "makespan (s)", |g| with_ci(&g.makespan)),
    ("path-ratio", "path / straight line (ratio)", |g| {
        with_ci(&g.path_ratio)
    }),
    ("planned-ratio", "path / planned path (ratio)", |g| {
        with_ci(&g.planned_ratio)
    }),
    ("compute", "compute per drone per tick (µs)", |g| {
        with_ci(&g.compute_us)
    }),
];

/// An axis label for a dotted scenario key: words instead of `.`/`_`, the unit of the
/// project's naming convention (`_m`, `_mps`, `_s`, `_deg`, `_hz`, `_us`) in brackets.
pub fn axis_label(key: &str) -> String {
    const UNITS: [(&str, &str); 6] = [
        ("_mps", "m/s"),
        ("_deg", "°"),
        ("_hz", "Hz"),
        ("_us", "µs"),
        ("_m", "m"),
        ("_s", "s"),
    ];
    let (stem, unit) = UNITS
        .iter()
        .find_map(|(suffix, unit)| key.strip_suffix(suffix).map(|s| (s, Some(*unit))))
        .unwrap_or((key, None));
    let words = stem.replace(['.', '_'], " ");
    match unit {
        Some(u) => format!("{words} ({u})"),
        None => words,
    }
}

/// The SVG figures' size in CSS pixels (96 per inch: 8.54 × 4.38 in).
const SVG_PX: (u32, u32) = (820, 420);

/// PNG pixels per SVG pixel: 300 dpi over CSS's 96, so the PNG has the SVG's physical size.
#[cfg(feature = "png")]
pub const PNG_SCALE: f64 = 300.0 / 96.0;

/// The PNG figures' size: the SVG's at 300 dpi, rounded up (2563 × 1313 px).
#[cfg(feature = "png")]
pub fn png_px() -> (u32, u32) {
    let up = |v: u32| (f64::from(v) * PNG_SCALE).ceil() as u32;
    (up(SVG_PX.0), up(SVG_PX.1))
}

/// One SVG: a metric against the family's parameter (its index when not numeric), a line
/// per policy with 95 % interval bars, the legend beside the plot (never over the data).
pub fn plot_svg(
    title: &str,
    xlabel: &str,
    series: &[(String, Vec<Point>)],
) -> Result<String, String> {
    use plotters::prelude::*;
    crate::font::ensure_registered();
    let mut svg = String::new();
    draw(
        SVGBackend::with_string(&mut svg, SVG_PX).into_drawing_area(),
        1.0,
        title,
        xlabel,
        series,
    )?;
    Ok(svg)
}

/// The same figure as [`plot_svg`] written to `path` as a 300 dpi PNG: every length (fonts,
/// strokes, margins, markers) scaled by [`PNG_SCALE`].
#[cfg(feature = "png")]
pub fn plot_png(
    path: &Path,
    title: &str,
    xlabel: &str,
    series: &[(String, Vec<Point>)],
) -> Result<(), String> {
    use plotters::prelude::*;
    crate::font::ensure_registered();
    draw(
        BitMapBackend::new(path, png_px()).into_drawing_area(),
        PNG_SCALE,
        title,
        xlabel,
        series,
    )
}

/// Draws one figure on `root`, every length in SVG pixels times `scale`.
fn draw<DB: plotters::prelude::DrawingBackend>(
    root: plotters::prelude::DrawingArea<DB, plotters::coord::Shift>,
    scale: f64,
    title: &str,
    xlabel: &str,
    series: &[(String, Vec<Point>)],
) -> Result<(), String> {
    use crate::report::style::PALETTE;
    use plotters::prelude::*;
    let px = |v: f64| (v * scale).round() as i32;
    let upx = |v: f64| (v * scale).round() as u32;
    let pts: Vec<Point> = series.iter().flat_map(|(_, p)| p.iter().copied()).collect();
    if pts.is_empty() {
        return Err("no data".into());
    }
    let (mut x0, mut x1) = pts.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |a, p| {
        (a.0.min(p.0), a.1.max(p.0))
    });
    let (mut y0, mut y1) = pts.iter().fold((0.0f64, f64::NEG_INFINITY), |a, p| {
        (a.0.min(p.2.min(p.1)), a.1.max(p.3.max(p.1)))
    });
    if !(y0.is_finite() && y1.is_finite()) {
        return Err("no finite data".into());
    }
    // Room for the interval caps at the ends.
    let pad = if x1 - x0 < 1e-9 {
        0.5
    } else {
        0.04 * (x1 - x0)
    };
    x0 -= pad;
    x1 += pad;
    if y1 - y0 < 1e-9 {
        y1 = y0 + 1.0;
    }
    y1 += 0.08 * (y1 - y0);
    y0 = y0.min(0.0);
    let cap = 0.012 * (x1 - x0);
    let e = |e: DrawingAreaErrorKind<DB::ErrorType>| e.to_string();
    root.fill(&WHITE).map_err(e)?;
    let (plot, legend) = root.split_horizontally(px(640.0));
    let mut chart = ChartBuilder::on(&plot)
        .caption(title, ("sans-serif", 17.0 * scale))
        .margin(px(12.0))
        .x_label_area_size(px(44.0))
        .y_label_area_size(px(64.0))
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(e)?;
    // plotters' defaults (12 px labels, 5 px ticks, 1 px lines) made explicit so they scale.
    let label = ("sans-serif", 12.0 * scale);
    chart
        .configure_mesh()
        .x_desc(xlabel)
        .y_desc(title)
        .label_style(label)
        .axis_desc_style(label)
        .set_all_tick_mark_size(px(5.0))
        .axis_style(BLACK.stroke_width(upx(1.0)))
        .bold_line_style(BLACK.mix(0.2).stroke_width(upx(1.0)))
        .light_line_style(BLACK.mix(0.1).stroke_width(upx(1.0)))
        .draw()
        .map_err(e)?;
    for (k, (_, p)) in series.iter().enumerate() {
        let c = PALETTE[k % PALETTE.len()];
        chart
            .draw_series(LineSeries::new(
                p.iter().map(|q| (q.0, q.1)),
                c.stroke_width(upx(2.0)),
            ))
            .map_err(e)?;
        for &(x, _, lo, hi) in p {
            if hi > lo {
                let bar = [
                    vec![(x, lo), (x, hi)],
                    vec![(x - cap, lo), (x + cap, lo)],
                    vec![(x - cap, hi), (x + cap, hi)],
                ];
                chart
                    .draw_series(
                        bar.into_iter()
                            .map(|l| PathElement::new(l, c.stroke_width(upx(1.0)))),
                    )
                    .map_err(e)?;
            }
        }
        chart
            .draw_series(
                p.iter()
                    .map(|q| Circle::new((q.0, q.1), px(3.0), c.filled())),
            )
            .map_err(e)?;
    }
    // The legend: its own panel right of the plot.
    let text = ("sans-serif", 14.0 * scale).into_font();
    legend
        .draw(&Text::new(
            "policy (95 % CI bars)",
            (px(8.0), px(40.0)),
            text.clone(),
        ))
        .map_err(e)?;
    for (k, (name, _)) in series.iter().enumerate() {
        let c = PALETTE[k % PALETTE.len()];
        let y = px(66.0 + 22.0 * k as f64);
        legend
            .draw(&PathElement::new(
                vec![(px(8.0), y), (px(32.0), y)],
                c.stroke_width(upx(2.0)),
            ))
            .map_err(e)?;
        legend
            .draw(&Circle::new((px(20.0), y), px(3.0), c.filled()))
            .map_err(e)?;
        legend
            .draw(&Text::new(
                name.clone(),
                (px(40.0), y - px(7.0)),
                text.clone(),
            ))
            .map_err(e)?;
    }
    root.present().map_err(e)
}

/// Writes summary.md (with the provenance of `manifest`) and the figures.
pub(super) fn write_summary(
    out: &Path,
    manifest: &Manifest,
    cases: &[CaseLabel],
    rows: &[Row],
) -> Result<(), SweepError> {
    let mut md = summary_markdown(&manifest.name, cases, rows);
    md.push_str(&provenance_markdown(manifest, rows));
    let p = out.join("summary.md");
    std::fs::write(&p, md).map_err(io(&p))?;
    let mut families: Vec<&str> = Vec::new();
    for c in cases {
        if !families.contains(&c.family.as_str()) {
            families.push(&c.family);
        }
    }
    for fam in families {
        let fc: Vec<&CaseLabel> = cases.iter().filter(|c| c.family == fam).collect();
        let mut values: Vec<String> = Vec::new();
        let mut policies: Vec<String> = Vec::new();
        for c in &fc {
            if !values.contains(&c.value) {
                values.push(c.value.clone());
            }
            if !policies.contains(&c.policy) {
                policies.push(c.policy.clone());
            }
        }
        let numeric = values.iter().all(|v| v.parse::<f64>().is_ok());
        let x = |i: usize, v: &str| {
            if numeric {
                v.parse().unwrap_or(i as f64)
            } else {
                i as f64
            }
        };
        let xlabel = match fc.first() {
            Some(c) if !c.param.is_empty() => {
                if numeric {
                    axis_label(&c.param)
                } else {
                    format!("{} (index: {})", axis_label(&c.param), values.join(", "))
                }
            }
            _ => "case".into(),
        };
        for (slug, title, get) in PLOTS {
            let series: Vec<(String, Vec<Point>)> = policies
                .iter()
                .map(|p| {
                    let pts = values
                        .iter()
                        .enumerate()
                        .filter_map(|(i, v)| {
                            let rs: Vec<&Row> = rows
                                .iter()
                                .filter(|r| {
                                    r.get("family").map(String::as_str) == Some(fam)
                                        && r.get("value") == Some(v)
                                        && r.get("policy") == Some(p)
                                })
                                .collect();
                            (!rs.is_empty())
                                .then(|| get(&group(&rs)).map(|(y, lo, hi)| (x(i, v), y, lo, hi)))
                                .flatten()
                        })
                        .collect();
                    (p.clone(), pts)
                })
                .collect();
            if let Ok(svg) = plot_svg(title, &xlabel, &series) {
                let p = out.join(format!("{fam}-{slug}.svg"));
                std::fs::write(&p, svg).map_err(io(&p))?;
                #[cfg(feature = "png")]
                {
                    let p = out.join(format!("{fam}-{slug}.png"));
                    plot_png(&p, title, &xlabel, &series).map_err(|e| {
                        io(&p)(std::io::Error::other(format!("drawing the PNG: {e}")))
                    })?;
                }
            }
        }
    }
    Ok(())
}
