//! The planner corpus: cold one-bend plans on maps from the shipped scenario generators
//! (forests at three densities, the grid forest, walls with a window, box cities, the k-bend
//! walls, the funnel, the counterexample, open space, a lagged forest), the benchmarks'
//! forests and mixed forests of cylinders, spheres and boxes, each flown from every drone's
//! start and from seeded free points. `tests/data/planner_corpus.json` holds what the
//! sampling planner (before the analytic candidates and the index) returned for each case;
//! every plan of today's planner must be at most 1e-9 relative longer (or shorter), find a
//! path wherever that one did, and keep the required clearance (tight where it was tight).
//!
//! Recording (only to re-baseline on purpose, with the planner the file should describe):
//! `PLANNER_CORPUS_RECORD=1 cargo test --release -p swarm-agent --test agent planner_corpus -- --ignored`
use crate::common;

use std::path::PathBuf;
use std::sync::Arc;

use nalgebra::Vector3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde_json::{json, Value};
use swarm_agent::planner::{Plan, PlanStatus, Planner, PlannerConfig};
use swarm_world::geometry::ObstacleField;
use swarm_world::scenario::{self, drone_map, Arena, Dynamics, DynamicsModel, Obstacle, Overrides};

use common::planner_maps::{bench_forest, big_arena, mixed_forest};

/// Relative length tolerance against the recorded plan.
const LENGTH_TOL: f64 = 1e-9;
/// A clearance within this (relative to 1 + need) of the requirement is tight.
const TIGHT_TOL: f64 = 1e-7;

/// One map of the corpus and the flights planned on it.
struct Map {
    label: String,
    field: Arc<ObstacleField>,
    config: PlannerConfig,
    /// (start, start velocity, goal).
    flights: Vec<(Vector3<f64>, Vector3<f64>, Vector3<f64>)>,
}

/// One flight's identity: its map, index and endpoints.
struct Case<'m> {
    id: String,
    map: &'m Map,
    drone: u32,
    start: Vector3<f64>,
    v0: Vector3<f64>,
    goal: Vector3<f64>,
}

fn repo_file(rel: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("..")
        .join(rel)
}

fn data_file() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/data/planner_corpus.json")
}

/// Free points: uniform in the arena less 1 m, at least `clear` from every obstacle.
fn free_points(
    field: &ObstacleField,
    arena: &Arena,
    clear: f64,
    seed: u64,
    n: usize,
) -> Vec<Vector3<f64>> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut out = Vec::new();
    for _ in 0..20_000 {
        if out.len() == n {
            break;
        }
        let p =
            Vector3::from_fn(|i, _| rng.random_range(arena.min_m[i] + 1.0..arena.max_m[i] - 1.0));
        if field.nearest(&p).is_none_or(|(_, d)| d >= clear) {
            out.push(p);
        }
    }
    out
}

/// A shipped scenario with `edit` applied to its text, at `seed`: every drone's start to the
/// goal, and `extra` seeded free points to the goal.
fn scenario_map(
    label: &str,
    file: &str,
    seed: u64,
    edit: &dyn Fn(String) -> String,
    extra: usize,
) -> Map {
    let path = repo_file(file);
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{file}: {e}"));
    let text = edit(text);
    let overrides = Overrides {
        seed: Some(seed),
        ..Overrides::default()
    };
    let s = scenario::load_str(&text, file, &overrides).unwrap_or_else(|e| panic!("{file}: {e}"));
    let field = Arc::new(ObstacleField::new(&s.obstacles));
    let mut config = PlannerConfig::from_map(&drone_map(&s, "corpus", 0));
    config.max_bends = 1;
    let goal = Vector3::from(s.goal.centre_m);
    let lagged = !matches!(s.dynamics, DynamicsModel::Ideal);
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x5eed);
    let mut v0 = || {
        if lagged {
            Vector3::new(
                rng.random_range(0.0..2.0),
                rng.random_range(-1.0..1.0),
                rng.random_range(-0.5..0.5),
            )
        } else {
            Vector3::zeros()
        }
    };
    let mut flights: Vec<_> = s
        .starts_m
        .iter()
        .map(|p| (Vector3::from(*p), v0(), goal))
        .collect();
    let clear = s.r_min_m + s.policy.tracking_margin_m + 0.3;
    for p in free_points(&field, &s.arena, clear, seed.wrapping_mul(977) + 13, extra) {
        flights.push((p, v0(), goal));
    }
    Map {
        label: format!("{label}/s{seed}"),
        field,
        config,
        flights,
    }
}

/// A synthetic map: `n_pairs` seeded free start–goal pairs (and, for the benchmark forests,
/// the benchmark's own flight first).
fn synthetic_map(
    label: String,
    obstacles: Vec<Obstacle>,
    config: PlannerConfig,
    first: Option<(Vector3<f64>, Vector3<f64>)>,
    seed: u64,
    n_pairs: usize,
) -> Map {
    let field = Arc::new(ObstacleField::new(&obstacles));
    let clear = config.r_min_m + config.tracking_margin_m + 0.3;
    let pts = free_points(&field, &config.arena, clear, seed, 2 * n_pairs);
    let mut flights: Vec<_> = first
        .into_iter()
        .map(|(d, g)| (d, Vector3::zeros(), g))
        .collect();
    for w in pts.chunks_exact(2) {
        flights.push((w[0], Vector3::zeros(), w[1]));
    }
    Map {
        label,
        field,
        config,
        flights,
    }
}

fn synthetic_config(arena: Arena, samples: u32, margin: f64) -> PlannerConfig {
    PlannerConfig {
        r_min_m: 0.5,
        tracking_margin_m: margin,
        samples,
        warm_samples: 4,
        max_sqp_iterations: 60,
        speed_mps: 2.0,
        dt_s: 0.1,
        dynamics: Dynamics::Ideal,
        seed: 0,
        drone: 0,
        arena,
        max_bends: 1,
    }
}

fn with_density(d: f64) -> impl Fn(String) -> String {
    move |t: String| t.replacen("density = 2.5 ", &format!("density = {d:.1} "), 1)
}

fn lagged(t: String) -> String {
    t.replacen(
        "model = \"ideal\"",
        "model = \"first_order_lag\"\ntime_constant_s = 0.3\naccel_limit_mps2 = 4.0",
        1,
    )
}

/// Every map of the corpus, in a fixed order.
fn maps() -> Vec<Map> {
    let same = |t: String| t;
    let mut maps = Vec::new();
    for density in [1.0, 2.5, 4.0] {
        for seed in 1..=5 {
            let label = format!("forest/d{density:.1}");
            maps.push(scenario_map(
                &label,
                "scenarios/default.toml",
                seed,
                &with_density(density),
                6,
            ));
        }
    }
    for seed in 1..=2 {
        maps.push(scenario_map("grid", "scenarios/grid.toml", seed, &same, 6));
    }
    for seed in 1..=5 {
        maps.push(scenario_map("wall", "scenarios/wall.toml", seed, &same, 6));
    }
    maps.push(scenario_map(
        "wall-gap",
        "scenarios/wall-gap.toml",
        3,
        &same,
        6,
    ));
    for seed in 1..=5 {
        maps.push(scenario_map("city", "scenarios/city.toml", seed, &same, 6));
    }
    for seed in 6..=7 {
        maps.push(scenario_map(
            "city-dense",
            "scenarios/city-dense.toml",
            seed,
            &same,
            6,
        ));
    }
    maps.push(scenario_map(
        "zigzag",
        "scenarios/zigzag.toml",
        11,
        &same,
        6,
    ));
    maps.push(scenario_map("funnel", "scenarios/funnel.toml", 5, &same, 4));
    maps.push(scenario_map(
        "counterexample",
        "scenarios/counterexample.toml",
        7,
        &same,
        4,
    ));
    maps.push(scenario_map("open", "scenarios/open.toml", 2, &same, 2));
    for seed in 1..=2 {
        maps.push(scenario_map(
            "forest-lag",
            "scenarios/default.toml",
            seed,
            &lagged,
            6,
        ));
    }
    let (d, g) = (Vector3::new(-20.0, -8.0, 5.0), Vector3::new(20.0, 8.0, 5.0));
    let bench_arena = Arena {
        min_m: [-60.0, -60.0, 0.0],
        max_m: [60.0, 60.0, 15.0],
    };
    for n in [10usize, 100, 1000] {
        maps.push(synthetic_map(
            format!("bench/n{n}"),
            bench_forest(n, [[d.x, d.y], [g.x, g.y]]),
            synthetic_config(bench_arena.clone(), 200, 0.1),
            Some((d, g)),
            n as u64,
            7,
        ));
    }
    for seed in 0..7u64 {
        maps.push(synthetic_map(
            format!("mixed/s{seed}"),
            mixed_forest(seed, 40),
            synthetic_config(big_arena(), 64, 0.25),
            None,
            1000 + seed,
            8,
        ));
    }
    maps
}

fn cases(maps: &[Map]) -> Vec<Case<'_>> {
    let mut out = Vec::new();
    for map in maps {
        for (i, &(start, v0, goal)) in map.flights.iter().enumerate() {
            out.push(Case {
                id: format!("{}/{i}", map.label),
                map,
                drone: i as u32,
                start,
                v0,
                goal,
            });
        }
    }
    out
}

/// The clearance every plan must keep: `r_min + margin`, or less where an endpoint has less
/// (the planner's own floor).
fn need(case: &Case<'_>) -> f64 {
    let cfg = &case.map.config;
    let end = |p: &Vector3<f64>| case.map.field.nearest(p).map_or(f64::INFINITY, |(_, d)| d);
    let floor = end(&case.start).min(end(&case.goal)) * (1.0 - 1e-9);
    (cfg.r_min_m + cfg.tracking_margin_m.max(0.0)).min(floor)
}

/// Smallest clearance of the plan's legs (None without obstacles near... or no path).
fn leg_clearance(case: &Case<'_>, plan: &Plan) -> Option<f64> {
    if plan.status == PlanStatus::NoPath {
        return None;
    }
    let mut pts = vec![case.start];
    pts.extend_from_slice(plan.bends());
    pts.push(case.goal);
    pts.windows(2)
        .filter_map(|w| case.map.field.segment_clearance(&w[0], &w[1]))
        .map(|sc| sc.distance_m)
        .reduce(f64::min)
}

fn plan(case: &Case<'_>) -> Plan {
    let config = PlannerConfig {
        drone: case.drone,
        ..case.map.config.clone()
    };
    let mut p = Planner::new(config, Arc::clone(&case.map.field));
    p.plan(0, &case.start, &case.v0, &case.goal)
}

fn status_name(s: PlanStatus) -> &'static str {
    match s {
        PlanStatus::Straight => "straight",
        PlanStatus::Bend => "bend",
        PlanStatus::NoPath => "no_path",
    }
}

fn v3(v: &Vector3<f64>) -> Value {
    json!([v.x, v.y, v.z])
}

fn read_v3(v: &Value) -> Vector3<f64> {
    let a = v.as_array().expect("a 3-vector");
    Vector3::from_fn(|i, _| a[i].as_f64().expect("a number"))
}

#[test]
#[ignore = "records the corpus: PLANNER_CORPUS_RECORD=1 and --ignored, on purpose only"]
fn record_planner_corpus() {
    if std::env::var_os("PLANNER_CORPUS_RECORD").is_none() {
        eprintln!(
            "set PLANNER_CORPUS_RECORD=1 to overwrite {}",
            data_file().display()
        );
        return;
    }
    let maps = maps();
    let mut rows = Vec::new();
    let started = std::time::Instant::now();
    for case in cases(&maps) {
        let t = std::time::Instant::now();
        let p = plan(&case);
        let us = t.elapsed().as_secs_f64() * 1e6;
        eprintln!(
            "{} {:?} L={:.6} {:.0} us obstacles {}",
            case.id,
            p.status,
            p.length_m,
            us,
            case.map.field.len()
        );
        rows.push(json!({
            "id": case.id,
            "obstacles": case.map.field.len(),
            "start": v3(&case.start),
            "v0": v3(&case.v0),
            "goal": v3(&case.goal),
            "status": status_name(p.status),
            "length_m": p.length_m,
            "bends": p.bends().iter().map(v3).collect::<Vec<_>>(),
            "leg_clearance_m": leg_clearance(&case, &p),
            "need_m": need(&case),
            "rounds": p.work.rounds,
        }));
    }
    eprintln!(
        "{} cases in {:.1} s",
        rows.len(),
        started.elapsed().as_secs_f64()
    );
    let doc = json!({
        "about": "Cold one-bend plans of the sampling planner (commit 5623026) on the corpus of \
                  agent/tests/planner_corpus.rs; the test compares today's planner with them.",
        "cases": rows,
    });
    // One case a line: diffs of a re-recording stay readable.
    let lines: Vec<String> = rows.iter().map(Value::to_string).collect();
    let text = format!(
        "{{\"about\": {},\n\"cases\": [\n{}\n]}}\n",
        doc["about"],
        lines.join(",\n")
    );
    std::fs::write(data_file(), text).expect("write the corpus");
}

#[test]
fn no_plan_is_longer_or_less_clear_than_the_recorded_one() {
    let text = std::fs::read_to_string(data_file()).unwrap_or_else(|e| {
        panic!(
            "{}: {e}; the recorded corpus is part of the repository",
            data_file().display()
        )
    });
    let doc: Value = serde_json::from_str(&text).expect("corpus json");
    let rows = doc["cases"].as_array().expect("cases");
    let maps = maps();
    let cases = cases(&maps);
    assert_eq!(
        rows.len(),
        cases.len(),
        "the corpus and its record differ in size"
    );
    let (mut shorter, mut equal, mut no_path_found) = (0, 0, 0);
    let mut best_gain = 0.0f64;
    let mut failures = Vec::new();
    for (row, case) in rows.iter().zip(&cases) {
        // The maps must be the recorded ones (a generator change would void the comparison).
        assert_eq!(row["id"].as_str(), Some(case.id.as_str()));
        assert_eq!(row["obstacles"].as_u64(), Some(case.map.field.len() as u64));
        assert_eq!(read_v3(&row["start"]), case.start, "{}", case.id);
        assert_eq!(read_v3(&row["goal"]), case.goal, "{}", case.id);
        let p = plan(case);
        let finite = p
            .bends()
            .iter()
            .chain([&p.bend_m])
            .all(|b| b.iter().all(|x| x.is_finite()))
            && p.length_m.is_finite();
        if !finite {
            failures.push(format!("{}: not finite {p:?}", case.id));
            continue;
        }
        let old_status = row["status"].as_str().expect("status");
        let need = need(case);
        let tol = TIGHT_TOL * (1.0 + need);
        if old_status == "no_path" {
            if p.status != PlanStatus::NoPath {
                no_path_found += 1;
            } else {
                continue;
            }
        } else {
            let old_len = row["length_m"].as_f64().expect("length");
            if p.status == PlanStatus::NoPath {
                failures.push(format!(
                    "{}: no path; recorded {old_status} {old_len}",
                    case.id
                ));
                continue;
            }
            if old_status == "straight" && p.status != PlanStatus::Straight {
                failures.push(format!("{}: {:?}, recorded straight", case.id, p.status));
                continue;
            }
            let rel = (p.length_m - old_len) / old_len.max(1e-12);
            if rel > LENGTH_TOL {
                failures.push(format!(
                    "{}: length {} > recorded {old_len} (relative {rel:e})",
                    case.id, p.length_m
                ));
                continue;
            }
            if rel < -LENGTH_TOL {
                shorter += 1;
                best_gain = best_gain.max(-rel);
            } else {
                equal += 1;
            }
            let old_clear = row["leg_clearance_m"].as_f64();
            let new_clear = leg_clearance(case, &p);
            if let (Some(o), Some(n)) = (old_clear, new_clear) {
                if o <= need + tol && n > need + tol && p.status == PlanStatus::Bend {
                    failures.push(format!(
                        "{}: clearance {n} not tight (recorded {o}, need {need})",
                        case.id
                    ));
                }
            }
        }
        if let Some(n) = leg_clearance(case, &p) {
            if n < need - tol {
                failures.push(format!("{}: leg clearance {n} < {need}", case.id));
            }
        }
        if p.predicted_clearance_m < need - tol {
            failures.push(format!(
                "{}: predicted clearance {} < {need}",
                case.id, p.predicted_clearance_m
            ));
        }
    }
    eprintln!(
        "planner corpus: {} cases; {equal} as long as recorded, {shorter} shorter (by up to \
         {best_gain:.3e} relative), {no_path_found} paths where none was recorded",
        cases.len()
    );
    assert!(
        failures.is_empty(),
        "{} failures:\n{}",
        failures.len(),
        failures.join("\n")
    );
}

/// Prints one case's recorded plan and today's (a diagnostic):
/// `CASE=forest/d4.0/s1/6 cargo test -p swarm-agent --test agent planner_corpus -- --ignored explain --nocapture`
#[test]
#[ignore = "a diagnostic: CASE=<id> and --ignored"]
fn explain_case() {
    let want = std::env::var("CASE").unwrap_or_default();
    let text = std::fs::read_to_string(data_file()).unwrap();
    let doc: Value = serde_json::from_str(&text).unwrap();
    let maps = maps();
    for (row, case) in doc["cases"].as_array().unwrap().iter().zip(cases(&maps)) {
        if case.id != want {
            continue;
        }
        let p = plan(&case);
        eprintln!("recorded {row}");
        eprintln!(
            "today {:?} L={} bends {:?} work {:?} clearance {:?} need {}",
            p.status,
            p.length_m,
            p.bends(),
            p.work,
            leg_clearance(&case, &p),
            need(&case)
        );
    }
}
