//! The sweep's figures (each metric against the family's parameter, a line per policy,
//! drawn by [`super::figure`]) and summary.md's provenance.
use std::path::Path;

use super::csv::Row;
use super::figure::{plot_svg, Figure, Point, Reference};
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

/// One figure: file slug, y axis label with its unit, the value with its interval, and the
/// quantity's physical range (the interval bars are clipped to it).
struct Metric {
    slug: &'static str,
    y_label: &'static str,
    get: fn(&Group) -> Option<(f64, f64, f64)>,
    range: (f64, f64),
}

fn with_ci(e: &Option<Estimate>) -> Option<(f64, f64, f64)> {
    e.map(|e| {
        let (lo, hi) = e.bounds();
        (e.mean, lo, hi)
    })
}

impl Metric {
    /// The group's value and its interval clipped to the quantity's range.
    fn point(&self, g: &Group) -> Option<(f64, f64, f64)> {
        let (y, lo, hi) = (self.get)(g)?;
        let (a, b) = self.range;
        Some((y, lo.clamp(a, b), hi.clamp(a, b)))
    }
}

const NON_NEGATIVE: (f64, f64) = (0.0, f64::INFINITY);

/// Every figure of a family.
const PLOTS: [Metric; 7] = [
    Metric {
        slug: "success",
        y_label: "success rate (share of runs, 0–1)",
        get: |g| g.success_ci.map(|(lo, hi)| (g.success, lo, hi)),
        range: (0.0, 1.0),
    },
    Metric {
        slug: "collisions",
        y_label: "drone–drone losses per run (count)",
        get: |g| with_ci(&g.collisions),
        range: NON_NEGATIVE,
    },
    Metric {
        slug: "min-separation",
        y_label: "minimum separation per run (m)",
        get: |g| with_ci(&g.min_sep),
        range: NON_NEGATIVE,
    },
    Metric {
        slug: "makespan",
        y_label: "makespan (s)",
        get: |g| with_ci(&g.makespan),
        range: NON_NEGATIVE,
    },
    Metric {
        slug: "path-ratio",
        y_label: "path / straight line (ratio)",
        get: |g| with_ci(&g.path_ratio),
        range: NON_NEGATIVE,
    },
    Metric {
        slug: "planned-ratio",
        y_label: "path / planned path (ratio)",
        get: |g| with_ci(&g.planned_ratio),
        range: NON_NEGATIVE,
    },
    Metric {
        slug: "compute",
        y_label: "compute per drone per tick (µs)",
        get: |g| with_ci(&g.compute_us),
        range: NON_NEGATIVE,
    },
];

/// The point of figure `slug` for a group, its interval clipped (for tests).
#[cfg(test)]
pub(super) fn point_of(slug: &str, g: &Group) -> Option<(f64, f64, f64)> {
    PLOTS.iter().find(|m| m.slug == slug)?.point(g)
}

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
    let mut user_policies: Vec<String> = Vec::new();
    for c in cases {
        if !families.contains(&c.family.as_str()) {
            families.push(&c.family);
        }
        if swarm_runtime::metrics::applies::declared(&c.policy).is_none()
            && !user_policies.contains(&c.policy)
        {
            user_policies.push(c.policy.clone());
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
            _ => "case (index)".into(),
        };
        let runs_of = |v: &str, p: Option<&str>| -> Vec<&Row> {
            rows.iter()
                .filter(|r| {
                    r.get("family").map(String::as_str) == Some(fam)
                        && r.get("value").map(String::as_str) == Some(v)
                        && p.is_none_or(|p| r.get("policy").map(String::as_str) == Some(p))
                })
                .collect()
        };
        // r_min at each value (the runs' scenario; it changes when it is the parameter).
        let r_min: Vec<(f64, f64)> = values
            .iter()
            .enumerate()
            .filter_map(|(i, v)| Some((x(i, v), group(&runs_of(v, None)).r_min_m?)))
            .collect();
        let constant = r_min.windows(2).all(|w| (w[0].1 - w[1].1).abs() < 1e-12);
        let r_min_line = r_min.first().map(|&(_, r)| Reference {
            label: if constant {
                format!("r_min = {r} m")
            } else {
                "r_min".to_string()
            },
            points: if constant {
                vec![(0.0, r)]
            } else {
                r_min.clone()
            },
        });
        for metric in &PLOTS {
            let series: Vec<(String, Vec<Point>)> = policies
                .iter()
                .map(|p| {
                    let pts = values
                        .iter()
                        .enumerate()
                        .filter_map(|(i, v)| {
                            let rs = runs_of(v, Some(p));
                            (!rs.is_empty())
                                .then(|| {
                                    metric
                                        .point(&group(&rs))
                                        .map(|(y, lo, hi)| (x(i, v), y, lo, hi))
                                })
                                .flatten()
                        })
                        .collect();
                    (p.clone(), pts)
                })
                .collect();
            let fig = Figure {
                y_label: metric.y_label,
                x_label: &xlabel,
                series: &series,
                reference: (metric.slug == "min-separation")
                    .then_some(r_min_line.as_ref())
                    .flatten(),
                user_policies: &user_policies,
            };
            if let Ok(svg) = plot_svg(&fig) {
                let p = out.join(format!("{fam}-{}.svg", metric.slug));
                std::fs::write(&p, svg).map_err(io(&p))?;
                #[cfg(feature = "png")]
                {
                    let p = out.join(format!("{fam}-{}.png", metric.slug));
                    super::figure::plot_png(&p, &fig).map_err(|e| {
                        io(&p)(std::io::Error::other(format!("drawing the PNG: {e}")))
                    })?;
                }
            }
        }
    }
    Ok(())
}
