//! One drone's per-tick timestamps → latency stages: the one definition that the recorder
//! (`/timing`), the metrics (`latency_us`), the report and `ticks.csv` share, so their
//! figures cannot disagree.

/// A latency stage of a tick.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Stage {
    /// World sends the frame → the agent has it.
    TransportOut,
    /// The agent computes its command.
    Compute,
    /// The agent sends the command → the world has it.
    TransportBack,
    /// World send → world receive, one drone.
    RoundTrip,
    /// The world's integrate and checks.
    WorldStep,
    /// The whole tick: first frame out → last command in.
    Tick,
}

impl Stage {
    /// Every stage, in the pipeline's order, then the world's (the report's order).
    pub const ALL: [Stage; 6] = [
        Stage::TransportOut,
        Stage::Compute,
        Stage::TransportBack,
        Stage::RoundTrip,
        Stage::WorldStep,
        Stage::Tick,
    ];

    /// The stages `metrics.json`'s `latency_us` summarises over every drone (the round
    /// trip is summarised per drone only, in `latency_per_drone_us`).
    pub const RUN: [Stage; 5] = [
        Stage::TransportOut,
        Stage::Compute,
        Stage::TransportBack,
        Stage::WorldStep,
        Stage::Tick,
    ];

    /// Its key in `latency_us`, `/timing` and the report.
    pub fn name(self) -> &'static str {
        match self {
            Stage::TransportOut => "transport_out",
            Stage::Compute => "compute",
            Stage::TransportBack => "transport_back",
            Stage::RoundTrip => "round_trip",
            Stage::WorldStep => "world_step",
            Stage::Tick => "tick",
        }
    }

    /// The stage named `name`, if any.
    pub fn from_name(name: &str) -> Option<Stage> {
        Stage::ALL.into_iter().find(|s| s.name() == name)
    }
}

/// One drone's stages of one tick, ns (None: not measured).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct DroneStagesNs {
    /// [`Stage::TransportOut`].
    pub transport_out: Option<u64>,
    /// [`Stage::Compute`].
    pub compute: Option<u64>,
    /// [`Stage::TransportBack`].
    pub transport_back: Option<u64>,
    /// [`Stage::RoundTrip`].
    pub round_trip: Option<u64>,
}

impl DroneStagesNs {
    /// Stage `s` (None for the world's own stages).
    pub fn get(&self, s: Stage) -> Option<u64> {
        match s {
            Stage::TransportOut => self.transport_out,
            Stage::Compute => self.compute,
            Stage::TransportBack => self.transport_back,
            Stage::RoundTrip => self.round_trip,
            Stage::WorldStep | Stage::Tick => None,
        }
    }
}

/// The stages of one drone's timestamps `[world send, agent receive, agent done, world
/// receive]` (monotonic ns).
///
/// Multi-process stamps count only when all four are ordered (a drone without a command
/// this tick, or a clock step, gives none). An in-process run stamps only the compute
/// duration, in `timestamps_ns[2]`, with the two send/receive stamps 0. Anything else
/// (e.g. a receive stamp without a send) is not a measurement: every stage is `None`, never
/// a raw timestamp taken for a duration.
pub fn stages_ns(ts: &[u64; 4]) -> DroneStagesNs {
    let [send, recv, done, back] = *ts;
    if send > 0 && recv >= send && done >= recv && back >= done {
        DroneStagesNs {
            transport_out: Some(recv - send),
            compute: Some(done - recv),
            transport_back: Some(back - done),
            round_trip: Some(back - send),
        }
    } else if send == 0 && recv == 0 && done > 0 {
        DroneStagesNs {
            compute: Some(done),
            ..DroneStagesNs::default()
        }
    } else {
        DroneStagesNs::default()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ordered_in_process_and_unordered_stamps() {
        let all = |s: DroneStagesNs| Stage::ALL.map(|st| s.get(st));
        assert_eq!(
            all(stages_ns(&[100, 150, 400, 460])),
            [Some(50), Some(250), Some(60), Some(360), None, None]
        );
        assert_eq!(
            all(stages_ns(&[0, 0, 700, 0])),
            [None, Some(700), None, None, None, None]
        );
        // A command that never came back, and a receive stamped before the send.
        assert_eq!(stages_ns(&[100, 150, 400, 0]), DroneStagesNs::default());
        assert_eq!(stages_ns(&[500, 150, 400, 460]), DroneStagesNs::default());
        assert_eq!(stages_ns(&[0; 4]), DroneStagesNs::default());
        for s in Stage::ALL {
            assert_eq!(Stage::from_name(s.name()), Some(s));
        }
    }

    fn drone(timestamps_ns: [u64; 4]) -> swarm_world::protocol::DroneRecord {
        swarm_world::protocol::DroneRecord {
            position_m: [0.0; 3],
            velocity_mps: [0.0; 3],
            status: swarm_world::protocol::DRONE_FLYING,
            command: None,
            sensed: 0,
            neighbours: Vec::new(),
            timestamps_ns,
        }
    }

    /// `ticks.csv` once took the absolute `done` stamp of unordered multi-process stamps
    /// for a compute duration: a drone whose command never reached the world showed a
    /// compute time of the monotonic clock's value.
    #[test]
    fn ticks_csv_never_takes_a_timestamp_for_a_duration() {
        let dir = tempfile::tempdir().expect("tempdir");
        let path = dir.path().join("ticks.csv");
        let mut csv = crate::rundir::TicksCsv::create(&path).expect("create");
        let record = swarm_world::protocol::TickRecord {
            tick: 7,
            sim_time_s: 0.7,
            drones: vec![
                drone([1_000_000, 1_000_500, 1_002_500, 1_003_000]),
                drone([5_000_000, 5_000_500, 9_000_000_000, 0]),
            ],
            events: Vec::new(),
            world_step_ns: 0,
            makespan_ns: 3_000,
            min_separation_m: f64::INFINITY,
            min_obstacle_clearance_m: f64::INFINITY,
        };
        csv.row(&record).expect("row");
        csv.finish().expect("finish");
        let text = std::fs::read_to_string(&path).expect("read");
        let row: Vec<&str> = text.lines().nth(1).expect("row").split(',').collect();
        // tick, makespan, slowest drone, out max, compute max, back max, ...
        assert_eq!(row[..6], ["7", "3.0", "0", "0.5", "2.0", "0.5"], "{text}");
    }
}
