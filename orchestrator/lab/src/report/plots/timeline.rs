//! The fault and event timeline: one lane per event kind.
use plotters::prelude::*;
use swarm_runtime::record::RecordedEvent;

use super::super::style::{err, finish, DANGER, FONT, GRID, GRID_BOLD, INK, PALETTE};
use super::{tick_label, Plot, CONTACT, GOAL};

/// Order of the timeline's lanes: orchestrator events (faults) first, then world events.
fn lane_rank(kind: &str, source: &str) -> (u8, String) {
    let world = [
        "agent_lost",
        "command_rejected",
        "intruder_refused",
        "separation_loss",
        "obstacle_contact",
        "arrived",
    ];
    if source == "orchestrator" {
        (0, kind.to_string())
    } else if let Some(i) = world.iter().position(|w| *w == kind) {
        (1 + i as u8, String::new())
    } else {
        (20, kind.to_string())
    }
}

/// Colour of an event kind.
pub(in crate::report) fn event_color(kind: &str, source: &str) -> RGBColor {
    match kind {
        "arrived" => GOAL,
        "separation_loss" => DANGER,
        "obstacle_contact" => CONTACT,
        // The palette's own colours (the one palette, `style::PALETTE`).
        "agent_lost" => PALETTE[1],
        "command_rejected" => PALETTE[4],
        "intruder_refused" => PALETTE[3],
        _ if source == "orchestrator" => PALETTE[3],
        _ => PALETTE[8],
    }
}

/// How long an event lasted, in ticks, if its payload says so (e.g. a stall).
fn duration_ticks(e: &RecordedEvent) -> Option<f64> {
    ["ticks", "duration_ticks", "for_ticks"]
        .iter()
        .find_map(|k| e.payload.get(*k).and_then(serde_json::Value::as_f64))
        .filter(|v| *v > 0.0)
}

/// The fault and event timeline: one lane per event kind.
pub(in crate::report) fn timeline(
    events: &[RecordedEvent],
    t_end_s: f64,
    dt_s: f64,
    width: u32,
) -> Plot {
    if events.is_empty() {
        return Err("no events".into());
    }
    let mut lanes: Vec<((u8, String), String, String)> = Vec::new();
    for e in events {
        let rank = lane_rank(&e.kind, &e.source);
        if !lanes.iter().any(|(_, k, s)| *k == e.kind && *s == e.source) {
            lanes.push((rank, e.kind.clone(), e.source.clone()));
        }
    }
    lanes.sort();
    let k = lanes.len();
    // Segment 0 is at the bottom: put the first lane (faults) on top.
    let lane_of = |e: &RecordedEvent| {
        k - 1
            - lanes
                .iter()
                .position(|(_, kind, s)| *kind == e.kind && *s == e.source)
                .unwrap_or(0)
    };
    let t1 = events
        .iter()
        .map(|e| e.sim_time_s)
        .fold(t_end_s, f64::max)
        .max(1e-3);
    let height = (90 + 34 * k) as u32;
    let names: Vec<String> = lanes
        .iter()
        .rev()
        .map(|(_, kind, _)| kind.replace('_', " "))
        .collect();
    chart_svg!(
        (width, height),
        150,
        0.0..t1 * 1.01,
        (0..k).into_segmented(),
        |chart| {
            let fx = |v: &f64| tick_label(*v);
            let fy = |v: &SegmentValue<usize>| match v {
                SegmentValue::CenterOf(i) => names.get(*i).cloned().unwrap_or_default(),
                _ => String::new(),
            };
            chart
                .configure_mesh()
                .x_desc("simulated time (s)")
                .x_label_formatter(&fx)
                .y_label_formatter(&fy)
                .y_labels(k.max(1))
                .label_style((FONT, 13).into_font().color(&INK))
                .axis_desc_style((FONT, 14).into_font().color(&INK))
                .axis_style(INK.mix(0.8))
                .bold_line_style(GRID_BOLD.mix(0.7))
                .light_line_style(GRID.mix(0.6))
                .x_labels(10)
                .draw()
                .map_err(err)?;
            // Bars for events with a duration (stalls, bursts), then markers at every event.
            chart
                .draw_series(events.iter().filter_map(|e| {
                    let d = duration_ticks(e)?;
                    let lane = lane_of(e);
                    let c = event_color(&e.kind, &e.source);
                    Some(Rectangle::new(
                        [
                            (e.sim_time_s, SegmentValue::Exact(lane)),
                            (
                                e.sim_time_s + d * dt_s.max(1e-9),
                                SegmentValue::Exact(lane + 1),
                            ),
                        ],
                        c.mix(0.25).filled(),
                    ))
                }))
                .map_err(err)?;
            // One marker per lane and pixel column: many thousands of events (a violation
            // per pair per tick) would otherwise make the page heavy without showing more.
            let mut drawn = std::collections::BTreeSet::new();
            let column = |t: f64| (t / (t1 * 1.01) * f64::from(width)).round() as i64;
            chart
                .draw_series(
                    events
                        .iter()
                        .filter(|e| drawn.insert((lane_of(e), column(e.sim_time_s))))
                        .map(|e| {
                            let c = event_color(&e.kind, &e.source);
                            let at = (e.sim_time_s, SegmentValue::CenterOf(lane_of(e)));
                            EmptyElement::at(at)
                                + Polygon::new(
                                    vec![(0, -6), (6, 0), (0, 6), (-6, 0)],
                                    c.mix(0.85).filled(),
                                )
                        }),
                )
                .map_err(err)?;
        }
    )
}
