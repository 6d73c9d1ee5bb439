//! The page's header (title, facts, summary line, cards) and the notes under it.
use std::fmt::Write as _;

use super::*;

/// Title and facts; the summary line and the cards follow.
pub(super) fn header(o: &mut String, d: &RunData, c: &Ctx) {
    let Ctx {
        sc, name, drones, ..
    } = *c;
    let _ = write!(
        o,
        "<header><h1>{} <span class=\"run\">· run {}</span></h1>",
        esc(name),
        esc(&d.run_id)
    );
    let mut facts = Vec::new();
    facts.push(format!("{drones} drones"));
    let policy = run_policy(d);
    if !policy.is_empty() {
        facts.push(format!("policy <b>{}</b>", esc(&policy)));
    }
    if let Some(s) = sc {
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
    summary_line(o, c);
    cards(o, d, c);
}

/// The one-line verdict: arrivals, separation losses, minimum separation, digest.
pub(super) fn summary_line(o: &mut String, c: &Ctx) {
    let Ctx {
        drones,
        r_min,
        arrived,
        crashed,
        dd,
        dob,
        min_sep,
        digest,
        ..
    } = *c;
    let mut line = Vec::new();
    if let Some(a) = arrived {
        line.push(format!("<b>{a}/{drones}</b> arrived"));
    }
    if let Some(k) = crashed.filter(|&k| k > 0) {
        line.push(format!("<b class=\"bad\">{k}</b> crashed"));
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
}

/// The key figures as cards; closes the header.
pub(super) fn cards(o: &mut String, d: &RunData, c: &Ctx) {
    let Ctx {
        sc,
        drones,
        r_min,
        arrived,
        crashed,
        dd,
        dob,
        min_sep,
        min_clr,
        ticks,
        lost,
        ..
    } = *c;
    o.push_str("<div class=\"cards\">");
    if let Some(a) = arrived {
        let class = if a as usize == drones { "ok" } else { "warn" };
        card(
            o,
            "Arrived",
            &format!("{a} / {drones}"),
            class,
            "drones in the goal region",
        );
    }
    if let Some(k) = crashed {
        let into = |key| metric_u64(d, key).unwrap_or(0);
        card(
            o,
            "Crashed",
            &format!("{k} / {drones}"),
            if k == 0 { "ok" } else { "bad" },
            &format!(
                "{} into obstacles · {} into drones",
                into("crashed_into_obstacle"),
                into("crashed_into_drone")
            ),
        );
    }
    if let (Some(a), Some(b)) = (dd, dob) {
        card(
            o,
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
            o,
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
            o,
            "Min obstacle clearance",
            &format!("{} m", num(m)),
            class,
            "centre to surface",
        );
    }
    if let Some(m) = metric_f64(d, "makespan_s") {
        card(
            o,
            "Makespan",
            &format!("{} s", num(m)),
            "",
            "last arrival, simulated time",
        );
    }
    if let Some(t) = ticks {
        let detail = sc.map_or(String::new(), |s| format!("of at most {}", s.max_ticks));
        card(o, "Ticks", &t.to_string(), "", &detail);
    }
    if let Some(l) = lost {
        card(
            o,
            "Lost agents",
            &l.to_string(),
            if l == 0 { "ok" } else { "warn" },
            "declared lost",
        );
    }
    if let Some(r) = metric_u64(d, "rejected_commands") {
        let stale = metric_u64(d, "stale_commands").unwrap_or(0);
        card(
            o,
            "Rejected commands",
            &r.to_string(),
            if r == 0 { "ok" } else { "warn" },
            &format!("{stale} stale"),
        );
    }
    o.push_str("</div></header>");
}

/// Everything the reader must know before trusting the figures.
pub(super) fn notes(o: &mut String, d: &RunData, c: &Ctx) {
    let Ctx { rec, ticks, .. } = *c;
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
}
