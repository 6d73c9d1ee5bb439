//! The report page: one HTML document with inline CSS and inline SVG.
use std::fmt::Write as _;

use serde_json::Value;
use swarm_world::protocol::report::DRONE_ARRIVED;
use swarm_world::protocol::status_name;

use super::plots;
use super::style;
use super::RunData;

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
fn us(v: f64) -> String {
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

/// What a metric means (and its unit).
fn describe(key: &str) -> &'static str {
    match key {
        "drones" => "drones in the run",
        "ticks" => "ticks flown",
        "arrived" => "drones that reached the goal region",
        "collisions_drone_drone" => {
            "drone–drone separation losses (pair closer than r_min; once per episode)"
        }
        "collisions_drone_obstacle" => "drone–obstacle separation losses (once per episode)",
        "min_separation_m" => "smallest centre distance between two airborne drones, m",
        "min_obstacle_clearance_m" => "smallest drone–obstacle clearance, m",
        "stale_commands" => "commands for another tick (never applied)",
        "rejected_commands" => "commands not applied as sent (dropped, clamped or stale)",
        "lost_agents" => "agents declared lost",
        "deadline_misses" => "flying drones without a command at a tick",
        "makespan_s" => "simulated time of the last arrival, s",
        "path_length_ratio" => "mean flown path / straight start–goal distance (arrived drones)",
        "infeasible_commands" => "commands whose avoidance problem was infeasible",
        "slack_commands" => "commands that needed slack (VR-ORCA)",
        "solver_failures" => "commands after a solver failure",
        "no_path_commands" => "commands whose planner found no one-bend path",
        "digest" => "digest over every tick's positions (determinism check)",
        _ if key.starts_with("rejected_by_drone") => "rejected commands of one drone",
        _ if key.starts_with("faults") => "fault injected by the orchestrator",
        _ => "",
    }
}

/// Order of the metrics table: outcome first, then safety, then command health.
const METRIC_ORDER: [&str; 20] = [
    "drones",
    "ticks",
    "arrived",
    "makespan_s",
    "path_length_ratio",
    "collisions_drone_drone",
    "collisions_drone_obstacle",
    "min_separation_m",
    "min_obstacle_clearance_m",
    "lost_agents",
    "deadline_misses",
    "rejected_commands",
    "stale_commands",
    "rejected_by_drone",
    "infeasible_commands",
    "slack_commands",
    "solver_failures",
    "no_path_commands",
    "faults",
    "digest",
];

fn metric<'a>(d: &'a RunData, key: &str) -> Option<&'a Value> {
    d.metrics.as_ref()?.get(key)
}

fn metric_u64(d: &RunData, key: &str) -> Option<u64> {
    metric(d, key).and_then(Value::as_u64)
}

fn metric_f64(d: &RunData, key: &str) -> Option<f64> {
    metric(d, key).and_then(Value::as_f64)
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

/// The report page.
pub(super) fn page(d: &RunData) -> String {
    let sc = d.scenario.as_ref();
    let rec = d.rec.as_ref();
    let name = sc
        .map(|s| s.name.clone())
        .unwrap_or_else(|| "unnamed scenario".into());
    let drones = metric_u64(d, "drones")
        .map(|n| n as usize)
        .or(sc.map(|s| s.drones()))
        .or(rec.map(|r| r.drones))
        .unwrap_or(0);
    let r_min = sc.map(|s| s.r_min_m);

    let mut o = String::with_capacity(1 << 20);
    let _ = write!(
        o,
        "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">\
         <meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">\
         <title>{} — run {} — Silent Swarm</title><style>{CSS}</style></head><body><main>",
        esc(&name),
        esc(&d.run_id)
    );

    // ---- header and summary
    let _ = write!(
        o,
        "<header><h1>{} <span class=\"run\">· run {}</span></h1>",
        esc(&name),
        esc(&d.run_id)
    );
    let mut facts = Vec::new();
    facts.push(format!("{drones} drones"));
    if let Some(s) = sc {
        facts.push(format!("policy <b>{}</b>", esc(&s.policy.name)));
        facts.push(format!("{} obstacles", s.obstacles.len()));
        facts.push(format!("r_min {} m", num(s.r_min_m)));
        facts.push(format!("v_max {} m/s", num(s.v_max_mps)));
        facts.push(format!("dt {} s", num(s.dt_s)));
        facts.push(format!("seed {}", s.seed));
    }
    if let Some(mode) = d
        .run_json
        .as_ref()
        .and_then(|r| r.get("mode").or_else(|| r.get("transport")))
        .and_then(Value::as_str)
    {
        facts.push(format!("mode {}", esc(mode)));
    }
    let _ = write!(
        o,
        "<p class=\"sub\">Silent Swarm run report · {}</p>",
        facts.join(" · ")
    );

    let arrived = metric_u64(d, "arrived").or_else(|| {
        rec.map(|r| {
            r.final_status
                .iter()
                .filter(|s| **s == DRONE_ARRIVED)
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

    let mut line = Vec::new();
    if let Some(a) = arrived {
        line.push(format!("<b>{a}/{drones}</b> arrived"));
    }
    match (dd, dob) {
        (Some(a), Some(b)) => line.push(format!(
            "<b class=\"{}\">{}</b> separation losses ({a} drone–drone, {b} drone–obstacle)",
            if a + b == 0 { "ok" } else { "bad" },
            a + b
        )),
        (Some(a), None) => line.push(format!("{a} drone–drone separation losses")),
        _ => {}
    }
    if let Some(m) = min_sep {
        let verdict = match r_min {
            Some(r) if m >= r => format!(" ≥ r_min {} m <span class=\"ok\">✓</span>", num(r)),
            Some(r) => format!(" &lt; r_min {} m <span class=\"bad\">✗</span>", num(r)),
            None => String::new(),
        };
        line.push(format!("min separation <b>{} m</b>{verdict}", num(m)));
    }
    if !digest.is_empty() {
        line.push(format!(
            "digest <code title=\"{0}\">{1}</code>",
            esc(digest),
            esc(&digest[..digest.len().min(16)])
        ));
    }
    if !line.is_empty() {
        let _ = write!(o, "<p class=\"summary\">{}</p>", line.join(" · "));
    }

    o.push_str("<div class=\"cards\">");
    if let Some(a) = arrived {
        let class = if a as usize == drones { "ok" } else { "warn" };
        card(
            &mut o,
            "Arrived",
            &format!("{a} / {drones}"),
            class,
            "drones in the goal region",
        );
    }
    if let (Some(a), Some(b)) = (dd, dob) {
        card(
            &mut o,
            "Separation losses",
            &(a + b).to_string(),
            if a + b == 0 { "ok" } else { "bad" },
            &format!("{a} drone–drone · {b} drone–obstacle"),
        );
    }
    if let Some(m) = min_sep {
        let class = match r_min {
            Some(r) if m >= r => "ok",
            Some(_) => "bad",
            None => "",
        };
        let detail = r_min.map_or(String::new(), |r| format!("r_min {} m", num(r)));
        card(
            &mut o,
            "Min separation",
            &format!("{} m", num(m)),
            class,
            &detail,
        );
    }
    if let Some(m) = min_clr {
        let class = match r_min {
            Some(r) if m >= r => "ok",
            Some(_) => "bad",
            None => "",
        };
        card(
            &mut o,
            "Min obstacle clearance",
            &format!("{} m", num(m)),
            class,
            "centre to surface",
        );
    }
    if let Some(m) = metric_f64(d, "makespan_s") {
        card(
            &mut o,
            "Makespan",
            &format!("{} s", num(m)),
            "",
            "last arrival, simulated time",
        );
    }
    if let Some(t) = ticks {
        let detail = sc.map_or(String::new(), |s| format!("of at most {}", s.max_ticks));
        card(&mut o, "Ticks", &t.to_string(), "", &detail);
    }
    if let Some(l) = lost {
        card(
            &mut o,
            "Lost agents",
            &l.to_string(),
            if l == 0 { "ok" } else { "warn" },
            "declared lost",
        );
    }
    if let Some(r) = metric_u64(d, "rejected_commands") {
        let stale = metric_u64(d, "stale_commands").unwrap_or(0);
        card(
            &mut o,
            "Rejected commands",
            &r.to_string(),
            if r == 0 { "ok" } else { "warn" },
            &format!("{stale} stale"),
        );
    }
    o.push_str("</div></header>");

    // ---- notes
    let mut notes: Vec<String> = d.notes.iter().map(|n| esc(n)).collect();
    if let Some(e) = &d.rec_error {
        notes.push(format!(
            "No trajectories, separations or timings: {}",
            esc(e)
        ));
    }
    if let Some(r) = rec {
        if !r.status.complete {
            notes.push(format!(
                "The recording is incomplete (the run was cut short or the file truncated): {} ticks read from {} complete chunks; reading stopped at: {}.",
                r.status.ticks,
                r.status.chunks,
                esc(r.status.stopped_by.as_deref().unwrap_or("end of file"))
            ));
        }
        if let Some(t) = ticks {
            if r.status.complete && t != r.status.ticks {
                notes.push(format!(
                    "metrics.json counts {t} ticks, the recording holds {}.",
                    r.status.ticks
                ));
            }
        }
    }
    if d.metrics.is_none() {
        notes.push(
            "metrics.json is missing: the figures below come from the recording alone.".into(),
        );
    }
    if !notes.is_empty() {
        let _ = write!(o, "<div class=\"notes\"><b>Notes</b><ul>");
        for n in notes {
            let _ = write!(o, "<li>{n}</li>");
        }
        o.push_str("</ul></div>");
    }

    // ---- trajectories
    o.push_str("<section><h2>Trajectories</h2><p class=\"cap\">Ground truth from the recording, equal scale on both axes. \
        Hollow circle = start; end: filled circle = arrived, ▲ = still flying, × = lost. Grey = obstacles, green = goal region, \
        dashed = arena, red rings = separation losses.</p>");
    if let Some(r) = rec {
        o.push_str("<div class=\"grid2\"><div><h3>From above (x–y)</h3>");
        figure(&mut o, plots::trajectories(sc, r, 0, 1, 600), "top view");
        o.push_str("</div><div><h3>From the side (x–z)</h3>");
        figure(&mut o, plots::trajectories(sc, r, 0, 2, 600), "side view");
        o.push_str("</div></div>");
        if r.drones <= 32 {
            o.push_str("<div class=\"legend\">");
            for i in 0..r.drones {
                let _ = write!(
                    o,
                    "<span><span class=\"sw\" style=\"background:{}\"></span>drone {i} · {}</span>",
                    style::css(style::drone_color(i)),
                    status_name(r.final_status.get(i).copied().unwrap_or(0))
                );
            }
            o.push_str("</div>");
        } else {
            let _ = write!(
                o,
                "<p class=\"cap\">{} drones; colour = drone id.</p>",
                r.drones
            );
        }
    } else {
        o.push_str("<div class=\"none\">No recording: no trajectories.</div>");
    }
    o.push_str("</section>");

    // ---- separation and arrivals
    o.push_str("<section><h2>Separation over time</h2><p class=\"cap\">Per-tick minima after each step \
        (bucketed to at most 2000 points; each point is the minimum of its bucket). The dashed red line is r_min: \
        below it is a separation loss.</p>");
    if let Some(r) = rec {
        o.push_str("<div class=\"grid2\"><div><h3>Minimum distances</h3>");
        figure(
            &mut o,
            plots::separation(&r.series, r_min, 600),
            "separation",
        );
        o.push_str("</div><div><h3>Arrivals and losses</h3>");
        figure(
            &mut o,
            plots::arrivals(&r.series, drones.max(r.drones), 600),
            "arrivals",
        );
        o.push_str("</div></div>");
    } else {
        o.push_str("<div class=\"none\">No recording: no time series.</div>");
    }
    o.push_str("</section>");

    // ---- latency
    latency_section(&mut o, d);

    // ---- events
    events_section(&mut o, d);

    // ---- metrics
    o.push_str("<section><h2>Metrics</h2>");
    match &d.metrics {
        Some(m) => {
            let _ = write!(o, "<p class=\"cap\">From <code>metrics.json</code> (latency percentiles are in the Latency section).</p><table class=\"metrics\"><colgroup><col style=\"width:27%\"><col style=\"width:25%\"><col></colgroup><tr><th>metric</th><th>value</th><th>meaning</th></tr>");
            let mut rows = Vec::new();
            if let Value::Object(map) = m {
                let mut keys: Vec<&String> = map
                    .keys()
                    .filter(|k| *k != "latency_us" && *k != "latency_per_drone_us")
                    .collect();
                let rank = |k: &str| {
                    METRIC_ORDER
                        .iter()
                        .position(|m| *m == k)
                        .unwrap_or(METRIC_ORDER.len())
                };
                keys.sort_by_key(|k| (rank(k), (*k).clone()));
                for k in keys {
                    flatten(k, &map[k], &mut rows);
                }
            }
            for (k, v) in rows {
                let shown = if v == "—" && k.starts_with("min_") {
                    "— (no pair)".to_string()
                } else {
                    v
                };
                let _ = write!(
                    o,
                    "<tr><td class=\"key\">{}</td><td class=\"{}\">{}</td><td class=\"desc\">{}</td></tr>",
                    esc(&k),
                    if k == "digest" { "wrap" } else { "n" },
                    esc(&shown),
                    esc(describe(&k))
                );
            }
            o.push_str("</table>");
        }
        None => o.push_str("<div class=\"none\">metrics.json is missing.</div>"),
    }
    o.push_str("</section>");

    // ---- run and recording
    o.push_str("<section><h2>Run and recording</h2><div class=\"grid2\"><div><h3>Run</h3>");
    match &d.run_json {
        Some(r) => {
            let mut rows = Vec::new();
            flatten("", r, &mut rows);
            o.push_str("<table>");
            for (k, v) in rows.iter().take(60) {
                let _ = write!(
                    o,
                    "<tr><td class=\"key\">{}</td><td>{}</td></tr>",
                    esc(k),
                    esc(v)
                );
            }
            o.push_str("</table>");
        }
        None => o.push_str("<div class=\"none\">run.json is missing.</div>"),
    }
    o.push_str("</div><div><h3>Recording</h3>");
    if let Some(r) = rec {
        let s = &r.status;
        let _ = write!(
            o,
            "<table><tr><td class=\"key\">file</td><td>recording.mcap, {} MiB</td></tr>\
             <tr><td class=\"key\">state</td><td>{}</td></tr>\
             <tr><td class=\"key\">ticks</td><td>{}</td></tr>\
             <tr><td class=\"key\">messages</td><td>{} in {} chunks</td></tr>\
             <tr><td class=\"key\">per-drone topics</td><td>{}</td></tr>\
             <tr><td class=\"key\">Foxglove scene</td><td>{}</td></tr></table>",
            num(s.file_bytes as f64 / 1048576.0),
            if s.complete {
                "<span class=\"ok\">complete</span>".to_string()
            } else {
                "<span class=\"bad\">incomplete</span>".to_string()
            },
            s.ticks,
            s.messages,
            s.chunks,
            esc(s.run_value("per_drone_topics").unwrap_or("?")),
            esc(s.run_value("scene").unwrap_or("?")),
        );
        let mut topics: Vec<(&String, &u64)> = s.topic_counts.iter().collect();
        topics.sort_by_key(|(t, _)| (t.starts_with("/drone/"), t.len(), (*t).clone()));
        let _ = write!(o, "<details><summary>{} topics</summary><table><tr><th>topic</th><th class=\"n\">messages</th></tr>", topics.len());
        for (t, c) in topics.iter().take(200) {
            let _ = write!(
                o,
                "<tr><td class=\"key\">{}</td><td class=\"n\">{c}</td></tr>",
                esc(t)
            );
        }
        o.push_str("</table></details>");
    } else {
        o.push_str("<div class=\"none\">No readable recording.</div>");
    }
    o.push_str("</div></div></section>");

    // ---- scenario
    o.push_str("<section><h2>Scenario</h2>");
    if let Some(s) = sc {
        let dynamics = s.dynamics.model_name().to_string();
        let _ = write!(
            o,
            "<p class=\"cap\">{} drones · {} obstacles · arena {} → {} m · goal {} m (radius {} m) · sensing range {} m · \
             α0 {} m/s · τ {} s · max {} ticks · dynamics {}</p>",
            s.drones(),
            s.obstacles.len(),
            esc(&fmt_vec(&s.arena.min_m)),
            esc(&fmt_vec(&s.arena.max_m)),
            esc(&fmt_vec(&s.goal.centre_m)),
            num(s.goal.radius_m),
            num(s.sensing_range_m),
            num(s.preferred_speed_mps),
            num(s.policy.time_horizon_s),
            s.max_ticks,
            esc(&dynamics)
        );
    }
    match (&d.scenario_text, sc) {
        (Some(t), _) => {
            let _ = write!(
                o,
                "<details open><summary>scenario.toml (resolved)</summary><pre>{}</pre></details>",
                esc(t)
            );
        }
        (None, Some(s)) => {
            let j = serde_json::to_string_pretty(s).unwrap_or_default();
            let _ = write!(o, "<details open><summary>resolved scenario (from the recording; scenario.toml is missing)</summary><pre>{}</pre></details>", esc(&j));
        }
        (None, None) => o.push_str("<div class=\"none\">No scenario.</div>"),
    }
    o.push_str("</section>");

    let _ = write!(
        o,
        "<footer>Generated by swarm-orchestrator {} from <code>{}</code>. Self-contained: no scripts, fonts or network resources.</footer>",
        env!("CARGO_PKG_VERSION"),
        esc(&d.run_dir.display().to_string())
    );
    o.push_str("</main></body></html>\n");
    o
}

fn fmt_vec(v: &[f64; 3]) -> String {
    format!("({}, {}, {})", num(v[0]), num(v[1]), num(v[2]))
}

const STAGE_TEXT: [(&str, &str); 6] = [
    (
        "transport_out",
        "world publishes the frame → agent receives it",
    ),
    (
        "compute",
        "agent receives the frame → publishes its command",
    ),
    (
        "transport_back",
        "agent publishes → world receives the command",
    ),
    (
        "round_trip",
        "world publishes the frame → world receives the command",
    ),
    ("world_step", "world integrates and checks one tick"),
    (
        "tick",
        "first frame out → last command in (one tick's policy phase)",
    ),
];

fn stage_text(stage: &str) -> &'static str {
    STAGE_TEXT
        .iter()
        .find(|(s, _)| *s == stage)
        .map_or("", |(_, t)| t)
}

fn latency_section(o: &mut String, d: &RunData) {
    o.push_str("<section><h2>Latency</h2>");
    let from_metrics = metric(d, "latency_us")
        .and_then(Value::as_object)
        .filter(|m| !m.is_empty());
    let rec_has = d
        .rec
        .as_ref()
        .is_some_and(|r| r.latency.values().any(|h| !h.is_empty()));
    if from_metrics.is_none() && !rec_has {
        o.push_str("<div class=\"none\">Not profiled: neither metrics.json nor the recording has timings for this run.</div></section>");
        return;
    }
    o.push_str("<p class=\"cap\">Wall-clock durations per stage of a tick (monotonic clock). The distribution is computed from \
        the recording's per-drone timestamps; the percentiles are those of metrics.json when it has them.</p><div class=\"grid2\"><div><h3>Distribution</h3>");
    match &d.rec {
        Some(r) if rec_has => figure(o, plots::latency(&r.latency, 600), "latency"),
        _ => o.push_str("<div class=\"none\">No per-tick timings in the recording.</div>"),
    }
    o.push_str("</div><div><h3>Percentiles</h3><table class=\"lat\"><tr><th>stage</th><th class=\"n\">samples</th><th class=\"n\">p50</th><th class=\"n\">p90</th><th class=\"n\">p99</th><th class=\"n\">p99.9</th><th class=\"n\">max</th></tr>");
    let mut rows: Vec<(String, [f64; 6])> = Vec::new();
    if let Some(m) = from_metrics {
        for (stage, p) in m {
            let g = |k: &str| p.get(k).and_then(Value::as_f64).unwrap_or(f64::NAN);
            rows.push((
                stage.clone(),
                [
                    g("count"),
                    g("p50"),
                    g("p90"),
                    g("p99"),
                    g("p999"),
                    g("max"),
                ],
            ));
        }
    } else if let Some(r) = &d.rec {
        for (stage, h) in r.latency.iter().filter(|(_, h)| !h.is_empty()) {
            let q = |x: f64| h.value_at_quantile(x) as f64 / 1000.0;
            rows.push((
                stage.to_string(),
                [
                    h.len() as f64,
                    q(0.5),
                    q(0.9),
                    q(0.99),
                    q(0.999),
                    h.max() as f64 / 1000.0,
                ],
            ));
        }
    }
    let order = |s: &str| STAGE_TEXT.iter().position(|(k, _)| *k == s).unwrap_or(99);
    rows.sort_by_key(|(s, _)| order(s));
    for (stage, v) in &rows {
        let c = style::css(plots::stage_color(stage));
        let _ = write!(
            o,
            "<tr><td title=\"{}\"><span style=\"color:{c}\">■</span> {}</td><td class=\"n\">{}</td><td class=\"n\">{}</td><td class=\"n\">{}</td><td class=\"n\">{}</td><td class=\"n\">{}</td><td class=\"n\">{}</td></tr>",
            esc(stage_text(stage)),
            esc(&stage.replace('_', " ")),
            if v[0].is_finite() { format!("{}", v[0] as u64) } else { "—".into() },
            us(v[1]),
            us(v[2]),
            us(v[3]),
            us(v[4]),
            us(v[5])
        );
    }
    o.push_str("</table><p class=\"cap\">");
    let known: Vec<String> = rows
        .iter()
        .map(|(s, _)| {
            format!(
                "<b>{}</b>: {}",
                esc(&s.replace('_', " ")),
                esc(stage_text(s))
            )
        })
        .collect();
    o.push_str(&known.join("<br>"));
    o.push_str("</p>");
    if let Some(Value::Array(per)) = metric(d, "latency_per_drone_us") {
        if !per.is_empty() {
            let _ = write!(o, "<details><summary>per drone ({} drones)</summary><table><tr><th>drone</th><th class=\"n\">compute p50</th><th class=\"n\">compute p99</th><th class=\"n\">round trip p99</th></tr>", per.len());
            for p in per.iter().take(256) {
                let g = |k: &str| p.get(k).and_then(Value::as_f64).unwrap_or(f64::NAN);
                let _ = write!(
                    o,
                    "<tr><td>{}</td><td class=\"n\">{}</td><td class=\"n\">{}</td><td class=\"n\">{}</td></tr>",
                    p.get("drone").map(json_scalar).unwrap_or_default(),
                    us(g("compute_p50_us")),
                    us(g("compute_p99_us")),
                    us(g("round_trip_p99_us"))
                );
            }
            o.push_str("</table></details>");
        }
    }
    o.push_str("</div></div></section>");
}

fn events_section(o: &mut String, d: &RunData) {
    o.push_str("<section><h2>Faults and events</h2>");
    let Some(r) = &d.rec else {
        o.push_str("<div class=\"none\">No recording: no events.</div></section>");
        return;
    };
    if r.events.is_empty() {
        o.push_str("<div class=\"none\">No faults or events were recorded.</div></section>");
        return;
    }
    o.push_str("<p class=\"cap\">Every event on <code>/world/events</code>: orchestrator events (faults, with their duration as a band) \
        and world events, one lane per kind.</p>");
    figure(
        o,
        plots::timeline(&r.events, r.t_end_s, r.dt_s, 1180),
        "timeline",
    );
    let counts: Vec<String> = r
        .event_counts
        .iter()
        .map(|(k, c)| format!("{} × {c}", esc(k)))
        .collect();
    let _ = write!(
        o,
        "<p class=\"cap\">{} events: {}.</p>",
        r.events_total,
        counts.join(", ")
    );
    const SHOWN: usize = 200;
    let _ = write!(
        o,
        "<details{}><summary>event list{}</summary><table><tr><th class=\"n\">tick</th><th class=\"n\">time (s)</th><th>source</th><th>kind</th><th>details</th></tr>",
        if r.events.len() <= 30 { " open" } else { "" },
        if r.events.len() > SHOWN {
            format!(" (first {SHOWN} of {})", r.events_total)
        } else {
            String::new()
        }
    );
    for e in r.events.iter().take(SHOWN) {
        let mut detail = match &e.payload {
            // Events are externally tagged ({"kind": {fields}}): show the fields.
            Value::Object(m) => m
                .values()
                .filter_map(Value::as_object)
                .flatten()
                .chain(m.iter().filter(|(_, v)| !v.is_object()))
                .map(|(k, v)| format!("{k}={}", json_scalar(v)))
                .collect::<Vec<_>>()
                .join(", "),
            v => json_scalar(v),
        };
        if detail.chars().count() > 180 {
            detail = detail.chars().take(180).collect::<String>() + "…";
        }
        let c = style::css(plots::event_color(&e.kind, &e.source));
        let _ = write!(
            o,
            "<tr><td class=\"n\">{}</td><td class=\"n\">{}</td><td>{}</td><td><span style=\"color:{c}\">◆</span> {}</td><td>{}</td></tr>",
            e.tick,
            num(e.sim_time_s),
            esc(&e.source),
            esc(&e.kind),
            esc(&detail)
        );
    }
    o.push_str("</table></details></section>");
}
