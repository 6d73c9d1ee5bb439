//! results.csv: the identifying columns, then every scalar of `metrics.json` as a dotted
//! column; a minimal CSV writer and reader (quoted fields, doubled quotes).
use std::collections::BTreeMap;
use std::path::Path;

use swarm_runtime::metrics::monitor::{IntentionStats, LossRecord};
use swarm_runtime::metrics::{Metrics, Percentiles};
use swarm_runtime::provenance::Provenance;

use super::grid::Case;
use super::{io, SweepError};

/// A column of losses.csv after `case`: its name and its text for one loss.
type LossColumn = (&'static str, fn(&LossRecord) -> String);

fn opt<T: ToString>(v: Option<T>) -> String {
    v.map_or(String::new(), |x| x.to_string())
}

/// losses.csv's columns after `case`, defined once for its header and its rows.
const LOSS_COLUMNS: &[LossColumn] = &[
    ("tick", |l| l.tick.to_string()),
    ("a", |l| l.a.to_string()),
    ("b", |l| l.b.to_string()),
    ("distance_m", |l| l.distance_m.to_string()),
    ("violated_at_loss", |l| l.violated_at_loss.to_string()),
    ("last_violation_tick", |l| opt(l.last_violation_tick)),
    ("conditions_held", |l| l.conditions_held.to_string()),
    ("min_legs_distance_m", |l| opt(l.min_legs_distance_m)),
    ("class", |l| l.class.name().to_string()),
    ("onset_tick", |l| opt(l.onset_tick)),
    ("episode_ticks", |l| l.episode_ticks.to_string()),
    ("episode_min_distance_m", |l| {
        l.episode_min_distance_m.to_string()
    }),
    ("clearance_violation", |l| l.clearance_violation.to_string()),
];

/// The header of losses.csv.
pub(super) fn losses_header() -> String {
    std::iter::once("case")
        .chain(LOSS_COLUMNS.iter().map(|c| c.0))
        .collect::<Vec<_>>()
        .join(",")
}

/// One line of losses.csv: case `case`'s loss `l`.
pub(super) fn loss_line(case: &str, l: &LossRecord) -> String {
    std::iter::once(csv_field(case))
        .chain(LOSS_COLUMNS.iter().map(|c| c.1(l)))
        .collect::<Vec<_>>()
        .join(",")
}

pub(super) const ID_COLUMNS: [&str; 9] = [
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

/// The columns a sweep row adds from `provenance` beyond its scalars, one cell each:
/// `provenance.agents` (the user agents' code as compact JSON), and of each user agent, in
/// that order and joined by `;`, `provenance.agents.exe_sha256`, `provenance.agents.sdk`
/// (`python 0.1.0`) and `provenance.agents.crate` (`name version commit`, `+dirty` when
/// dirty); `provenance.policy_params` as compact JSON. Empty for the built-in agents.
pub(super) fn provenance_cells(p: &Provenance) -> [(&'static str, String); 5] {
    let join = |f: &dyn Fn(&swarm_runtime::provenance::AgentCode) -> String| {
        p.agents.iter().map(f).collect::<Vec<_>>().join(";")
    };
    let agents = if p.agents.is_empty() {
        String::new()
    } else {
        serde_json::to_string(&p.agents).unwrap_or_default()
    };
    [
        ("provenance.agents", agents),
        (
            "provenance.agents.exe_sha256",
            join(&|a| a.exe_sha256.clone().unwrap_or_default()),
        ),
        (
            "provenance.agents.sdk",
            join(&|a| {
                a.sdk
                    .as_ref()
                    .map_or(String::new(), |s| format!("{} {}", s.name, s.version))
            }),
        ),
        (
            "provenance.agents.crate",
            join(&|a| {
                let c = a.sdk.as_ref().and_then(|s| s.krate.as_ref());
                c.map_or(String::new(), |c| {
                    let dirty = if c.dirty == Some(true) { "+dirty" } else { "" };
                    format!("{} {} {}{dirty}", c.name, c.version, c.commit)
                })
            }),
        ),
        (
            "provenance.policy_params",
            serde_json::to_string(&p.policy_params).unwrap_or_default(),
        ),
    ]
}

/// Every column of `m` as results.csv holds it: its scalars, dotted, and
/// [`provenance_cells`].
fn flat_metrics(m: &Metrics) -> BTreeMap<String, String> {
    let mut flat = BTreeMap::new();
    flatten("", &serde_json::to_value(m).unwrap_or_default(), &mut flat);
    if let Some(p) = &m.provenance {
        // The params' own keys differ from sweep to sweep: one JSON cell instead.
        flat.retain(|k, _| !k.starts_with("provenance.policy_params."));
        for (k, v) in provenance_cells(p) {
            flat.insert(k.to_string(), v);
        }
    }
    flat
}

/// The metric columns of results.csv: every scalar of `metrics.json` (arrays and per-drone
/// maps left out; latency of the compute, world step and tick stages) and the provenance of
/// the user's code ([`provenance_cells`]).
pub fn metric_columns() -> Vec<String> {
    let mut m = Metrics::default();
    for s in ["compute", "world_step", "tick"] {
        m.latency_us.insert(s.into(), Percentiles::default());
    }
    m.monitor.intention = Some(IntentionStats::default());
    m.provenance = Some(Provenance {
        code: swarm_runtime::provenance::code(),
        command: String::new(),
        scenario: String::new(),
        scenario_sha256: String::new(),
        policy: String::new(),
        policy_params: Default::default(),
        policy_params_sha256: String::new(),
        seed: 0,
        agents: Vec::new(),
        binary: Some(swarm_runtime::provenance::BinaryCode {
            krate: Some(Default::default()),
            ..Default::default()
        }),
    });
    flat_metrics(&m)
        .into_keys()
        .filter(|k| {
            !k.starts_with("rejected_by_drone") && !k.starts_with("deadline_misses_by_drone")
        })
        .collect()
}

pub(super) fn csv_field(s: &str) -> String {
    if s.contains([',', '"', '\n']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

pub(super) fn parse_csv_line(line: &str) -> Vec<String> {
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

pub(super) fn row_for(
    case: &Case,
    mode: &str,
    wall_s: f64,
    m: &Metrics,
    columns: &[String],
) -> Vec<String> {
    let flat = flat_metrics(m);
    let mut row = vec![
        case.key.clone(),
        case.family.clone(),
        case.param.clone(),
        case.value.clone(),
        case.policy_label.clone(),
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
