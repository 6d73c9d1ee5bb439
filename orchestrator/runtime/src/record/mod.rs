//! `recording.mcap`: the run's recording, written incrementally while the run flies.
//!
//! Topics (all `json` messages with `jsonschema` schemas registered in the file; log time =
//! the run's wall-clock start (Unix ns, metadata `start_unix_ns`) + simulated time, so a
//! viewer shows the date of the run, not 1970, and messages stay spaced by simulated time):
//!
//! | topic | schema | per tick |
//! |---|---|---|
//! | `/world/tick` | `swarm.TickRecord` | 1: the whole [`TickRecord`]; replay reconstructs from this |
//! | `/drone/<i>/sense` | `swarm.SenseFrame` | 1 per drone (if per-drone topics are on) |
//! | `/drone/<i>/command` | `swarm.Command` | 1 per drone (if per-drone topics are on) |
//! | `/world/events` | `swarm.Event` | 1 per world event; orchestrator events in between |
//! | `/timing` | `swarm.Timing` | 1 |
//! | `/scene` | `foxglove.SceneUpdate` | 1 (if the scene is on) |
//! | `/tf` | `foxglove.FrameTransforms` | 1 (if the scene is on): frame `drone/<i>` per drone in `world`, so a viewer can follow one drone |
//!
//! The file is written in zstd chunks that close at tick boundaries, after at most
//! [`CHUNK_TARGET_BYTES`] of messages or [`CHUNK_MAX_TICKS`] ticks, and every closed chunk is
//! handed to the OS at once: a run killed mid-way leaves a file readable (by
//! [`read_recording`], or `mcap recover`) up to its last closed chunk. [`Recorder::finish`]
//! writes the summary section (statistics, chunk indexes).
pub mod json;
mod read;
mod scene;
pub mod schemas;

use std::collections::BTreeMap;
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use mcap::records::{MessageHeader, Metadata};
use mcap::{Compression, WriteOptions, Writer};
use serde::Serialize;
use swarm_world::protocol::report::TickRecord;
use swarm_world::protocol::status_name;
use swarm_world::scenario::Scenario;

pub use read::{
    read_recording, read_ticks, scan_metadata, scan_recording, RawMessage, ReadStatus,
    RecordedEvent, Recording,
};
pub use scene::FRAME_ID;

/// File name of the recording inside a run folder.
pub const RECORDING_FILE: &str = "recording.mcap";
/// The whole world record of each tick.
pub const TOPIC_TICK: &str = "/world/tick";
/// World and orchestrator events.
pub const TOPIC_EVENTS: &str = "/world/events";
/// Per-tick timing.
pub const TOPIC_TIMING: &str = "/timing";
/// The Foxglove 3-D scene.
pub const TOPIC_SCENE: &str = "/scene";
/// Per-drone frames (`foxglove.FrameTransforms`, with the scene).
pub const TOPIC_TF: &str = "/tf";
/// Name of the MCAP metadata record that describes the run.
pub const METADATA_RUN: &str = "silent-swarm";
/// Name of the MCAP metadata record that holds the resolved scenario (key `json`).
pub const METADATA_SCENARIO: &str = "scenario";
/// Version of the recording layout (topics and message fields), in the run metadata.
pub const FORMAT_VERSION: u32 = 1;

/// A chunk closes (at the end of a tick) once it holds this many bytes of messages.
pub const CHUNK_TARGET_BYTES: usize = 256 * 1024;
/// A chunk closes after this many ticks even if it is small, bounding what a kill can lose.
pub const CHUNK_MAX_TICKS: u64 = 32;

/// The topic of drone `i`'s sense frames.
pub fn sense_topic(i: usize) -> String {
    format!("/drone/{i}/sense")
}

/// The topic of drone `i`'s commands.
pub fn command_topic(i: usize) -> String {
    format!("/drone/{i}/command")
}

/// What the recorder writes besides `/world/tick`, `/world/events` and `/timing`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RecorderOptions {
    /// `/drone/<i>/sense` and `/drone/<i>/command` (2 messages per drone per tick), and the
    /// per-drone array of `/timing`.
    pub per_drone_topics: bool,
    /// The Foxglove scene on `/scene`.
    pub scene: bool,
}

impl Default for RecorderOptions {
    fn default() -> Self {
        RecorderOptions {
            per_drone_topics: true,
            scene: true,
        }
    }
}

impl RecorderOptions {
    /// Everything up to 256 drones; no per-drone topics above that, no scene above 1024.
    pub fn for_swarm(drones: usize) -> Self {
        RecorderOptions {
            per_drone_topics: drones <= 256,
            scene: drones <= 1024,
        }
    }
}

/// Why a recording could not be written or read.
#[derive(Debug, thiserror::Error)]
pub enum RecordError {
    /// File system error.
    #[error("recording {}: {source}", path.display())]
    Io {
        /// The recording.
        path: PathBuf,
        /// The error.
        #[source]
        source: std::io::Error,
    },
    /// MCAP writer or reader error.
    #[error("recording {}: MCAP: {source}", path.display())]
    Mcap {
        /// The recording.
        path: PathBuf,
        /// The error.
        #[source]
        source: mcap::McapError,
    },
    /// A message could not be encoded or decoded.
    #[error("recording {}: JSON on {topic}: {source}", path.display())]
    Json {
        /// The recording.
        path: PathBuf,
        topic: String,
        /// The error.
        #[source]
        source: serde_json::Error,
    },
    /// The file is not a Silent Swarm recording (or not an MCAP file at all).
    #[error("recording {}: {detail}", path.display())]
    Invalid {
        /// The recording.
        path: PathBuf,
        /// What is wrong.
        detail: String,
    },
}

struct Channels {
    tick: u16,
    events: u16,
    timing: u16,
    scene: Option<u16>,
    tf: Option<u16>,
    sense: Vec<u16>,
    command: Vec<u16>,
}

/// Writes `recording.mcap` incrementally. Create it before the first tick, feed it every
/// [`TickRecord`] in order, then [`finish`](Recorder::finish) it.
pub struct Recorder {
    path: PathBuf,
    writer: Writer<BufWriter<File>>,
    channels: Channels,
    /// Next sequence number per channel id.
    sequences: Vec<u32>,
    options: RecorderOptions,
    scene: Option<scene::SceneBuilder>,
    buf: Vec<u8>,
    chunk_bytes: usize,
    chunk_ticks: u64,
    ticks: u64,
    last_tick: Option<u64>,
    skipped: u64,
    last_log_time_ns: u64,
    /// Wall-clock start of the run, Unix ns: the origin of every log time.
    start_unix_ns: u64,
}

/// Simulated seconds to MCAP log time (ns); negative or non-finite times map to 0.
pub fn sim_time_ns(sim_time_s: f64) -> u64 {
    if sim_time_s.is_finite() && sim_time_s > 0.0 {
        (sim_time_s * 1e9).round() as u64
    } else {
        0
    }
}

#[derive(Serialize)]
struct Neighbour {
    id: u32,
    relative_m: [f64; 3],
    distance_m: f64,
}

#[derive(Serialize)]
struct SenseMsg<'a> {
    tick: u64,
    sim_time_s: f64,
    drone: usize,
    status: &'static str,
    position_m: &'a [f64; 3],
    sensed: u32,
    neighbours: Vec<Neighbour>,
}

#[derive(Serialize)]
struct CommandMsg<'a> {
    tick: u64,
    sim_time_s: f64,
    drone: usize,
    status: &'static str,
    received: bool,
    flown_velocity_mps: &'a [f64; 3],
    speed_mps: f64,
    command: Option<&'a swarm_world::protocol::report::CommandRecord>,
}

#[derive(Serialize)]
struct EventMsg<'a> {
    tick: u64,
    sim_time_s: f64,
    source: &'static str,
    kind: &'a str,
    payload: &'a serde_json::Value,
}

#[derive(Serialize)]
struct DroneTiming {
    drone: usize,
    world_send_ns: u64,
    agent_recv_ns: u64,
    agent_done_ns: u64,
    world_recv_ns: u64,
    transport_out_ns: Option<u64>,
    compute_ns: Option<u64>,
    transport_back_ns: Option<u64>,
    round_trip_ns: Option<u64>,
}

#[derive(Serialize)]
struct TimingMsg {
    tick: u64,
    sim_time_s: f64,
    world_step_ns: u64,
    makespan_ns: u64,
    max_transport_out_ns: Option<u64>,
    max_compute_ns: Option<u64>,
    max_transport_back_ns: Option<u64>,
    max_round_trip_ns: Option<u64>,
    drones: Vec<DroneTiming>,
}

pub use crate::metrics::timing::{stages_ns, DroneStagesNs, Stage};

fn max_opt(a: Option<u64>, b: Option<u64>) -> Option<u64> {
    match (a, b) {
        (Some(x), Some(y)) => Some(x.max(y)),
        (x, None) => x,
        (None, y) => y,
    }
}

impl Recorder {
    /// Creates `path` with every topic of the default [`RecorderOptions`].
    pub fn create(path: &Path, scenario: &Scenario, run_id: &str) -> Result<Recorder, RecordError> {
        Self::create_with_options(path, scenario, run_id, RecorderOptions::default())
    }

    /// Creates `path`, registers the schemas and channels, writes the run metadata and
    /// flushes, so even a run killed before its first tick leaves a readable file.
    pub fn create_with_options(
        path: &Path,
        scenario: &Scenario,
        run_id: &str,
        options: RecorderOptions,
    ) -> Result<Recorder, RecordError> {
        let io = |source| RecordError::Io {
            path: path.to_owned(),
            source,
        };
        let mc = |source| RecordError::Mcap {
            path: path.to_owned(),
            source,
        };
        let file = File::create(path).map_err(io)?;
        let write_options = WriteOptions::new()
            .compression(Some(Compression::Zstd))
            .compression_threads(0)
            .compression_level(1)
            .chunk_size(None)
            .library(format!("silent-swarm {}", env!("CARGO_PKG_VERSION")));
        let mut writer = write_options
            .create(BufWriter::with_capacity(256 * 1024, file))
            .map_err(mc)?;

        let drones = scenario.drones();
        let mut run = BTreeMap::new();
        run.insert("run_id".to_string(), run_id.to_string());
        run.insert("scenario".to_string(), scenario.name.clone());
        run.insert("drones".to_string(), drones.to_string());
        run.insert("r_min_m".to_string(), scenario.r_min_m.to_string());
        run.insert("dt_s".to_string(), scenario.dt_s.to_string());
        run.insert("seed".to_string(), scenario.seed.to_string());
        run.insert("format_version".to_string(), FORMAT_VERSION.to_string());
        run.insert(
            "per_drone_topics".to_string(),
            options.per_drone_topics.to_string(),
        );
        run.insert("scene".to_string(), options.scene.to_string());
        run.insert("frame_id".to_string(), FRAME_ID.to_string());
        let start_unix_ns = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| d.as_nanos() as u64);
        run.insert("start_unix_ns".to_string(), start_unix_ns.to_string());
        writer
            .write_metadata(&Metadata {
                name: METADATA_RUN.into(),
                metadata: run,
            })
            .map_err(mc)?;
        let scenario_json =
            serde_json::to_string(scenario).map_err(|source| RecordError::Json {
                path: path.to_owned(),
                topic: "metadata scenario".into(),
                source,
            })?;
        writer
            .write_metadata(&Metadata {
                name: METADATA_SCENARIO.into(),
                metadata: BTreeMap::from([("json".to_string(), scenario_json)]),
            })
            .map_err(mc)?;

        let mut add = |name: &str, schema: serde_json::Value| -> Result<u16, RecordError> {
            let data = serde_json::to_vec(&schema).expect("schema serialises");
            writer.add_schema(name, "jsonschema", &data).map_err(mc)
        };
        let s_tick = add("swarm.TickRecord", schemas::tick_record())?;
        let s_event = add("swarm.Event", schemas::event())?;
        let s_timing = add("swarm.Timing", schemas::timing())?;
        let (s_scene, s_tf) = if options.scene {
            (
                Some(add("foxglove.SceneUpdate", schemas::scene_update())?),
                Some(add(
                    "foxglove.FrameTransforms",
                    schemas::frame_transforms(),
                )?),
            )
        } else {
            (None, None)
        };
        let (s_sense, s_command) = if options.per_drone_topics {
            (
                add("swarm.SenseFrame", schemas::sense())?,
                add("swarm.Command", schemas::command())?,
            )
        } else {
            (0, 0)
        };
        let no_meta = BTreeMap::new();
        let mut chan = |schema: u16, topic: &str| -> Result<u16, RecordError> {
            writer
                .add_channel(schema, topic, "json", &no_meta)
                .map_err(mc)
        };
        let tick = chan(s_tick, TOPIC_TICK)?;
        let events = chan(s_event, TOPIC_EVENTS)?;
        let timing = chan(s_timing, TOPIC_TIMING)?;
        let scene_ch = match s_scene {
            Some(s) => Some(chan(s, TOPIC_SCENE)?),
            None => None,
        };
        let tf_ch = match s_tf {
            Some(s) => Some(chan(s, TOPIC_TF)?),
            None => None,
        };
        let mut sense = Vec::new();
        let mut command = Vec::new();
        if options.per_drone_topics {
            for i in 0..drones {
                sense.push(chan(s_sense, &sense_topic(i))?);
                command.push(chan(s_command, &command_topic(i))?);
            }
        }
        writer.flush().map_err(mc)?;
        let max_id = [
            tick,
            events,
            timing,
            scene_ch.unwrap_or(0),
            tf_ch.unwrap_or(0),
        ]
        .into_iter()
        .chain(sense.iter().copied())
        .chain(command.iter().copied())
        .max()
        .unwrap_or(0);
        Ok(Recorder {
            path: path.to_owned(),
            writer,
            channels: Channels {
                tick,
                events,
                timing,
                scene: scene_ch,
                tf: tf_ch,
                sense,
                command,
            },
            sequences: vec![0; max_id as usize + 1],
            options,
            scene: options.scene.then(|| scene::SceneBuilder::new(scenario)),
            buf: Vec::with_capacity(64 * 1024),
            chunk_bytes: 0,
            chunk_ticks: 0,
            ticks: 0,
            last_tick: None,
            skipped: 0,
            last_log_time_ns: 0,
            start_unix_ns,
        })
    }

    /// The file being written.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The options in force.
    pub fn options(&self) -> RecorderOptions {
        self.options
    }

    /// Ticks written so far.
    pub fn ticks_written(&self) -> u64 {
        self.ticks
    }

    fn mcap_err(&self, source: mcap::McapError) -> RecordError {
        RecordError::Mcap {
            path: self.path.clone(),
            source,
        }
    }

    fn json_err(&self, topic: &str, source: serde_json::Error) -> RecordError {
        RecordError::Json {
            path: self.path.clone(),
            topic: topic.into(),
            source,
        }
    }

    /// Writes `self.buf` on `channel`.
    fn emit(&mut self, channel: u16, log_time_ns: u64) -> Result<(), RecordError> {
        let seq = &mut self.sequences[channel as usize];
        let header = MessageHeader {
            channel_id: channel,
            sequence: *seq,
            log_time: log_time_ns,
            publish_time: log_time_ns,
        };
        *seq = seq.wrapping_add(1);
        self.chunk_bytes += self.buf.len() + 31;
        let buf = std::mem::take(&mut self.buf);
        let r = self.writer.write_to_known_channel(&header, &buf);
        self.buf = buf;
        r.map_err(|e| self.mcap_err(e))
    }

    fn encode<T: Serialize>(&mut self, topic: &str, value: &T) -> Result<(), RecordError> {
        self.buf.clear();
        serde_json::to_writer(&mut self.buf, value).map_err(|e| self.json_err(topic, e))
    }

    /// Ticks not written because they were not after the last one written (a world restarted
    /// from a checkpoint re-sends the ticks since the checkpoint).
    pub fn ticks_skipped(&self) -> u64 {
        self.skipped
    }

    /// Records one tick on every topic; closes the chunk when it is full. A tick that is not
    /// after the last one written is skipped (counted by [`Recorder::ticks_skipped`]), so the
    /// recording holds every tick once, in order.
    pub fn write_tick(&mut self, record: &TickRecord) -> Result<(), RecordError> {
        if self.last_tick.is_some_and(|last| record.tick <= last) {
            self.skipped += 1;
            return Ok(());
        }
        self.last_tick = Some(record.tick);
        let t = self
            .start_unix_ns
            .saturating_add(sim_time_ns(record.sim_time_s));
        self.last_log_time_ns = self.last_log_time_ns.max(t);

        self.encode(TOPIC_TICK, record)?;
        self.emit(self.channels.tick, t)?;

        for event in &record.events {
            let kind = event.kind();
            // Events are externally tagged ({"separation_loss": {fields}}): the payload is the
            // fields, the tag is the kind.
            let mut payload =
                serde_json::to_value(event).map_err(|e| self.json_err(TOPIC_EVENTS, e))?;
            if let Some(inner) = payload.as_object_mut().and_then(|m| m.remove(kind)) {
                payload = inner;
            }
            let msg = EventMsg {
                tick: record.tick,
                sim_time_s: record.sim_time_s,
                source: "world",
                kind,
                payload: &payload,
            };
            self.encode(TOPIC_EVENTS, &msg)?;
            self.emit(self.channels.events, t)?;
        }

        let per_drone = self.options.per_drone_topics;
        let mut timing = TimingMsg {
            tick: record.tick,
            sim_time_s: record.sim_time_s,
            world_step_ns: record.world_step_ns,
            makespan_ns: record.makespan_ns,
            max_transport_out_ns: None,
            max_compute_ns: None,
            max_transport_back_ns: None,
            max_round_trip_ns: None,
            drones: Vec::with_capacity(if per_drone { record.drones.len() } else { 0 }),
        };
        for (i, d) in record.drones.iter().enumerate() {
            let ts = &d.timestamps_ns;
            let st = stages_ns(ts);
            timing.max_transport_out_ns = max_opt(timing.max_transport_out_ns, st.transport_out);
            timing.max_compute_ns = max_opt(timing.max_compute_ns, st.compute);
            timing.max_transport_back_ns = max_opt(timing.max_transport_back_ns, st.transport_back);
            timing.max_round_trip_ns = max_opt(timing.max_round_trip_ns, st.round_trip);
            if per_drone {
                timing.drones.push(DroneTiming {
                    drone: i,
                    world_send_ns: ts[0],
                    agent_recv_ns: ts[1],
                    agent_done_ns: ts[2],
                    world_recv_ns: ts[3],
                    transport_out_ns: st.transport_out,
                    compute_ns: st.compute,
                    transport_back_ns: st.transport_back,
                    round_trip_ns: st.round_trip,
                });
            }
        }
        self.encode(TOPIC_TIMING, &timing)?;
        self.emit(self.channels.timing, t)?;

        if per_drone {
            for (i, d) in record.drones.iter().enumerate() {
                let (Some(&s_ch), Some(&c_ch)) =
                    (self.channels.sense.get(i), self.channels.command.get(i))
                else {
                    break; // more drones than the scenario declared: only /world/tick has them
                };
                let sense = SenseMsg {
                    tick: record.tick,
                    sim_time_s: record.sim_time_s,
                    drone: i,
                    status: status_name(d.status),
                    position_m: &d.position_m,
                    sensed: d.sensed,
                    neighbours: d
                        .neighbours
                        .iter()
                        .map(|(id, rel)| Neighbour {
                            id: *id,
                            relative_m: *rel,
                            distance_m: (rel[0] * rel[0] + rel[1] * rel[1] + rel[2] * rel[2])
                                .sqrt(),
                        })
                        .collect(),
                };
                self.encode(&sense_topic(i), &sense)?;
                self.emit(s_ch, t)?;
                let v = &d.velocity_mps;
                let cmd = CommandMsg {
                    tick: record.tick,
                    sim_time_s: record.sim_time_s,
                    drone: i,
                    status: status_name(d.status),
                    received: d.command.is_some(),
                    flown_velocity_mps: v,
                    speed_mps: (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt(),
                    command: d.command.as_ref(),
                };
                self.encode(&command_topic(i), &cmd)?;
                self.emit(c_ch, t)?;
            }
        }

        if let (Some(builder), Some(ch)) = (self.scene.as_mut(), self.channels.scene) {
            builder.write_tick(record, t, &mut self.buf);
            self.emit(ch, t)?;
        }
        if let Some(ch) = self.channels.tf {
            scene::write_transforms(record, t, &mut self.buf);
            self.emit(ch, t)?;
        }

        self.ticks += 1;
        self.chunk_ticks += 1;
        if self.chunk_bytes >= CHUNK_TARGET_BYTES || self.chunk_ticks >= CHUNK_MAX_TICKS {
            self.close_chunk()?;
        }
        Ok(())
    }

    /// Records an orchestrator-side event (a fault, a latency summary, ...) on `/world/events`
    /// with `source: "orchestrator"`.
    pub fn write_event(
        &mut self,
        tick: u64,
        sim_time_s: f64,
        kind: &str,
        payload: &serde_json::Value,
    ) -> Result<(), RecordError> {
        let t = self.start_unix_ns.saturating_add(sim_time_ns(sim_time_s));
        let msg = EventMsg {
            tick,
            sim_time_s,
            source: "orchestrator",
            kind,
            payload,
        };
        self.encode(TOPIC_EVENTS, &msg)?;
        self.emit(self.channels.events, t)
    }

    /// Closes the current chunk and hands it to the OS (a kill after this loses nothing
    /// written so far).
    pub fn close_chunk(&mut self) -> Result<(), RecordError> {
        self.writer.flush().map_err(|e| self.mcap_err(e))?;
        self.chunk_bytes = 0;
        self.chunk_ticks = 0;
        Ok(())
    }

    /// Closes the last chunk and writes the summary section.
    pub fn finish(mut self) -> Result<(), RecordError> {
        self.writer.finish().map_err(|e| self.mcap_err(e))?;
        let path = self.path.clone();
        let mut inner = self.writer.into_inner();
        inner
            .flush()
            .map_err(|source| RecordError::Io { path, source })
    }
}

// The synthetic runs: for this crate's tests and, with feature test-support, for swarm-lab's
// report and replay tests (the recorder bench includes the file by path).
#[cfg(any(test, feature = "test-support"))]
pub mod synthetic;
#[cfg(any(test, feature = "test-support"))]
#[cfg_attr(not(test), allow(dead_code, unused_imports))]
pub mod tests;
