//! The sweep's figures: each metric against the family's parameter, a line per policy.
use std::path::Path;

use super::csv::Row;
use super::grid::Case;
use super::summary::{group, summary_markdown, Group};
use super::{io, SweepError};

type Metric = (&'static str, &'static str, fn(&Group) -> Option<f64>);

const PLOTS: [Metric; 7] = [
    ("success", "success rate", |g| Some(g.success)),
    ("collisions", "drone–drone losses per run", |g| {
        Some(g.collisions.0)
    }),
    ("min-separation", "min separation (m)", |g| g.min_sep.0),
    ("makespan", "makespan (s)", |g| g.makespan),
    ("path-ratio", "path / straight line", |g| g.path_ratio),
    ("planned-ratio", "path / planned one-bend", |g| {
        g.planned_ratio
    }),
    ("compute", "compute per drone per tick (µs)", |g| {
        g.compute_us
    }),
];

/// One SVG: `metric` against the family's parameter (its index when not numeric), a line
/// per policy.
pub fn plot_svg(
    title: &str,
    xlabel: &str,
    series: &[(String, Vec<(f64, f64)>)],
) -> Result<String, String> {
    use crate::report::style::{legend_line, PALETTE};
    use plotters::prelude::*;
    let pts: Vec<(f64, f64)> = series.iter().flat_map(|(_, p)| p.iter().copied()).collect();
    if pts.is_empty() {
        return Err("no data".into());
    }
    let (mut x0, mut x1) = pts.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |a, p| {
        (a.0.min(p.0), a.1.max(p.0))
    });
    let (mut y0, mut y1) = pts.iter().fold((0.0f64, f64::NEG_INFINITY), |a, p| {
        (a.0.min(p.1), a.1.max(p.1))
    });
    if x1 - x0 < 1e-9 {
        x0 -= 0.5;
        x1 += 0.5;
    }
    if y1 - y0 < 1e-9 {
        y1 = y0 + 1.0;
    }
    y1 += 0.08 * (y1 - y0);
    y0 = y0.min(0.0);
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (640, 400)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| e.to_string())?;
        let mut chart = ChartBuilder::on(&root)
            .caption(title, ("sans-serif", 18))
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(60)
            .build_cartesian_2d(x0..x1, y0..y1)
            .map_err(|e| e.to_string())?;
        chart
            .configure_mesh()
            .x_desc(xlabel)
            .y_desc(title)
            .draw()
            .map_err(|e| e.to_string())?;
        for (k, (name, p)) in series.iter().enumerate() {
            let c = PALETTE[k % PALETTE.len()];
            chart
                .draw_series(LineSeries::new(p.iter().copied(), c.stroke_width(2)))
                .map_err(|e| e.to_string())?
                .label(name.as_str())
                .legend(legend_line(c));
            chart
                .draw_series(p.iter().map(|&q| Circle::new(q, 3, c.filled())))
                .map_err(|e| e.to_string())?;
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .draw()
            .map_err(|e| e.to_string())?;
        root.present().map_err(|e| e.to_string())?;
    }
    Ok(svg)
}

pub(super) fn write_summary(
    out: &Path,
    name: &str,
    cases: &[Case],
    rows: &[Row],
) -> Result<(), SweepError> {
    let md = summary_markdown(name, cases, rows);
    let p = out.join("summary.md");
    std::fs::write(&p, md).map_err(io(&p))?;
    let mut families: Vec<&str> = Vec::new();
    for c in cases {
        if !families.contains(&c.family.as_str()) {
            families.push(&c.family);
        }
    }
    for fam in families {
        let fc: Vec<&Case> = cases.iter().filter(|c| c.family == fam).collect();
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
                    c.param.clone()
                } else {
                    format!("{} (index: {})", c.param, values.join(", "))
                }
            }
            _ => "case".into(),
        };
        for (slug, title, get) in PLOTS {
            let series: Vec<(String, Vec<(f64, f64)>)> = policies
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
                                .then(|| get(&group(&rs)).map(|y| (x(i, v), y)))
                                .flatten()
                        })
                        .collect();
                    (p.clone(), pts)
                })
                .collect();
            if let Ok(svg) = plot_svg(title, &xlabel, &series) {
                let p = out.join(format!("{fam}-{slug}.svg"));
                std::fs::write(&p, svg).map_err(io(&p))?;
            }
        }
    }
    Ok(())
}
