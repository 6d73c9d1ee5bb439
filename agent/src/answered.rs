//! The commands an agent already sent, by tick, so that a world restarted from a checkpoint
//! gets the same answers for the ticks it sends again (the policy sees every tick once).
//!
//! A fixed ring: slot `tick % capacity`, reserved when the agent starts (up to
//! [`RESERVED_SLOTS`]; a larger ring grows while its first lap fills, then never again), so
//! the per-tick frame → command path allocates nothing. Guaranteed: the command of every tick
//! within `window` ticks of the newest one answered is found. Not kept: anything older (a
//! slot is overwritten by the tick `capacity` later), which the world never re-sends since it
//! restarts from a checkpoint at most `window` ticks back.
use swarm_protocol::Command;

/// Slots reserved up front (~400 KB); a ring larger than this grows on its first lap.
pub const RESERVED_SLOTS: usize = 4096;

/// The ring of answered commands.
#[derive(Debug, Clone)]
pub struct Answered {
    capacity: u64,
    /// Slot `tick % capacity`; shorter than `capacity` until the first lap is done.
    slots: Vec<Option<Command>>,
}

impl Answered {
    /// Room for `window + 1` consecutive ticks, but never more slots than the run has ticks
    /// (`max_ticks`), so a huge checkpoint interval does not reserve memory it cannot use.
    pub fn new(window: u64, max_ticks: u64) -> Answered {
        let capacity = window.saturating_add(1).min(max_ticks.max(1));
        Answered {
            capacity,
            slots: Vec::with_capacity((capacity as usize).min(RESERVED_SLOTS)),
        }
    }

    fn slot(&self, tick: u64) -> usize {
        (tick % self.capacity) as usize
    }

    /// The command sent for `tick`, if it is still kept.
    pub fn get(&self, tick: u64) -> Option<Command> {
        self.slots
            .get(self.slot(tick))
            .copied()
            .flatten()
            .filter(|c| c.tick == tick)
    }

    /// Keeps `command` as the answer to `command.tick`.
    pub fn insert(&mut self, command: Command) {
        let k = self.slot(command.tick);
        if k >= self.slots.len() {
            self.slots.resize(k + 1, None);
        }
        self.slots[k] = Some(command);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keeps_the_window_and_forgets_older_ticks() {
        let mut a = Answered::new(10, 1000);
        for t in 0..100 {
            a.insert(Command::zero(3, t));
        }
        for t in 89..100 {
            assert_eq!(
                a.get(t).map(|c| c.tick),
                Some(t),
                "tick {t} is in the window"
            );
        }
        assert_eq!(a.get(88), None, "overwritten by tick 99");
        assert_eq!(a.get(100), None, "never answered");
        // max_ticks bounds the ring; every tick of a short run is kept.
        let mut short = Answered::new(1 << 21, 5);
        (0..5).for_each(|t| short.insert(Command::zero(0, t)));
        assert!((0..5).all(|t| short.get(t).is_some()));
    }
}
