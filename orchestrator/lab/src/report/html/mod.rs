//! The report page: one HTML document with inline CSS and inline SVG.
use std::fmt::Write as _;

use serde_json::Value;
use swarm_world::protocol::report::{DRONE_ARRIVED, DRONE_CRASHED};
use swarm_world::protocol::status_name;

use super::plots;
use super::{RecData, RunData};
use swarm_world::scenario::Scenario;

mod header;
mod latency;
mod player;
mod sections;
use super::style;

/// Escapes text for HTML content and attribute values.
pub(super) fn esc(s: &str) -> String {
    let mut o = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => o.push_str("&amp;"),
            '<' => o.push_str("&lt;"),
            '>' => o.push_str("&gt;"),
            '"' => o.push_str("&quot;"),
            '\'' => o.push_str("&#39;"),
            _ => o.push(c),
        }
    }
    o
}

/// A number with about four significant digits.
pub(super) fn num(v: f64) -> String {
    if !v.is_finite() {
        return if v > 0.0 { "∞".into() } else { "—".into() };
    }
    let a = v.abs();
    if a == 0.0 {
        "0".into()
    } else if !(1e-3..1e6).contains(&a) {
        format!("{v:.3e}")
    } else {
        let decimals = (3 - a.log10().floor() as i32).clamp(0, 6) as usize;
        let s = format!("{v:.decimals$}");
        if s.contains('.') {
            s.trim_end_matches('0').trim_end_matches('.').to_string()
        } else {
            s
        }
    }
}

/// Microseconds, in µs or ms.
pub(super) fn us(v: f64) -> String {
    if v >= 1000.0 {
        format!("{} ms", num(v / 1000.0))
    } else {
        format!("{} µs", num(v))
    }
}

fn json_scalar(v: &Value) -> String {
    match v {
        Value::Null => "—".into(),
        Value::Bool(b) => b.to_string(),
        Value::Number(n) => match (n.as_u64(), n.as_i64(), n.as_f64()) {
            (Some(u), _, _) => u.to_string(),
            (_, Some(i), _) => i.to_string(),
            (_, _, Some(f)) => num(f),
            _ => n.to_string(),
        },
        Value::String(s) => s.clone(),
        other => other.to_string(),
    }
}

/// Flattens nested objects into `a.b.c` rows.
fn flatten(prefix: &str, v: &Value, out: &mut Vec<(String, String)>) {
    let mut leaves = Vec::new();
    crate::flatten::leaves(prefix, v, &mut leaves);
    out.extend(leaves.into_iter().map(|(k, leaf)| {
        let text = match leaf {
            Value::Object(_) => "—".into(),
            Value::Array(a) if a.iter().all(|x| !x.is_object() && !x.is_array()) => {
                a.iter().map(json_scalar).collect::<Vec<_>>().join(", ")
            }
            Value::Array(a) => format!("{} entries", a.len()),
            _ => json_scalar(leaf),
        };
        (k, text)
    }));
}

/// What a metric means, with its unit where it has one (`metrics::defs`).
fn describe(key: &str) -> String {
    match swarm_runtime::metrics::defs::find(key) {
        Some(d) if matches!(d.unit, "count" | "—") => d.doc.to_string(),
        Some(d) => format!("{}, {}", d.doc, d.unit),
        None => String::new(),
    }
}

fn metric<'a>(d: &'a RunData, key: &str) -> Option<&'a Value> {
    d.metrics.as_ref()?.get(key)
}

fn metric_u64(d: &RunData, key: &str) -> Option<u64> {
    metric(d, key).and_then(Value::as_u64)
}

fn metric_f64(d: &RunData, key: &str) -> Option<f64> {
    metric(d, key).and_then(Value::as_f64)
}

/// The run's policy: `provenance.policy` of `metrics.json` (a user agent's name there), else
/// the scenario's.
fn run_policy(d: &RunData) -> String {
    metric(d, "provenance")
        .and_then(|p| p.get("policy"))
        .and_then(Value::as_str)
        .filter(|p| !p.is_empty())
        .map(str::to_owned)
        .or_else(|| d.scenario.as_ref().map(|s| s.policy.name.clone()))
        .unwrap_or_default()
}

const CSS: &str = r#"
:root { --ink:#1f2328; --muted:#59636e; --line:#d8dee4; --soft:#f6f8fa; --ok:#1a7f37; --bad:#cf222e; --warn:#9a6700; --accent:#1f6feb; }
* { box-sizing: border-box; }
body { margin: 0; background: #eef1f5; color: var(--ink);
  font: 15px/1.5 -apple-system, "Segoe UI", Roboto, "Noto Sans", "DejaVu Sans", "Liberation Sans", Helvetica, Arial, sans-serif; }
main { max-width: 1240px; margin: 0 auto; padding: 28px 28px 40px; }
header { background: #fff; border: 1px solid var(--line); border-radius: 10px; padding: 20px 24px; margin-bottom: 18px; }
h1 { font-size: 26px; margin: 0 0 2px; letter-spacing: -0.01em; }
h1 .run { color: var(--muted); font-weight: 500; }
.sub { color: var(--muted); margin: 0; }
.summary { margin: 12px 0 0; padding: 10px 14px; background: var(--soft); border-left: 4px solid var(--accent); border-radius: 4px; font-size: 15.5px; }
.cards { display: grid; grid-template-columns: repeat(auto-fit, minmax(128px, 1fr)); gap: 12px; margin: 16px 0 0; }
.card { border: 1px solid var(--line); border-radius: 8px; padding: 10px 14px; background: #fff; }
.card .k { color: var(--muted); font-size: 12.5px; text-transform: uppercase; letter-spacing: .04em; }
.card .v { font-size: 24px; font-weight: 650; line-height: 1.25; font-variant-numeric: tabular-nums; }
.card .d { color: var(--muted); font-size: 12.5px; }
.ok { color: var(--ok); } .bad { color: var(--bad); } .warn { color: var(--warn); }
section { background: #fff; border: 1px solid var(--line); border-radius: 10px; padding: 18px 22px 20px; margin: 0 0 18px; }
h2 { font-size: 19px; margin: 0 0 4px; }
h3 { font-size: 15px; margin: 8px 0 4px; color: var(--ink); }
p.cap { color: var(--muted); margin: 2px 0 10px; font-size: 13.5px; }
.grid2 { display: grid; grid-template-columns: 1fr 1fr; gap: 18px; align-items: start; }
@media (max-width: 900px) { .grid2 { grid-template-columns: 1fr; } }
svg.plot { display: block; width: 100%; height: auto; }
figure { margin: 0; }
.none { color: var(--muted); font-style: italic; padding: 18px; background: var(--soft); border-radius: 6px; }
table { border-collapse: collapse; width: 100%; font-size: 13.5px; font-variant-numeric: tabular-nums; }
th, td { text-align: left; padding: 5px 10px; border-bottom: 1px solid #eaeef2; vertical-align: top; }
th { background: var(--soft); font-weight: 600; border-bottom: 1px solid var(--line); }
td.n, th.n { text-align: right; white-space: nowrap; }
table.metrics td.n { text-align: left; }
table.lat td, table.lat th { white-space: nowrap; padding: 5px 7px; }
td.wrap { word-break: break-all; font-family: ui-monospace, "SFMono-Regular", "DejaVu Sans Mono", Menlo, Consolas, monospace; font-size: 12.5px; }
td.key { font-family: ui-monospace, "SFMono-Regular", "DejaVu Sans Mono", Menlo, Consolas, monospace; font-size: 12.5px; white-space: nowrap; }
td.desc { color: var(--muted); }
.legend { display: flex; flex-wrap: wrap; gap: 6px 14px; margin: 8px 0 0; font-size: 13px; color: var(--muted); }
.legend span.sw { display: inline-block; width: 12px; height: 12px; border-radius: 3px; vertical-align: -1px; margin-right: 4px; }
pre { background: #0d1117; color: #e6edf3; padding: 14px 16px; border-radius: 8px; overflow: auto; max-height: 560px; font-size: 12.5px; line-height: 1.45;
  font-family: ui-monospace, "SFMono-Regular", "DejaVu Sans Mono", Menlo, Consolas, monospace; }
details summary { cursor: pointer; color: var(--accent); margin: 8px 0; }
.notes { background: #fff8c5; border: 1px solid #d4a72c66; border-radius: 8px; padding: 10px 16px; margin: 0 0 18px; }
.notes li { margin: 2px 0; }
code { font-family: ui-monospace, "SFMono-Regular", "DejaVu Sans Mono", Menlo, Consolas, monospace; font-size: 12.5px; background: var(--soft); padding: 1px 5px; border-radius: 4px; }
footer { color: var(--muted); font-size: 12.5px; text-align: center; margin-top: 8px; }
.player { position: sticky; top: 0; z-index: 2; display: flex; flex-wrap: wrap; align-items: center; gap: 8px 14px; background: #fff;
  padding: 8px 0; margin: 0 0 8px; border-bottom: 1px solid var(--line); font-size: 14px; }
.player input[type=range] { flex: 1 1 300px; accent-color: var(--accent); }
.player button, .pager button, .selected button { font: inherit; font-size: 13.5px; padding: 3px 12px; border: 1px solid var(--line);
  border-radius: 6px; background: var(--soft); cursor: pointer; }
.player .clock { font-variant-numeric: tabular-nums; min-width: 17em; }
.selected { background: #fff5f5; border: 1px solid #cf222e55; border-radius: 8px; padding: 8px 14px; margin: 0 0 10px; font-size: 14px; }
.selected ul { margin: 4px 0; padding-left: 18px; }
.selected span.sw, .legend span.sw { display: inline-block; width: 12px; height: 12px; border-radius: 3px; vertical-align: -1px; margin-right: 4px; }
.pager { display: flex; flex-wrap: wrap; align-items: center; gap: 8px 12px; margin: 6px 0 8px; font-size: 13.5px; }
.pager .hint { color: var(--muted); }
table.events tbody tr { cursor: pointer; }
table.events tbody tr:hover { background: #f0f6ff; }
table.events tbody tr.sel { background: #ffebe9; }
svg .hit { cursor: pointer; }
"#;

fn figure(out: &mut String, plot: Result<String, String>, caption: &str) {
    match plot {
        Ok(svg) => {
            let _ = write!(out, "<figure>{svg}</figure>");
        }
        Err(why) => {
            let _ = write!(
                out,
                "<div class=\"none\">{}: {}</div>",
                esc(caption),
                esc(&why)
            );
        }
    }
}

fn card(out: &mut String, key: &str, value: &str, class: &str, detail: &str) {
    let _ = write!(
        out,
        "<div class=\"card\"><div class=\"k\">{}</div><div class=\"v {}\">{}</div><div class=\"d\">{}</div></div>",
        esc(key),
        class,
        value,
        detail
    );
}
/// What every section needs to know, computed once.
#[derive(Clone, Copy)]
struct Ctx<'a> {
    sc: Option<&'a Scenario>,
    rec: Option<&'a RecData>,
    name: &'a str,
    drones: usize,
    r_min: Option<f64>,
    arrived: Option<u64>,
    crashed: Option<u64>,
    dd: Option<u64>,
    dob: Option<u64>,
    min_sep: Option<f64>,
    min_clr: Option<f64>,
    digest: &'a str,
    ticks: Option<u64>,
    lost: Option<u64>,
}

/// The report page.
pub(super) fn page(d: &RunData) -> String {
    let sc = d.scenario.as_ref();
    let rec = d.rec.as_ref();
    let name = sc.map_or("unnamed scenario", |s| s.name.as_str());
    let drones = metric_u64(d, "drones")
        .map(|n| n as usize)
        .or(sc.map(|s| s.drones()))
        .or(rec.map(|r| r.drones))
        .unwrap_or(0);
    let r_min = sc.map(|s| s.r_min_m);
    let arrived = metric_u64(d, "arrived").or_else(|| {
        rec.map(|r| {
            r.final_status
                .iter()
                .filter(|s| **s == DRONE_ARRIVED)
                .count() as u64
        })
    });
    let crashed = metric_u64(d, "crashed").or_else(|| {
        rec.map(|r| {
            r.final_status
                .iter()
                .filter(|s| **s == DRONE_CRASHED)
                .count() as u64
        })
    });
    let dd = metric_u64(d, "collisions_drone_drone");
    let dob = metric_u64(d, "collisions_drone_obstacle");
    let min_sep = metric_f64(d, "min_separation_m").or_else(|| {
        rec.and_then(|r| {
            r.series
                .iter()
                .filter_map(|p| p.min_separation_m)
                .min_by(f64::total_cmp)
        })
    });
    let min_clr = metric_f64(d, "min_obstacle_clearance_m").or_else(|| {
        rec.and_then(|r| {
            r.series
                .iter()
                .filter_map(|p| p.min_clearance_m)
                .min_by(f64::total_cmp)
        })
    });
    let digest = metric(d, "digest").and_then(Value::as_str).unwrap_or("");
    let ticks = metric_u64(d, "ticks").or(rec.map(|r| r.status.ticks));
    let lost = metric_u64(d, "lost_agents");
    let c = Ctx {
        sc,
        rec,
        name,
        drones,
        r_min,
        arrived,
        crashed,
        dd,
        dob,
        min_sep,
        min_clr,
        digest,
        ticks,
        lost,
    };

    let mut o = String::with_capacity(1 << 20);
    let _ = write!(
        o,
        "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">\
         <meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">\
         <title>{} — run {} — Silent Swarm</title><style>{CSS}</style></head><body><main>",
        esc(name),
        esc(&d.run_id)
    );
    header::header(&mut o, d, &c);
    header::notes(&mut o, d, &c);
    sections::trajectories(&mut o, &c);
    sections::separation(&mut o, &c);
    latency::latency_section(&mut o, d);
    player::events_section(&mut o, d);
    sections::metrics(&mut o, d);
    sections::run_and_recording(&mut o, d, &c);
    sections::scenario(&mut o, d, &c);
    let _ = write!(
        o,
        "<footer>Generated by swarm {} from <code>{}</code>. Self-contained: one file with its script and data inline, no fonts, no network resources.</footer>",
        env!("CARGO_PKG_VERSION"),
        esc(&d.run_dir.display().to_string())
    );
    o.push_str("</main>");
    player::script(&mut o, d);
    o.push_str("</body></html>\n");
    o
}

fn fmt_vec(v: &[f64; 3]) -> String {
    format!("({}, {}, {})", num(v[0]), num(v[1]), num(v[2]))
}
