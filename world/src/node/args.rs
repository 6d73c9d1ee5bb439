//! `swarm world`'s arguments, as the orchestrator sends them on the world's stdin.
use std::path::PathBuf;

use super::WorldError;

/// Arguments of `swarm world`: sent by the orchestrator as one JSON line on the world's
/// stdin after its token ([`WorldArgs::to_line`], [`WorldArgs::from_line`]), never on
/// its command line, which every process of the host can read.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WorldArgs {
    /// Run id (iceoryx2 prefix and root path).
    pub run_id: String,
    /// Run folder; `scenario.toml` in it is the resolved scenario.
    pub run_dir: PathBuf,
    /// Record every drone's sensed neighbours in the tick records.
    pub record_frames: bool,
    /// How long to wait for all agents to attach, seconds.
    pub connect_timeout_s: f64,
    /// Resume from this checkpoint file (a world restarted after its death).
    pub resume: Option<PathBuf>,
    /// Sensor fault bursts (`noise:0.05@100..200`, `dropout:P`, `delay:TICKS` as parsed
    /// by the orchestrator's fault plan).
    pub sensor_faults: Vec<crate::sensing::SensorFault>,
    /// Realtime mode: tick at this rate (Hz) on an absolute schedule instead of lockstep.
    pub realtime_hz: Option<f64>,
    /// Paced: before every tick, report a barrier and wait for the orchestrator's go, so
    /// process faults (kills, stalls, restarts) land exactly between two ticks.
    pub paced: bool,
    /// This incarnation's session token (its own stdin line): every report carries it, and
    /// only control messages carrying it are obeyed.
    #[serde(skip)]
    pub token: crate::session::Token,
    /// Drones whose agents attach from another host through a link (`node/remote.rs`).
    pub remote_drones: Vec<u32>,
    /// The local agents run in a mount namespace whose `/dev/shm` is their drone's folder
    /// (`protocol::DroneLayout`); remote drones' links are never confined.
    pub confined: bool,
}

impl WorldArgs {
    /// The stdin line the orchestrator writes (without the token, which has its own line).
    pub fn to_line(&self) -> String {
        serde_json::to_string(self).expect("world arguments are plain data")
    }

    /// The arguments from their stdin line, with this incarnation's `token`.
    pub fn from_line(line: &str, token: crate::session::Token) -> Result<Self, WorldError> {
        let args: WorldArgs =
            serde_json::from_str(line.trim()).map_err(|e| WorldError::BadArgs {
                detail: e.to_string(),
            })?;
        Ok(WorldArgs { token, ..args })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_arguments_line_round_trips_and_a_bad_one_is_refused() {
        let args = WorldArgs {
            run_id: "R1".into(),
            run_dir: "/runs/R1".into(),
            record_frames: true,
            connect_timeout_s: 31.5,
            resume: Some("/runs/R1/checkpoint.bin".into()),
            sensor_faults: vec![crate::sensing::SensorFault::parse("noise:0.05@10..20")
                .expect("valid")
                .expect("a sensor fault")],
            realtime_hz: Some(20.0),
            paced: true,
            token: [1, 2],
            remote_drones: vec![3, 4],
            confined: true,
        };
        let line = args.to_line();
        assert!(!line.contains('\n'), "one line: {line}");
        let back = WorldArgs::from_line(&line, [7, 8]).expect("parses");
        assert_eq!(back.token, [7, 8], "the token comes from its own line");
        assert_eq!(back.to_line(), line);
        assert_eq!(back.sensor_faults, args.sensor_faults);
        let e = WorldArgs::from_line("--run R1", [7, 8]).expect_err("not JSON");
        assert!(
            e.to_string().starts_with("bad world arguments on stdin"),
            "{e}"
        );
        let e = WorldArgs::from_line(&line.replace("\"paced\"", "\"pacd\""), [7, 8])
            .expect_err("unknown field");
        assert!(e.to_string().contains("pacd"), "{e}");
    }
}
