//! What the engine does with the bends a command reports: checks them, records them and feeds
//! them to the safety monitor (Section VI on the first legs, and the tightened k-bend
//! condition on the second bends). The bends are a report: the world never flies them.
use nalgebra::Vector3;

use super::{Engine, Rejection};
use crate::monitor::{self, kbend, Leg, MonitorScratch};
use crate::protocol::{Command, CommandRecord, Event, MAX_LATER_BENDS};

/// Why a command's reported bends are refused (the command is dropped, like a non-finite
/// velocity: bends the monitor cannot use mean the agent is broken).
pub(super) fn check_bends(c: &Command) -> Result<(), Rejection> {
    if c.bend_count as usize > MAX_LATER_BENDS + 1 {
        return Err(Rejection::TooManyBends);
    }
    let finite = c.bend_m.iter().all(|x| x.is_finite())
        && c.later_bends().iter().flatten().all(|x| x.is_finite());
    if finite {
        Ok(())
    } else {
        Err(Rejection::NonFiniteBend)
    }
}

/// The part of `c` the record keeps (a non-finite α or slack is recorded as 0).
pub(super) fn command_record(c: &Command) -> CommandRecord {
    CommandRecord {
        velocity_mps: c.velocity_mps,
        bend_m: c.bend_m,
        status: c.status,
        alpha_mps: if c.alpha_mps.is_finite() {
            c.alpha_mps
        } else {
            0.0
        },
        slack: if c.slack.is_finite() { c.slack } else { 0.0 },
        later_bends_m: c.later_bends_m,
        bend_count: c.bend_count,
    }
}

/// The monitor's buffers, kept across ticks.
#[derive(Debug, Clone, Default)]
pub(super) struct WatchScratch {
    section_vi: MonitorScratch,
    tighten: kbend::TightenScratch,
    /// The monitor's events of the last tick (appended after the step's events).
    pub(super) events: Vec<Event>,
}

impl WatchScratch {
    pub(super) fn with_capacity(drones: usize) -> Self {
        WatchScratch {
            section_vi: MonitorScratch::with_capacity(drones),
            tighten: kbend::TightenScratch::default(),
            events: Vec::new(),
        }
    }
}

impl Engine {
    /// The commands flying drones sent this tick whose bends pass [`check_bends`].
    fn reported<'c>(
        &'c self,
        commands: &'c [Option<Command>],
    ) -> impl Iterator<Item = (usize, &'c Command)> + 'c {
        (0..self.drones())
            .filter(|&i| self.expects_command(i))
            .filter_map(move |i| {
                let c = commands.get(i)?.as_ref()?;
                (c.drone as usize == i && check_bends(c).is_ok()).then_some((i, c))
            })
    }

    /// Runs the monitor on this tick's legs (positions at the start of the tick, the bends
    /// just reported) and leaves its events in `scratch.events`: Section VI violations,
    /// then the pairs that hold Section VI but violate the tightened condition. Its results
    /// go to the record only, never to an agent.
    pub(super) fn watch(&self, commands: &[Option<Command>], scratch: &mut WatchScratch) {
        let events = &mut scratch.events;
        events.clear();
        let legs = self.reported(commands).map(|(i, c)| Leg {
            drone: i as u32,
            from_m: self.state.positions_m[i],
            bend_m: Vector3::from(c.bend_m),
        });
        let r_min_m = self.scenario.r_min_m;
        let vi = monitor::check_with(&self.field, r_min_m, legs, &mut scratch.section_vi);
        events.extend(vi.violations.iter().map(|w| Event::ConditionViolation {
            a: w.a,
            b: w.b,
            a_sees_b: w.a_sees_b,
            b_sees_a: w.b_sees_a,
            legs_distance_m: w.legs_distance_m,
        }));
        let second = self.reported(commands).filter_map(|(i, c)| {
            let s2 = c.later_bends().first()?;
            Some((i as u32, Vector3::from(*s2)))
        });
        let tightened = kbend::tighten(
            &self.field,
            r_min_m,
            &scratch.section_vi,
            second,
            &mut scratch.tighten,
        );
        let section_vi = &scratch.section_vi.result().violations;
        events.extend(
            tightened
                .iter()
                .filter(|t| {
                    section_vi
                        .binary_search_by_key(&(t.a, t.b), |v| (v.a, v.b))
                        .is_err()
                })
                .map(|t| Event::TightenedViolation {
                    a: t.a,
                    b: t.b,
                    a_sees_b: t.a_sees_b,
                    b_sees_a: t.b_sees_a,
                    legs_distance_m: t.legs_distance_m,
                }),
        );
    }
}
