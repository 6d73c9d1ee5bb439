//! The latency section.
use std::fmt::Write as _;

use super::*;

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

pub(super) fn latency_section(o: &mut String, d: &RunData) {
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
                stage.name().to_string(),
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
