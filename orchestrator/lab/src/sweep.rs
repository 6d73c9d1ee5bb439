//! `swarm sweep SWEEP.toml`: a grid of runs (family × parameter value × policy × drones ×
//! seed), in-process in parallel over the cores by default, or one multi-process run at a
//! time with `--processes`. Writes into the output folder:
//!
//! * `results.csv`: one row per run, every scalar metric (resumable: a rerun skips the cases
//!   whose key is already in it);
//! * `losses.csv`: every separation loss with its monitor state;
//! * `summary.md`: one table per family, a row per (value, policy);
//! * `<family>-<metric>.svg`: success rate, collisions, minimum separation, makespan, path
//!   length over the straight line and over the planned one-bend length, compute per drone,
//!   against the parameter, one line per policy.
//!
//! The sweep file:
//!
//! ```toml
//! name = "forest"
//! policies = ["straight", "orca-alpha"]
//! seeds = 10                      # or a list: [1, 2, 3]
//! agents = [16]                   # optional; default: the scenario's count
//! max_ticks = 600                 # optional override
//! [[families]]
//! name = "forest"
//! scenario = "scenarios/default.toml"
//! param = "forest.density"        # optional dotted key of the scenario file
//! values = [1.0, 2.5, 4.0]
//! ```
use std::collections::{BTreeMap, BTreeSet};
use std::io::{IsTerminal, Write};
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};
use std::time::Instant;

use rayon::prelude::*;
use serde::Deserialize;
use swarm_agent::PolicyRegistry;
use swarm_world::scenario::{self, Overrides, Scenario};

use swarm_runtime::metrics::{Metrics, MetricsAccumulator, Percentiles};
use swarm_runtime::monitor_metrics::IntentionStats;

/// Arguments of `swarm sweep`.
#[derive(Debug, clap::Args, Clone)]
pub struct SweepArgs {
    /// The sweep file.
    pub file: PathBuf,
    /// Output folder (default: `sweeps/out/<name>`).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Run each case multi-process (world + one process per drone), one case at a time.
    #[arg(long)]
    pub processes: bool,
    /// Parallel in-process cases (default: the number of cores).
    #[arg(long)]
    pub jobs: Option<usize>,
    /// Print nothing but errors.
    #[arg(long)]
    pub quiet: bool,
}

/// `seeds = 10` (1 … 10) or an explicit list.
#[derive(Debug, Clone, Deserialize)]
#[serde(untagged)]
enum Seeds {
    Count(u64),
    List(Vec<u64>),
}

/// One family of the sweep file.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FamilySpec {
    /// Name (a column of results.csv).
    pub name: String,
    /// Scenario file, relative to the sweep file's folder or the working directory.
    pub scenario: PathBuf,
    /// Dotted key of the scenario file to set (e.g. `forest.density`).
    pub param: Option<String>,
    /// Values of `param`.
    #[serde(default)]
    pub values: Vec<toml::Value>,
    /// Drone counts for this family (replaces the sweep's `agents`; `[]` = the scenario's).
    pub agents: Option<Vec<usize>>,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct SweepFile {
    name: String,
    policies: Vec<String>,
    seeds: Seeds,
    agents: Option<Vec<usize>>,
    max_ticks: Option<u64>,
    families: Vec<FamilySpec>,
}

/// One run of the grid.
#[derive(Debug, Clone)]
pub struct Case {
    /// `family|value|policy|agents|seed`: the resume key.
    pub key: String,
    /// Family name.
    pub family: String,
    /// Parameter key ("" without).
    pub param: String,
    /// Parameter value as text ("" without).
    pub value: String,
    /// Policy.
    pub policy: String,
    /// Drones (None: the scenario's).
    pub agents: Option<usize>,
    /// Seed.
    pub seed: u64,
    pub(crate) scenario_text: String,
    pub(crate) origin: String,
}

/// A sweep failure.
#[derive(Debug, thiserror::Error)]
pub enum SweepError {
    /// The sweep file is bad.
    #[error("{path}: {message}")]
    File {
        /// File.
        path: String,
        /// What.
        message: String,
    },
    /// A scenario of the sweep does not load.
    #[error("case {case}: {source}")]
    Scenario {
        /// Case key.
        case: String,
        /// Cause.
        #[source]
        source: scenario::ScenarioError,
    },
    /// I/O.
    #[error("{path}: {source}")]
    Io {
        /// Path.
        path: String,
        /// Cause.
        #[source]
        source: std::io::Error,
    },
    /// A run failed.
    #[error("case {case}: {message}")]
    Run {
        /// Case key.
        case: String,
        /// What.
        message: String,
    },
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> SweepError + '_ {
    move |source| SweepError::Io {
        path: path.display().to_string(),
        source,
    }
}

fn value_text(v: &toml::Value) -> String {
    match v {
        toml::Value::String(s) => s.clone(),
        other => other.to_string(),
    }
}

/// A sweep `param` (or `max_ticks`) that cannot be set in the scenario document.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum DottedKeyError {
    /// `a.b` where `a` holds a value, not a table.
    #[error("`{key}`: `{part}` is not inside a table")]
    NotInATable {
        /// The whole key.
        key: String,
        /// The part whose parent is not a table.
        part: String,
    },
}

fn set_dotted(doc: &mut toml::Value, key: &str, value: toml::Value) -> Result<(), DottedKeyError> {
    let mut at = doc;
    let parts: Vec<&str> = key.split('.').collect();
    for (n, part) in parts.iter().enumerate() {
        let table = at
            .as_table_mut()
            .ok_or_else(|| DottedKeyError::NotInATable {
                key: key.to_string(),
                part: (*part).to_string(),
            })?;
        if n + 1 == parts.len() {
            table.insert((*part).to_string(), value);
            return Ok(());
        }
        at = table
            .entry((*part).to_string())
            .or_insert_with(|| toml::Value::Table(Default::default()));
    }
    Ok(())
}

/// Reads a sweep file and expands its grid, in a fixed order; its policies must be in
/// `registry`.
pub fn plan(file: &Path, registry: &PolicyRegistry) -> Result<(String, Vec<Case>), SweepError> {
    let path = file.display().to_string();
    let bad = |message: String| SweepError::File {
        path: path.clone(),
        message,
    };
    let text = std::fs::read_to_string(file).map_err(io(file))?;
    let sweep: SweepFile = toml::from_str(&text).map_err(|e| bad(e.to_string()))?;
    if sweep.policies.is_empty() || sweep.families.is_empty() {
        return Err(bad(
            "needs at least one policy and one [[families]] entry".into()
        ));
    }
    for p in &sweep.policies {
        registry.resolve(p).map_err(|e| bad(e.to_string()))?;
    }
    let seeds: Vec<u64> = match &sweep.seeds {
        Seeds::Count(n) => (1..=*n).collect(),
        Seeds::List(l) => l.clone(),
    };
    let agents: Vec<Option<usize>> = match &sweep.agents {
        Some(list) if !list.is_empty() => list.iter().map(|n| Some(*n)).collect(),
        _ => vec![None],
    };
    let base = file.parent().unwrap_or(Path::new("."));
    let mut cases = Vec::new();
    for fam in &sweep.families {
        let scen_path = if fam.scenario.is_absolute() || fam.scenario.exists() {
            fam.scenario.clone()
        } else {
            base.join(&fam.scenario)
        };
        let scen_text = std::fs::read_to_string(&scen_path).map_err(io(&scen_path))?;
        let mut doc: toml::Value =
            toml::from_str(&scen_text).map_err(|e| bad(format!("{}: {e}", scen_path.display())))?;
        if let Some(t) = sweep.max_ticks {
            set_dotted(&mut doc, "max_ticks", toml::Value::Integer(t as i64))
                .map_err(|e| bad(e.to_string()))?;
        }
        let values: Vec<Option<toml::Value>> = match (&fam.param, fam.values.is_empty()) {
            (Some(_), false) => fam.values.iter().cloned().map(Some).collect(),
            (Some(p), true) => {
                return Err(bad(format!("family {}: `{p}` has no values", fam.name)))
            }
            (None, _) => vec![None],
        };
        for v in &values {
            let mut d = doc.clone();
            if let (Some(p), Some(v)) = (&fam.param, v) {
                set_dotted(&mut d, p, v.clone()).map_err(|e| bad(e.to_string()))?;
            }
            let text = toml::to_string(&d).map_err(|e| bad(e.to_string()))?;
            let fam_agents: Vec<Option<usize>> = match &fam.agents {
                Some(list) if list.is_empty() => vec![None],
                Some(list) => list.iter().map(|n| Some(*n)).collect(),
                None => agents.clone(),
            };
            for policy in &sweep.policies {
                for a in &fam_agents {
                    for &seed in &seeds {
                        let value = v.as_ref().map(value_text).unwrap_or_default();
                        let a_text = a.map_or("-".to_string(), |n| n.to_string());
                        cases.push(Case {
                            key: format!("{}|{}|{}|{}|{}", fam.name, value, policy, a_text, seed),
                            family: fam.name.clone(),
                            param: fam.param.clone().unwrap_or_default(),
                            value,
                            policy: policy.clone(),
                            agents: *a,
                            seed,
                            scenario_text: text.clone(),
                            origin: scen_path.display().to_string(),
                        });
                    }
                }
            }
        }
    }
    Ok((sweep.name, cases))
}

impl Case {
    /// The case's resolved scenario.
    pub fn scenario(&self) -> Result<Scenario, SweepError> {
        scenario::load_str(
            &self.scenario_text,
            &self.origin,
            &Overrides {
                agents: self.agents,
                seed: Some(self.seed),
                policy: Some(self.policy.clone()),
                max_ticks: None,
            },
        )
        .map_err(|source| SweepError::Scenario {
            case: self.key.clone(),
            source,
        })
    }
}

/// Flies one case in this process and returns its metrics and wall time.
pub fn fly_case(case: &Case, registry: &PolicyRegistry) -> Result<(Metrics, f64), SweepError> {
    let s = Arc::new(case.scenario()?);
    let mut acc = MetricsAccumulator::new(&s);
    let started = Instant::now();
    swarm_runtime::inprocess::fly(s, registry, false, |r| {
        acc.absorb(r);
        Ok::<(), ()>(())
    })
    .map_err(|e| SweepError::Run {
        case: case.key.clone(),
        message: e.to_string(),
    })?
    .map_err(|_| SweepError::Run {
        case: case.key.clone(),
        message: "sink failed".into(),
    })?;
    Ok((acc.finish(), started.elapsed().as_secs_f64()))
}

fn run_processes(
    case: &Case,
    out: &Path,
    registry: &Arc<PolicyRegistry>,
) -> Result<(Metrics, f64), SweepError> {
    let s = case.scenario()?;
    let dir = out
        .join("runs")
        .join(case.key.replace(['|', '/', ' '], "_"));
    let opts = swarm_runtime::run::RunOptions {
        out: Some(dir),
        in_process: false,
        sink: swarm_runtime::sink::SinkOptions {
            record: false,
            progress: false,
        },
        record_frames: false,
        registry: registry.clone(),
    };
    let sup = swarm_runtime::run::Supervision {
        agents: case.agent_plan()?,
        ..Default::default()
    };
    let o = swarm_runtime::run::run_with(s, &opts, &sup).map_err(|e| SweepError::Run {
        case: case.key.clone(),
        message: e.to_string(),
    })?;
    Ok((o.metrics, o.wall_s))
}

// ---------------------------------------------------------------- CSV

const ID_COLUMNS: [&str; 9] = [
    "case", "family", "param", "value", "policy", "agents", "seed", "mode", "wall_s",
];

/// Every scalar of `v` as a dotted column (arrays and empty objects left out; null → empty).
fn flatten(prefix: &str, v: &serde_json::Value, out: &mut BTreeMap<String, String>) {
    let mut leaves = Vec::new();
    crate::flatten::leaves(prefix, v, &mut leaves);
    for (k, leaf) in leaves {
        let text = match leaf {
            serde_json::Value::Object(_) | serde_json::Value::Array(_) => continue,
            serde_json::Value::Null => String::new(),
            serde_json::Value::String(s) => s.clone(),
            other => other.to_string(),
        };
        out.insert(k, text);
    }
}

/// The metric columns of results.csv: every scalar of `metrics.json` (arrays and per-drone
/// maps left out; latency of the compute, world step and tick stages).
pub fn metric_columns() -> Vec<String> {
    let mut m = Metrics::default();
    for s in ["compute", "world_step", "tick"] {
        m.latency_us.insert(s.into(), Percentiles::default());
    }
    m.monitor.intention = Some(IntentionStats::default());
    let mut flat = BTreeMap::new();
    flatten("", &serde_json::to_value(&m).unwrap_or_default(), &mut flat);
    flat.into_keys()
        .filter(|k| {
            !k.starts_with("rejected_by_drone") && !k.starts_with("deadline_misses_by_drone")
        })
        .collect()
}

fn csv_field(s: &str) -> String {
    if s.contains([',', '"', '\n']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

fn parse_csv_line(line: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut cur = String::new();
    let mut quoted = false;
    let mut chars = line.chars().peekable();
    while let Some(c) = chars.next() {
        match (c, quoted) {
            ('"', true) if chars.peek() == Some(&'"') => {
                cur.push('"');
                chars.next();
            }
            ('"', _) => quoted = !quoted,
            (',', false) => out.push(std::mem::take(&mut cur)),
            (c, _) => cur.push(c),
        }
    }
    out.push(cur);
    out
}

/// One parsed row of results.csv.
pub type Row = BTreeMap<String, String>;

/// Reads results.csv (empty when absent).
pub fn read_results(path: &Path) -> Result<(Vec<String>, Vec<Row>), SweepError> {
    let text = match std::fs::read_to_string(path) {
        Ok(t) => t,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok((Vec::new(), Vec::new())),
        Err(e) => return Err(io(path)(e)),
    };
    let mut lines = text.lines();
    let header = lines.next().map(parse_csv_line).unwrap_or_default();
    let rows = lines
        .filter(|l| !l.trim().is_empty())
        .map(|l| header.iter().cloned().zip(parse_csv_line(l)).collect())
        .collect();
    Ok((header, rows))
}

fn row_for(case: &Case, mode: &str, wall_s: f64, m: &Metrics, columns: &[String]) -> Vec<String> {
    let mut flat = BTreeMap::new();
    flatten("", &serde_json::to_value(m).unwrap_or_default(), &mut flat);
    let mut row = vec![
        case.key.clone(),
        case.family.clone(),
        case.param.clone(),
        case.value.clone(),
        case.policy.clone(),
        m.drones.to_string(),
        case.seed.to_string(),
        mode.to_string(),
        format!("{wall_s:.3}"),
    ];
    row.extend(
        columns
            .iter()
            .map(|c| flat.get(c).cloned().unwrap_or_default()),
    );
    row
}

// ---------------------------------------------------------------- the command

/// What a sweep did.
#[derive(Debug, Clone)]
pub struct SweepOutcome {
    /// Output folder.
    pub out: PathBuf,
    /// Cases in the grid.
    pub cases: usize,
    /// Cases run now (the rest were in results.csv already).
    pub ran: usize,
    /// Cases that failed (listed on stderr; not in results.csv, so a rerun retries them).
    pub failed: usize,
}

/// Runs a sweep with the policies of `registry`.
pub fn sweep(args: &SweepArgs, registry: &Arc<PolicyRegistry>) -> Result<SweepOutcome, SweepError> {
    let (name, cases) = plan(&args.file, registry)?;
    crate::sweep_validate::validate(&args.file, &cases)?;
    crate::sweep_validate::check_agents(&cases, args.processes)?;
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from("sweeps/out").join(&name));
    std::fs::create_dir_all(&out).map_err(io(&out))?;
    let results = out.join("results.csv");
    let losses = out.join("losses.csv");
    let columns = metric_columns();
    let header: Vec<String> = ID_COLUMNS
        .iter()
        .map(|s| s.to_string())
        .chain(columns.iter().cloned())
        .collect();
    let (old_header, old_rows) = read_results(&results)?;
    if !old_header.is_empty() && old_header != header {
        return Err(SweepError::File {
            path: results.display().to_string(),
            message: "was written by another version (its columns differ): move it away or choose another --out".into(),
        });
    }
    let done: BTreeSet<String> = old_rows
        .iter()
        .filter_map(|r| r.get("case").cloned())
        .collect();
    let todo: Vec<&Case> = cases.iter().filter(|c| !done.contains(&c.key)).collect();
    let mut file = std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(&results)
        .map_err(io(&results))?;
    if old_header.is_empty() {
        let h: Vec<String> = header.iter().map(|s| csv_field(s)).collect();
        writeln!(file, "{}", h.join(",")).map_err(io(&results))?;
    }
    let losses_new = !losses.exists();
    let mut lfile = std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(&losses)
        .map_err(io(&losses))?;
    if losses_new {
        writeln!(
            lfile,
            "case,tick,a,b,distance_m,violated_at_loss,last_violation_tick,conditions_held,min_legs_distance_m"
        )
        .map_err(io(&losses))?;
    }
    let bar = indicatif::ProgressBar::new(todo.len() as u64);
    if args.quiet || !std::io::stderr().is_terminal() {
        bar.set_draw_target(indicatif::ProgressDrawTarget::hidden());
    }
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "{bar:40} {pos}/{len} cases  {elapsed} (eta {eta})  {msg}",
        )
        .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    let sinks = Mutex::new((file, lfile));
    let failed = Mutex::new(0usize);
    let mode = if args.processes {
        "multi-process"
    } else {
        "in-process"
    };
    let finish_case = |case: &Case, r: Result<(Metrics, f64), SweepError>| {
        match r {
            Ok((m, wall)) => {
                let row = row_for(case, mode, wall, &m, &columns);
                let line: Vec<String> = row.iter().map(|s| csv_field(s)).collect();
                let mut g = sinks.lock().unwrap_or_else(|p| p.into_inner());
                for l in &m.monitor.loss_records {
                    let _ = writeln!(
                        g.1,
                        "{},{},{},{},{},{},{},{},{}",
                        csv_field(&case.key),
                        l.tick,
                        l.a,
                        l.b,
                        l.distance_m,
                        l.violated_at_loss,
                        l.last_violation_tick
                            .map_or(String::new(), |t| t.to_string()),
                        l.conditions_held,
                        l.min_legs_distance_m
                            .map_or(String::new(), |d| d.to_string())
                    );
                }
                let _ = g.1.flush();
                // Written last: a case is done only once its row is in results.csv.
                let _ = writeln!(g.0, "{}", line.join(","));
                let _ = g.0.flush();
            }
            Err(e) => {
                bar.suspend(|| eprintln!("swarm sweep: {e}"));
                *failed.lock().unwrap_or_else(|p| p.into_inner()) += 1;
            }
        }
        bar.inc(1);
    };
    if args.processes {
        for case in &todo {
            bar.set_message(case.key.clone());
            finish_case(case, run_processes(case, &out, registry));
        }
    } else {
        let jobs = args.jobs.unwrap_or_else(rayon::current_num_threads).max(1);
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(jobs)
            .build()
            .map_err(|e| SweepError::Run {
                case: "-".into(),
                message: e.to_string(),
            })?;
        pool.install(|| {
            todo.par_iter()
                .for_each(|case| finish_case(case, fly_case(case, registry)));
        });
    }
    bar.finish_and_clear();
    let (_, rows) = read_results(&results)?;
    write_summary(&out, &name, &cases, &rows)?;
    Ok(SweepOutcome {
        out,
        cases: cases.len(),
        ran: todo.len(),
        failed: failed.into_inner().unwrap_or_else(|p| p.into_inner()),
    })
}

// ---------------------------------------------------------------- summary and plots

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
    }
}

fn f(v: Option<f64>, d: usize) -> String {
    v.map_or("–".into(), |x| format!("{x:.d$}"))
}

/// The markdown tables of a sweep (one per family).
pub fn summary_markdown(name: &str, cases: &[Case], rows: &[Row]) -> String {
    let mut o = format!("# Sweep `{name}`\n\n");
    o.push_str("Success = every drone arrived with no drone–drone or drone–obstacle loss. Collisions = drone–drone separation losses per run (mean ± sd). Min sep = smallest centre distance (min over runs / mean). Path/straight and path/planned = flown length over the straight start–goal line and over the planned one-bend length at the first command (arrived drones). Compute = median compute per drone per tick (µs, mean over runs). Viol = condition-violation pair-ticks per run; losses w/ / w/o = separation losses with / without a violation of the pair in the 2 s before; angle = mean / p95 angle between the paper's assumed and the flown velocity of neighbours (°).\n\n");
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
            "| {} | policy | runs | success | arrived | collisions | obst. | min sep (m) | makespan (s) | path/straight | path/planned | compute (µs) | viol | losses w/ / w/o | angle (°) | infeasible |\n",
            if param.is_empty() { "value" } else { param }
        ));
        o.push_str("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n");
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
                "| {} | {} | {} | {:.0}% | {:.0}% | {:.2} ± {:.2} | {:.2} | {} / {} | {} | {} | {} | {} | {:.1} | {:.0} / {:.0} | {} / {} | {:.1} |\n",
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
                f(g.angle.0, 1),
                f(g.angle.1, 1),
                g.infeasible,
            ));
        }
        o.push('\n');
    }
    o
}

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

fn write_summary(out: &Path, name: &str, cases: &[Case], rows: &[Row]) -> Result<(), SweepError> {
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn csv_round_trip_and_dotted_keys() {
        let line = ["a", "b,c", "d\"e", ""].map(csv_field).join(",");
        assert_eq!(parse_csv_line(&line), vec!["a", "b,c", "d\"e", ""]);
        let mut doc: toml::Value = toml::from_str("[forest]\ndensity = 1.0\n").expect("toml");
        set_dotted(&mut doc, "forest.density", toml::Value::Float(3.0)).expect("set");
        set_dotted(&mut doc, "wall.x_m", toml::Value::Float(5.0)).expect("set");
        assert_eq!(doc["forest"]["density"].as_float(), Some(3.0));
        assert_eq!(doc["wall"]["x_m"].as_float(), Some(5.0));
        let e = set_dotted(&mut doc, "forest.density.x", toml::Value::Float(1.0)).unwrap_err();
        assert_eq!(
            e,
            DottedKeyError::NotInATable {
                key: "forest.density.x".into(),
                part: "x".into()
            }
        );
        assert_eq!(
            e.to_string(),
            "`forest.density.x`: `x` is not inside a table"
        );
        let cols = metric_columns();
        for c in [
            "arrived",
            "condition_violations",
            "intention.angle_p95_deg",
            "latency_us.compute.p50",
        ] {
            assert!(cols.iter().any(|k| k == c), "{c} missing from {cols:?}");
        }
    }

    #[test]
    fn tiny_sweep_writes_rows_and_resumes() {
        let dir = tempfile::tempdir().expect("tempdir");
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
        let sweep_file = dir.path().join("tiny.toml");
        let scenario = root.join("scenarios/counterexample.toml");
        std::fs::write(
            &sweep_file,
            format!(
                "name = \"tiny\"\npolicies = [\"straight\", \"orca-alpha\"]\nseeds = [1, 2]\nmax_ticks = 30\n\
                 [[families]]\nname = \"ce\"\nscenario = {:?}\nparam = \"counterexample.jitter_m\"\nvalues = [0.1]\n",
                scenario.display().to_string()
            ),
        )
        .expect("write");
        let out = dir.path().join("out");
        let args = SweepArgs {
            file: sweep_file,
            out: Some(out.clone()),
            processes: false,
            jobs: Some(2),
            quiet: true,
        };
        let registry = Arc::new(PolicyRegistry::builtin());
        let first = sweep(&args, &registry).expect("sweep");
        assert_eq!((first.cases, first.ran, first.failed), (4, 4, 0));
        let (header, rows) = read_results(&out.join("results.csv")).expect("read");
        assert_eq!(rows.len(), 4);
        assert!(header
            .iter()
            .any(|h| h == "separation_losses_with_violation"));
        let keys: BTreeSet<&str> = rows.iter().map(|r| r["case"].as_str()).collect();
        assert!(keys.contains("ce|0.1|orca-alpha|-|2"), "{keys:?}");
        for r in &rows {
            assert_eq!(r["ticks"], "30");
            assert_eq!(r["drones"], "2");
        }
        assert!(out.join("summary.md").exists());
        assert!(out.join("ce-success.svg").exists());
        // A rerun skips every finished case and leaves the rows alone.
        let again = sweep(&args, &registry).expect("rerun");
        assert_eq!((again.cases, again.ran), (4, 0));
        let (_, rows2) = read_results(&out.join("results.csv")).expect("read");
        assert_eq!(rows2, rows);
        // A lost row is run again.
        let text = std::fs::read_to_string(out.join("results.csv")).expect("csv");
        let kept: Vec<&str> = text.lines().take(3).collect();
        std::fs::write(out.join("results.csv"), kept.join("\n") + "\n").expect("trim");
        let third = sweep(&args, &registry).expect("third");
        assert_eq!(third.ran, 2);
        let (_, rows3) = read_results(&out.join("results.csv")).expect("read");
        assert_eq!(rows3.len(), 4);
    }
}
