//! summary.md: the runs of each (family, value, policy) aggregated into one table row, with
//! 95 % intervals (Wilson for the success rate, t for means) and the number of runs.
use swarm_runtime::metrics::applies::{applies, Evidence, PaperFigure};

use super::csv::Row;
use super::shard::CaseLabel;
use super::stats::{wilson, Estimate};

fn num(r: &Row, k: &str) -> Option<f64> {
    r.get(k).and_then(|v| v.parse::<f64>().ok())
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
    /// Wilson 95 % interval of the success rate.
    pub success_ci: Option<(f64, f64)>,
    /// Share of drones arrived (mean over runs).
    pub arrived: Option<Estimate>,
    /// Drones crashed per run (bodies that touched an obstacle or another drone).
    pub crashed: Option<Estimate>,
    /// Drone–drone losses per run.
    pub collisions: Option<Estimate>,
    /// Drone–obstacle contacts per run.
    pub obstacle: Option<Estimate>,
    /// Smallest minimum separation over the runs, m.
    pub min_sep_min: Option<f64>,
    /// Minimum separation per run, m.
    pub min_sep: Option<Estimate>,
    /// Makespan of runs with an arrival, s.
    pub makespan: Option<Estimate>,
    /// Path ratio to the straight line.
    pub path_ratio: Option<Estimate>,
    /// Path ratio to the planned path (every reported bend).
    pub planned_ratio: Option<Estimate>,
    /// Compute per drone per tick (median of each run), µs.
    pub compute_us: Option<Estimate>,
    /// Condition-violation pair-ticks per run.
    pub violations: Option<Estimate>,
    /// Total losses with a violation in the window.
    pub losses_with: f64,
    /// Total losses without.
    pub losses_without: f64,
    /// Mean intention angle error, degrees; mean p95.
    pub angle: (Option<f64>, Option<f64>),
    /// Intention speed error, m/s.
    pub speed_err: Option<Estimate>,
    /// Infeasible commands per run.
    pub infeasible: Option<Estimate>,
    /// Commands with slack (VR-ORCA) per run.
    pub slack: Option<Estimate>,
    /// Total losses per class: crossing, shared bend, near legs, apart (+ no legs).
    pub classes: [f64; 4],
    /// What the runs show the policy produced (for `n/a`: `metrics::applies`).
    pub evidence: Evidence,
    /// The scenario's r_min of the runs, m (their largest; None in rows before the column).
    pub r_min_m: Option<f64>,
}

/// Aggregates rows.
pub fn group(rows: &[&Row]) -> Group {
    let col = |k: &str| -> Vec<f64> { rows.iter().filter_map(|r| num(r, k)).collect() };
    let est = |k: &str| Estimate::of(&col(k));
    let share =
        |r: &Row| num(r, "arrived").unwrap_or(0.0) / num(r, "drones").unwrap_or(1.0).max(1.0);
    let successes = rows.iter().filter(|r| success(r)).count();
    let seps = col("min_separation_m");
    Group {
        runs: rows.len(),
        success: successes as f64 / rows.len().max(1) as f64,
        success_ci: wilson(successes, rows.len()),
        arrived: Estimate::of(&rows.iter().map(|r| share(r)).collect::<Vec<_>>()),
        crashed: est("crashed"),
        collisions: est("collisions_drone_drone"),
        obstacle: est("collisions_drone_obstacle"),
        min_sep_min: seps.iter().copied().reduce(f64::min),
        min_sep: Estimate::of(&seps),
        makespan: est("makespan_s"),
        path_ratio: est("path_length_ratio"),
        planned_ratio: est("planned_length_ratio"),
        compute_us: est("latency_us.compute.p50"),
        violations: est("condition_violations"),
        losses_with: col("separation_losses_with_violation").iter().sum(),
        losses_without: col("separation_losses_without_violation").iter().sum(),
        angle: (
            Estimate::of(&col("intention.angle_mean_deg")).map(|e| e.mean),
            Estimate::of(&col("intention.angle_p95_deg")).map(|e| e.mean),
        ),
        speed_err: est("intention.speed_error_mean_mps"),
        infeasible: est("infeasible_commands"),
        slack: est("slack_commands"),
        classes: [
            col("loss_classes.crossing").iter().sum(),
            col("loss_classes.shared_bend").iter().sum(),
            col("loss_classes.near_legs").iter().sum(),
            col("loss_classes.apart").iter().sum::<f64>()
                + col("loss_classes.no_legs").iter().sum::<f64>(),
        ],
        evidence: rows
            .iter()
            .map(|r| Evidence::from_keys(|k| num(r, k)))
            .fold(Evidence::default(), Evidence::and),
        r_min_m: col("r_min_m").into_iter().reduce(f64::max),
    }
}

fn f(v: Option<f64>, d: usize) -> String {
    v.map_or("–".into(), |x| format!("{x:.d$}"))
}

fn e(v: &Option<Estimate>, d: usize) -> String {
    v.as_ref().map_or("–".into(), |x| x.text(d))
}

/// With at least two significant digits (sub-µs compute: `0.43`, not `0`).
fn e_sig(v: &Option<Estimate>) -> String {
    v.as_ref().map_or("–".into(), |x| x.text_sig(2))
}

/// `80 % [49–94]`: a rate in percent with its Wilson interval.
fn rate(p: f64, ci: Option<(f64, f64)>) -> String {
    match ci {
        Some((lo, hi)) => format!("{:.0} % [{:.0}–{:.0}]", 100.0 * p, 100.0 * lo, 100.0 * hi),
        None => "–".into(),
    }
}

/// The paper-specific cells of a row (viol, losses w/ / w/o, classes, angle, infeasible,
/// slack), each ` n/a ` where it does not apply to the policy (`metrics::applies`).
pub fn paper_cells(policy: &str, g: &Group) -> [String; 6] {
    let cell = |figure: PaperFigure, text: String| {
        if applies(figure, policy, &g.evidence) {
            format!(" {text} ")
        } else {
            " n/a ".to_string()
        }
    };
    [
        cell(PaperFigure::Violations, e(&g.violations, 1)),
        cell(
            PaperFigure::Violations,
            format!("{:.0} / {:.0}", g.losses_with, g.losses_without),
        ),
        cell(
            PaperFigure::Violations,
            format!(
                "{:.0} / {:.0} / {:.0} / {:.0}",
                g.classes[0], g.classes[1], g.classes[2], g.classes[3]
            ),
        ),
        cell(
            PaperFigure::Angle,
            format!("{} / {}", f(g.angle.0, 1), f(g.angle.1, 1)),
        ),
        cell(PaperFigure::Infeasible, e(&g.infeasible, 1)),
        cell(PaperFigure::Slack, e(&g.slack, 1)),
    ]
}

/// The markdown tables of a sweep (one per family).
pub fn summary_markdown(name: &str, cases: &[CaseLabel], rows: &[Row]) -> String {
    let mut o = format!("# Sweep `{name}`\n\n");
    o.push_str("n = runs (seeds) in the row. Success = every drone arrived with no drone–drone or drone–obstacle loss, in % of runs with its Wilson 95 % interval in brackets. Every `a ± b` is a mean over the runs with the half-width of its 95 % Student t interval (no ± with one run). Arrived = share of drones arrived. Crashed = drones per run whose body touched an obstacle or another drone (they stop there and never arrive; `run.on_contact`). Collisions = drone–drone separation losses per run. Min sep = smallest centre distance (min over runs / mean ± interval). Path/straight and path/planned = flown length over the straight start–goal line and over the planned path at the first command, through every bend it reported (arrived drones). Compute = median compute per drone per tick (µs, at least two significant digits). Viol = condition-violation pair-ticks per run; losses w/ / w/o = separation losses with / without a violation of the pair in the 2 s before (totals); cross / shared / near / apart = the losses by class of the pair's first legs at the window's start (totals; docs/results.md; apart includes the rare no-legs); angle = mean / p95 angle between the paper's assumed and the flown velocity of neighbours (°). Infeasible / slack = commands per run whose avoidance problem was infeasible (fallback) / needed slack (VR-ORCA). n/a = the policy does not produce the figure: a built-in policy that has no such quantity (slack outside VR-ORCA, infeasible for straight), or a user agent whose commands never reported it (no bend count: no legs for viol, losses w/ / w/o, classes and angle; no infeasible or slack command; docs/results.md, n/a).\n\n");
    let mut families: Vec<&str> = Vec::new();
    for c in cases {
        if !families.contains(&c.family.as_str()) {
            families.push(&c.family);
        }
    }
    for fam in families {
        let fam_cases: Vec<&CaseLabel> = cases.iter().filter(|c| c.family == fam).collect();
        let param = fam_cases.first().map_or("", |c| c.param.as_str());
        o.push_str(&format!("## {fam}\n\n"));
        o.push_str(&format!(
            "| {} | policy | n | success | arrived (%) | crashed | collisions | obst. | min sep (m) | makespan (s) | path/straight | path/planned | compute (µs) | viol | losses w/ / w/o | cross / shared / near / apart | angle (°) | infeasible | slack |\n",
            if param.is_empty() { "value" } else { param }
        ));
        o.push_str(
            "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n",
        );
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
            let arrived_pct = g.arrived.map(|a| Estimate {
                mean: 100.0 * a.mean,
                half: a.half.map(|h| 100.0 * h),
                n: a.n,
            });
            o.push_str(&format!(
                "| {} | {} | {} | {} | {} | {} | {} | {} | {} / {} | {} | {} | {} | {} |{}|\n",
                if value.is_empty() { "–" } else { &value },
                policy,
                g.runs,
                rate(g.success, g.success_ci),
                e(&arrived_pct, 0),
                e(&g.crashed, 2),
                e(&g.collisions, 2),
                e(&g.obstacle, 2),
                f(g.min_sep_min, 2),
                e(&g.min_sep, 2),
                e(&g.makespan, 1),
                e(&g.path_ratio, 3),
                e(&g.planned_ratio, 3),
                e_sig(&g.compute_us),
                paper_cells(&policy, &g).join("|"),
            ));
        }
        o.push('\n');
    }
    o
}
