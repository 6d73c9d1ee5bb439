//! Foreign participants: each is recorded once per (who, where) as an
//! [`Event::IntruderRefused`] and one WARN line, never once per tick.
use std::collections::BTreeSet;

use crate::protocol::Event;

/// The intruders seen so far and the events not yet handed to the engine.
#[derive(Debug, Default)]
pub struct Intruders {
    seen: BTreeSet<String>,
    events: Vec<Event>,
}

impl Intruders {
    /// Records an intruder under `key` (who and where, e.g. node id and service) unless it
    /// was recorded before. True when it is new.
    pub fn record(&mut self, key: String, drone: u32, detail: String) -> bool {
        if !self.seen.insert(key) {
            return false;
        }
        tracing::warn!(drone, "intruder: {detail}");
        self.events.push(Event::IntruderRefused { drone, detail });
        true
    }

    /// The events recorded since the last call (for the next tick record).
    pub fn take_events(&mut self) -> Vec<Event> {
        std::mem::take(&mut self.events)
    }

    /// How many distinct intruders were recorded.
    pub fn count(&self) -> usize {
        self.seen.len()
    }
}
