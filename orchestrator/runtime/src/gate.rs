//! The report gate: only reports carrying the current world incarnation's session token
//! reach the run. Any other sender on `world/report` is recorded once as an intruder and
//! never ends or shapes the run.
use std::collections::BTreeSet;

use swarm_world::protocol::{Event, TickReport, NO_DRONE};
use swarm_world::session::Token;

/// Foreign report senders seen so far, and their events not yet put in a tick record.
#[derive(Debug, Default)]
pub struct ReportGate {
    foreign: BTreeSet<String>,
    events: Vec<Event>,
}

impl ReportGate {
    /// True when `header` carries `token`. Otherwise the sender (`publisher`, its port id)
    /// is recorded once and the report must be dropped.
    pub fn admit(&mut self, header: &TickReport, publisher: String, token: Token) -> bool {
        if header.token == token {
            return true;
        }
        if self.foreign.insert(publisher.clone()) {
            let detail = format!(
                "a report (kind {}, tick {}) without the world's session token from publisher {publisher} was dropped",
                header.kind, header.tick
            );
            tracing::warn!("intruder: {detail}");
            self.events.push(Event::IntruderRefused {
                drone: NO_DRONE,
                detail,
            });
        }
        false
    }

    /// The events recorded since the last call.
    pub fn take_events(&mut self) -> Vec<Event> {
        std::mem::take(&mut self.events)
    }
}
