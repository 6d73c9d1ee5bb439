//! The flight player (time slider, play/pause, the selected event's pair and legs) and the
//! paged list of every event: the controls' HTML, the data as embedded JSON and the inline
//! script (`assets/player.js`). Without the script the page still shows every static plot.
use std::fmt::Write as _;

use serde_json::{json, Value};
use swarm_runtime::record::RecordedEvent;

use super::super::flight::{event_drones, is_incident};
use super::*;

/// The page's script, inlined.
const PLAYER_JS: &str = include_str!("../../../assets/player.js");

/// The controls over the trajectory views (hidden until the script shows them) and the
/// selected event's panel.
pub(super) fn controls(o: &mut String) {
    o.push_str(
        "<div class=\"player\" id=\"player\" hidden>\
         <button type=\"button\" id=\"play\">▶ play</button>\
         <input type=\"range\" id=\"slider\" min=\"0\" max=\"0\" step=\"1\" value=\"0\" aria-label=\"time\">\
         <span id=\"clock\" class=\"clock\"></span>\
         <label>speed <select id=\"speed\"><option value=\"0.5\">0.5×</option><option value=\"1\" selected>1×</option>\
         <option value=\"2\">2×</option><option value=\"5\">5×</option><option value=\"10\">10×</option></select></label>\
         </div><div class=\"selected\" id=\"selected\" hidden></div>",
    );
}

/// One event's details: its payload's fields, `k=v` (at most 180 characters).
pub(super) fn detail(e: &RecordedEvent) -> String {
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
    detail
}

/// The player's data: frames, colours, status names, every kept event with its drones and
/// legs.
pub(super) fn data(r: &RecData) -> Value {
    let mut kinds: Vec<(&str, &str)> = Vec::new();
    let mut sources: Vec<&str> = Vec::new();
    let events: Vec<Value> = r
        .events
        .iter()
        .enumerate()
        .map(|(i, e)| {
            let k = kinds
                .iter()
                .position(|(k, _)| *k == e.kind)
                .unwrap_or_else(|| {
                    kinds.push((&e.kind, &e.source));
                    kinds.len() - 1
                });
            let s = sources
                .iter()
                .position(|s| *s == e.source)
                .unwrap_or_else(|| {
                    sources.push(&e.source);
                    sources.len() - 1
                });
            json!([
                e.tick,
                (e.sim_time_s * 1e6).round() / 1e6,
                k,
                s,
                detail(e),
                event_drones(e),
                u8::from(is_incident(&e.kind)),
                r.flight.legs_json(i)
            ])
        })
        .collect();
    let codes: std::collections::BTreeSet<u8> =
        r.flight.statuses.iter().flatten().copied().collect();
    let status_names: serde_json::Map<String, Value> = codes
        .iter()
        .map(|c| (c.to_string(), Value::from(status_name(*c))))
        .collect();
    json!({
        "n": r.drones,
        "colors": (0..r.drones).map(|i| style::css(style::drone_color(i))).collect::<Vec<_>>(),
        "statusNames": status_names,
        "frames": r.flight.frames_json(),
        "kinds": kinds.iter().map(|(k, _)| *k).collect::<Vec<_>>(),
        "kindColors": kinds.iter().map(|(k, s)| style::css(plots::event_color(k, s))).collect::<Vec<_>>(),
        "sources": sources,
        "events": events,
        "eventsTotal": r.events_total,
        "legsLeftOut": r.flight.legs_left_out,
    })
}

/// JSON safe inside `<script>`: JSON has `<` only inside strings, where `\u003c` is the
/// same character, so no `</script>` or `<!--` can end the element.
fn script_json(v: &Value) -> String {
    v.to_string().replace('<', "\\u003c")
}

/// The data and the script, once at the end of the page.
pub(super) fn script(o: &mut String, d: &RunData) {
    let Some(r) = &d.rec else { return };
    let _ = write!(
        o,
        "<script type=\"application/json\" id=\"flight-data\">{}</script><script>{PLAYER_JS}</script>",
        script_json(&data(r))
    );
}

/// The faults-and-events section: the timeline, the counts and the paged list of every event.
pub(super) fn events_section(o: &mut String, d: &RunData) {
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
    let left_out = r.events_total.saturating_sub(r.events.len() as u64);
    if left_out > 0 {
        let _ = write!(
            o,
            "<p class=\"cap bad\">The list holds the first {} events; {left_out} more are in the recording \
             (<code>/world/events</code>) and counted above.</p>",
            r.events.len()
        );
    }
    if r.flight.legs_left_out > 0 {
        let _ = write!(
            o,
            "<p class=\"cap\">Legs are kept for every loss, contact, crash and lost agent, and for the first {} other events that name drones; \
             {} events show the trajectories around their tick instead.</p>",
            super::super::flight::MAX_LEG_EVENTS,
            r.flight.legs_left_out
        );
    }
    o.push_str(
        "<div id=\"events-ui\" hidden><div class=\"pager\"><label>kind <select id=\"ev-kind\"><option value=\"\">every kind</option></select></label>\
         <button type=\"button\" id=\"ev-prev\">◀ previous</button><span id=\"ev-page\"></span>\
         <button type=\"button\" id=\"ev-next\">next ▶</button>\
         <span class=\"hint\">click an event: its tick and drones in the trajectory views, with their legs</span></div>\
         <table class=\"events\"><thead><tr><th class=\"n\">#</th><th class=\"n\">tick</th><th class=\"n\">time (s)</th>\
         <th>source</th><th>kind</th><th>drones</th><th>details</th></tr></thead><tbody id=\"ev-rows\"></tbody></table></div>\
         <noscript><div class=\"none\">The event list and the player need JavaScript; \
         every event is in the recording (<code>/world/events</code>).</div></noscript></section>",
    );
}
