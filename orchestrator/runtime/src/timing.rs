//! One drone's per-tick timestamps → latency stages: the one definition that the recorder
//! (`/timing`), the metrics (`latency_us`), the report and `ticks.csv` share, so their
//! figures cannot disagree.

/// Names of the stages [`stages_ns`] returns, in order.
pub const STAGES: [&str; 4] = ["transport_out", "compute", "transport_back", "round_trip"];

/// The stages of one drone's timestamps `[world send, agent receive, agent done, world
/// receive]` (monotonic ns): transport out, compute, transport back, round trip.
///
/// Multi-process stamps count only when all four are ordered (a drone without a command
/// this tick, or a clock step, gives none). An in-process run stamps only the compute
/// duration, in `timestamps_ns[2]`, with the two send/receive stamps 0. Anything else
/// (e.g. a receive stamp without a send) is not a measurement: every stage is `None`, never
/// a raw timestamp taken for a duration.
pub fn stages_ns(ts: &[u64; 4]) -> [Option<u64>; 4] {
    let [send, recv, done, back] = *ts;
    if send > 0 && recv >= send && done >= recv && back >= done {
        [
            Some(recv - send),
            Some(done - recv),
            Some(back - done),
            Some(back - send),
        ]
    } else if send == 0 && recv == 0 && done > 0 {
        [None, Some(done), None, None]
    } else {
        [None; 4]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ordered_in_process_and_unordered_stamps() {
        assert_eq!(
            stages_ns(&[100, 150, 400, 460]),
            [Some(50), Some(250), Some(60), Some(360)]
        );
        assert_eq!(stages_ns(&[0, 0, 700, 0]), [None, Some(700), None, None]);
        // A command that never came back, and a receive stamped before the send.
        assert_eq!(stages_ns(&[100, 150, 400, 0]), [None; 4]);
        assert_eq!(stages_ns(&[500, 150, 400, 460]), [None; 4]);
        assert_eq!(stages_ns(&[0; 4]), [None; 4]);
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
