//! Flying the cases: in-process in parallel over the cores, or one multi-process run at a
//! time; each finished case appends its row to results.csv and its losses to losses.csv.
use std::collections::BTreeSet;
use std::io::{IsTerminal, Write};
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};
use std::time::Instant;

use rayon::prelude::*;
use swarm_agent::PolicyRegistry;
use swarm_runtime::metrics::{Metrics, MetricsAccumulator};

use super::csv::{csv_field, metric_columns, read_results, row_for, ID_COLUMNS};
use super::grid::{plan, Case};
use super::plots::write_summary;
use super::{io, SweepArgs, SweepError};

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
    super::validate::validate(&args.file, &cases)?;
    super::validate::check_agents(&cases, args.processes)?;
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
            "case,tick,a,b,distance_m,violated_at_loss,last_violation_tick,conditions_held,min_legs_distance_m,class,onset_tick,episode_ticks,episode_min_distance_m,clearance_violation"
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
                        "{},{},{},{},{},{},{},{},{},{},{},{},{},{}",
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
                            .map_or(String::new(), |d| d.to_string()),
                        l.class.name(),
                        l.onset_tick.map_or(String::new(), |t| t.to_string()),
                        l.episode_ticks,
                        l.episode_min_distance_m,
                        l.clearance_violation,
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
