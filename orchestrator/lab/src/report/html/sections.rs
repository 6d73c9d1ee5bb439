//! The page's sections after the header, one function each.
use std::fmt::Write as _;

use swarm_runtime::metrics::applies::{applies, figure_of_key, Evidence};

use super::*;

/// Top and side views of every trajectory.
pub(super) fn trajectories(o: &mut String, c: &Ctx) {
    let Ctx { sc, rec, .. } = *c;
    o.push_str("<section id=\"trajectories\"><h2>Trajectories</h2><p class=\"cap\">Ground truth from the recording, equal scale on both axes. \
        Hollow circle = start; end: filled circle = arrived, ▲ = still flying, × = lost, black × = crashed. Grey = obstacles, green = goal region, \
        dashed = arena, red rings = separation losses. The slider and play button show every drone at a tick (● flying, \
        ● with a green ring arrived, × any other status) with its last 3 s; click a red ring or an event of the list for the \
        pair, the tick and both drones' legs (dashed: position → every bend → goal, from their commands at that tick).</p>");
    if let Some(r) = rec {
        player::controls(o);
        o.push_str("<div class=\"grid2\"><div><h3>From above (x–y)</h3>");
        figure(o, plots::trajectories(sc, r, 0, 1, 600), "top view");
        o.push_str("</div><div><h3>From the side (x–z)</h3>");
        figure(o, plots::trajectories(sc, r, 0, 2, 600), "side view");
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
}

/// Minimum distances and arrivals over time.
pub(super) fn separation(o: &mut String, c: &Ctx) {
    let Ctx {
        rec, drones, r_min, ..
    } = *c;
    o.push_str("<section><h2>Separation over time</h2><p class=\"cap\">Per-tick minima after each step \
        (bucketed to at most 2000 points; each point is the minimum of its bucket). The dashed red line is r_min: \
        below it is a separation loss.</p>");
    if let Some(r) = rec {
        o.push_str("<div class=\"grid2\"><div><h3>Minimum distances</h3>");
        figure(o, plots::separation(&r.series, r_min, 600), "separation");
        o.push_str("</div><div><h3>Arrivals and losses</h3>");
        figure(
            o,
            plots::arrivals(&r.series, drones.max(r.drones), 600),
            "arrivals",
        );
        o.push_str("</div></div>");
    } else {
        o.push_str("<div class=\"none\">No recording: no time series.</div>");
    }
    o.push_str("</section>");
}

/// Every figure of `metrics.json`, ordered and described.
pub(super) fn metrics(o: &mut String, d: &RunData) {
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
                keys.sort_by_key(|k| (swarm_runtime::metrics::defs::rank(k), (*k).clone()));
                for k in keys {
                    flatten(k, &map[k], &mut rows);
                }
            }
            let policy = run_policy(d);
            let evidence = Evidence::from_keys(|k| {
                k.split('.')
                    .try_fold(m, |v, part| v.get(part))
                    .and_then(Value::as_f64)
            });
            for (k, v) in rows {
                let not_applicable =
                    figure_of_key(&k).is_some_and(|f| !applies(f, &policy, &evidence));
                let shown = if not_applicable {
                    "n/a (the policy does not produce it)".to_string()
                } else if v == "—" && k.starts_with("min_") {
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
                    esc(&describe(&k))
                );
            }
            o.push_str("</table>");
        }
        None => o.push_str("<div class=\"none\">metrics.json is missing.</div>"),
    }
    o.push_str("</section>");
}

/// `run.json` and the recording's state and topics.
pub(super) fn run_and_recording(o: &mut String, d: &RunData, c: &Ctx) {
    let Ctx { rec, .. } = *c;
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
}

/// The scenario, as resolved.
pub(super) fn scenario(o: &mut String, d: &RunData, c: &Ctx) {
    let Ctx { sc, .. } = *c;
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
}
