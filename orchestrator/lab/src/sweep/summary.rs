//! summary.md: the runs of each (family, value, policy) aggregated into one table row.
use super::csv::Row;
use super::grid::Case;

fn num(r: &Row, k: &str) -> Option<f64> {
    r.get(k).and_then(|v| v.parse::<f64>().ok())
}

fn mean(v: &[f64]) -> Option<f64> {
    (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64)
}

fn sd(v: &[f64]) -> Option<f64> {
    let m = mean(v)?;
    (v.len() > 1)
        .then(|| (v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (v.len() - 1) as f64).sqrt())
}

/// A run succeeded: every drone arrived and no drone–drone or drone–obstacle loss.
pub fn success(r: &Row) -> bool {
    num(r, "arrived") == num(r, "drones")
        && num(r, "collisions_drone_drone") == Some(0.0)
        && num(r, "collisions_drone_obstacle") == Some(0.0)
}

/// The aggregated figures of one (family, value, policy) group.
#[derive(Debug, Clone, Default)]
pub struct Group {
    /// Runs.
    pub runs: usize,
    /// Share of successful runs.
    pub success: f64,
    /// Mean share of drones arrived.
    pub arrived: f64,
    /// Mean drone–drone losses per run (and sd).
    pub collisions: (f64, f64),
    /// Mean drone–obstacle contacts per run.
    pub obstacle: f64,
    /// Smallest minimum separation over the runs, and the mean.
    pub min_sep: (Option<f64>, Option<f64>),
    /// Mean makespan of runs with an arrival.
    pub makespan: Option<f64>,
    /// Mean path ratio to the straight line.
    pub path_ratio: Option<f64>,
    /// Mean path ratio to the planned one-bend length.
    pub planned_ratio: Option<f64>,
    /// Mean compute per drone per tick (median of each run), µs.
    pub compute_us: Option<f64>,
    /// Mean condition-violation pair-ticks per run.
    pub violations: f64,
    /// Total losses with / without a violation in the window.
    pub losses_with: f64,
    /// Total losses without.
    pub losses_without: f64,
    /// Mean intention angle error, degrees; mean p95.
    pub angle: (Option<f64>, Option<f64>),
    /// Mean intention speed error, m/s.
    pub speed_err: Option<f64>,
    /// Mean infeasible commands per run.
    pub infeasible: f64,
    /// Mean commands with slack (VR-ORCA) per run.
    pub slack: f64,
    /// Total losses per class: crossing, shared bend, near legs, apart (+ no legs).
    pub classes: [f64; 4],
}

/// Aggregates rows.
pub fn group(rows: &[&Row]) -> Group {
    let col = |k: &str| -> Vec<f64> { rows.iter().filter_map(|r| num(r, k)).collect() };
    let share =
        |r: &Row| num(r, "arrived").unwrap_or(0.0) / num(r, "drones").unwrap_or(1.0).max(1.0);
    let coll = col("collisions_drone_drone");
    let seps = col("min_separation_m");
    Group {
        runs: rows.len(),
        success: rows.iter().filter(|r| success(r)).count() as f64 / rows.len().max(1) as f64,
        arrived: mean(&rows.iter().map(|r| share(r)).collect::<Vec<_>>()).unwrap_or(0.0),
        collisions: (mean(&coll).unwrap_or(0.0), sd(&coll).unwrap_or(0.0)),
        obstacle: mean(&col("collisions_drone_obstacle")).unwrap_or(0.0),
        min_sep: (seps.iter().copied().reduce(f64::min), mean(&seps)),
        makespan: mean(&col("makespan_s")),
        path_ratio: mean(&col("path_length_ratio")),
        planned_ratio: mean(&col("planned_length_ratio")),
        compute_us: mean(&col("latency_us.compute.p50")),
        violations: mean(&col("condition_violations")).unwrap_or(0.0),
        losses_with: col("separation_losses_with_violation").iter().sum(),
        losses_without: col("separation_losses_without_violation").iter().sum(),
        angle: (
            mean(&col("intention.angle_mean_deg")),
            mean(&col("intention.angle_p95_deg")),
        ),
        speed_err: mean(&col("intention.speed_error_mean_mps")),
        infeasible: mean(&col("infeasible_commands")).unwrap_or(0.0),
        slack: mean(&col("slack_commands")).unwrap_or(0.0),
        classes: [
            col("loss_classes.crossing").iter().sum(),
            col("loss_classes.shared_bend").iter().sum(),
            col("loss_classes.near_legs").iter().sum(),
            col("loss_classes.apart").iter().sum::<f64>()
                + col("loss_classes.no_legs").iter().sum::<f64>(),
        ],
    }
}

fn f(v: Option<f64>, d: usize) -> String {
    v.map_or("–".into(), |x| format!("{x:.d$}"))
}

/// The markdown tables of a sweep (one per family).
pub fn summary_markdown(name: &str, cases: &[Case], rows: &[Row]) -> String {
    let mut o = format!("# Sweep `{name}`\n\n");
    o.push_str("Success = every drone arrived with no drone–drone or drone–obstacle loss. Collisions = drone–drone separation losses per run (mean ± sd). Min sep = smallest centre distance (min over runs / mean). Path/straight and path/planned = flown length over the straight start–goal line and over the planned one-bend length at the first command (arrived drones). Compute = median compute per drone per tick (µs, mean over runs). Viol = condition-violation pair-ticks per run; losses w/ / w/o = separation losses with / without a violation of the pair in the 2 s before; cross / shared / near / apart = the losses by class of the pair's first legs at the window's start (docs/results.md; apart includes the rare no-legs); angle = mean / p95 angle between the paper's assumed and the flown velocity of neighbours (°). Infeasible / slack = commands per run whose avoidance problem was infeasible (fallback) / needed slack (VR-ORCA).\n\n");
    let mut families: Vec<&str> = Vec::new();
    for c in cases {
        if !families.contains(&c.family.as_str()) {
            families.push(&c.family);
        }
    }
    for fam in families {
        let fam_cases: Vec<&Case> = cases.iter().filter(|c| c.family == fam).collect();
        let param = fam_cases.first().map_or("", |c| c.param.as_str());
        o.push_str(&format!("## {fam}\n\n"));
        o.push_str(&format!(
            "| {} | policy | runs | success | arrived | collisions | obst. | min sep (m) | makespan (s) | path/straight | path/planned | compute (µs) | viol | losses w/ / w/o | cross / shared / near / apart | angle (°) | infeasible | slack |\n",
            if param.is_empty() { "value" } else { param }
        ));
        o.push_str("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n");
        let mut keys: Vec<(String, String)> = Vec::new();
        for c in &fam_cases {
            let k = (c.value.clone(), c.policy.clone());
            if !keys.contains(&k) {
                keys.push(k);
            }
        }
        for (value, policy) in keys {
            let rs: Vec<&Row> = rows
                .iter()
                .filter(|r| {
                    r.get("family").map(String::as_str) == Some(fam)
                        && r.get("value") == Some(&value)
                        && r.get("policy") == Some(&policy)
                })
                .collect();
            if rs.is_empty() {
                continue;
            }
            let g = group(&rs);
            o.push_str(&format!(
                "| {} | {} | {} | {:.0}% | {:.0}% | {:.2} ± {:.2} | {:.2} | {} / {} | {} | {} | {} | {} | {:.1} | {:.0} / {:.0} | {:.0} / {:.0} / {:.0} / {:.0} | {} / {} | {:.1} | {:.1} |\n",
                if value.is_empty() { "–" } else { &value },
                policy,
                g.runs,
                100.0 * g.success,
                100.0 * g.arrived,
                g.collisions.0,
                g.collisions.1,
                g.obstacle,
                f(g.min_sep.0, 2),
                f(g.min_sep.1, 2),
                f(g.makespan, 1),
                f(g.path_ratio, 3),
                f(g.planned_ratio, 3),
                f(g.compute_us, 0),
                g.violations,
                g.losses_with,
                g.losses_without,
                g.classes[0],
                g.classes[1],
                g.classes[2],
                g.classes[3],
                f(g.angle.0, 1),
                f(g.angle.1, 1),
                g.infeasible,
                g.slack,
            ));
        }
        o.push('\n');
    }
    o
}
