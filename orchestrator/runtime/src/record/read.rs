//! Reading `recording.mcap` back, tolerant of files cut short (a run that was killed, a copy
//! that was truncated): the file is read linearly, each chunk is used only once it is complete
//! and its CRC checks, and reading stops at the first damaged or missing record. What was read
//! is reported in [`ReadStatus`].
use std::collections::BTreeMap;
use std::fs::File;
use std::io::{BufReader, Read};
use std::path::Path;

use mcap::records::Record;
use mcap::sans_io::{LinearReadEvent, LinearReader, LinearReaderOptions};
use serde::{Deserialize, Serialize};
use swarm_world::protocol::report::TickRecord;
use swarm_world::scenario::Scenario;

use super::{RecordError, METADATA_RUN, METADATA_SCENARIO, TOPIC_EVENTS, TOPIC_TICK};

/// Largest record (or decompressed chunk) the reader accepts.
const MAX_RECORD_BYTES: usize = 1 << 30;

/// How far a read got.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct ReadStatus {
    /// Messages read (all topics).
    pub messages: u64,
    /// `/world/tick` messages read.
    pub ticks: u64,
    /// Complete chunks read.
    pub chunks: u64,
    /// The data section ended properly (the recorder was finished); false for a cut file.
    pub complete: bool,
    /// What stopped the read before the end, if anything.
    pub stopped_by: Option<String>,
    /// Messages per topic.
    pub topic_counts: BTreeMap<String, u64>,
    /// The MCAP metadata records (name → key → value).
    pub metadata: BTreeMap<String, BTreeMap<String, String>>,
    /// The file's size, bytes.
    pub file_bytes: u64,
}

impl ReadStatus {
    /// The run id from the run metadata.
    pub fn run_id(&self) -> Option<&str> {
        self.metadata
            .get(METADATA_RUN)
            .and_then(|m| m.get("run_id"))
            .map(String::as_str)
    }

    /// The resolved scenario stored in the recording's metadata.
    pub fn scenario(&self) -> Option<Scenario> {
        let json = self.metadata.get(METADATA_SCENARIO)?.get("json")?;
        serde_json::from_str(json).ok()
    }

    /// A metadata value of the run record.
    pub fn run_value(&self, key: &str) -> Option<&str> {
        self.metadata
            .get(METADATA_RUN)
            .and_then(|m| m.get(key))
            .map(String::as_str)
    }
}

/// One message as read from the file.
#[derive(Debug, Clone, Copy)]
pub struct RawMessage<'a> {
    pub topic: &'a str,
    /// Log time (simulated time), ns.
    pub log_time_ns: u64,
    /// The JSON bytes.
    pub data: &'a [u8],
}

/// A message of `/world/events`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RecordedEvent {
    pub tick: u64,
    /// Simulated time, seconds.
    pub sim_time_s: f64,
    /// `world` or `orchestrator`.
    pub source: String,
    /// Kind (`separation_loss`, `arrived`, `agent_lost`, a fault name, ...).
    pub kind: String,
    /// Details.
    pub payload: serde_json::Value,
}

/// A recording read into memory: every tick and every event.
#[derive(Debug, Clone, Default)]
pub struct Recording {
    /// How far the read got (and the metadata).
    pub status: ReadStatus,
    /// Every `/world/tick`, in file order.
    pub ticks: Vec<TickRecord>,
    /// Every `/world/events` message, in file order.
    pub events: Vec<RecordedEvent>,
}

/// Reads every message of `path` in file order, calling `on_message` for each; stops quietly
/// at the first damaged record or the end of a cut file (see [`ReadStatus::stopped_by`]).
/// Errors: the file cannot be opened, is not an MCAP file, or `on_message` failed.
pub fn scan_recording(
    path: &Path,
    on_message: impl FnMut(&RawMessage<'_>) -> Result<(), RecordError>,
) -> Result<ReadStatus, RecordError> {
    scan(path, false, on_message)
}

/// Reads only the metadata records at the front of a recording (run id, scenario), stopping
/// at the first chunk.
pub fn scan_metadata(path: &Path) -> Result<ReadStatus, RecordError> {
    scan(path, true, |_| Ok(()))
}

fn scan(
    path: &Path,
    metadata_only: bool,
    mut on_message: impl FnMut(&RawMessage<'_>) -> Result<(), RecordError>,
) -> Result<ReadStatus, RecordError> {
    let io = |source| RecordError::Io {
        path: path.to_owned(),
        source,
    };
    let file = File::open(path).map_err(io)?;
    let file_bytes = file.metadata().map_err(io)?.len();
    let mut input = BufReader::with_capacity(1 << 20, file);
    let mut reader = LinearReader::new_with_options(
        LinearReaderOptions::default()
            .with_skip_end_magic(true)
            .with_prevalidate_chunk_crcs(true)
            // Bounds what a garbage length (the placeholder of a chunk that was never closed)
            // can make the reader allocate; a real chunk is a few hundred KiB.
            .with_record_length_limit(
                MAX_RECORD_BYTES.max(file_bytes.min(usize::MAX as u64) as usize),
            ),
    );
    let mut status = ReadStatus {
        file_bytes,
        ..ReadStatus::default()
    };
    let mut topics: BTreeMap<u16, String> = BTreeMap::new();
    let mut records = 0u64;
    let mut in_chunk = false;
    while let Some(event) = reader.next_event() {
        let event = match event {
            Ok(e) => e,
            Err(e) => {
                if records == 0 {
                    return Err(RecordError::Invalid {
                        path: path.to_owned(),
                        detail: format!("not a readable MCAP file ({e})"),
                    });
                }
                status.stopped_by = Some(e.to_string());
                break;
            }
        };
        match event {
            LinearReadEvent::ReadRequest(need) => {
                let buf = reader.insert(need);
                let n = read_some(&mut input, buf).map_err(io)?;
                reader.notify_read(n);
            }
            LinearReadEvent::Record { data, opcode } => {
                records += 1;
                let record = match mcap::parse_record(opcode, data) {
                    Ok(r) => r,
                    Err(e) => {
                        status.stopped_by = Some(e.to_string());
                        break;
                    }
                };
                match record {
                    Record::Header(_) => {}
                    Record::Metadata(m) => {
                        status.metadata.insert(m.name, m.metadata);
                    }
                    Record::Schema { .. } | Record::Channel(_) | Record::Message { .. }
                        if metadata_only =>
                    {
                        break;
                    }
                    Record::Channel(c) => {
                        in_chunk = true;
                        topics.insert(c.id, c.topic);
                    }
                    Record::Schema { .. } => in_chunk = true,
                    Record::Message { header, data } => {
                        in_chunk = true;
                        let Some(topic) = topics.get(&header.channel_id) else {
                            status.stopped_by =
                                Some(format!("message on unknown channel {}", header.channel_id));
                            break;
                        };
                        status.messages += 1;
                        *status.topic_counts.entry(topic.clone()).or_insert(0) += 1;
                        if topic == TOPIC_TICK {
                            status.ticks += 1;
                        }
                        on_message(&RawMessage {
                            topic,
                            log_time_ns: header.log_time,
                            data: &data,
                        })?;
                    }
                    // Message indexes follow each chunk: the chunk before was complete.
                    Record::MessageIndex(_) if in_chunk => {
                        status.chunks += 1;
                        in_chunk = false;
                    }
                    Record::DataEnd(_) => {
                        if in_chunk {
                            status.chunks += 1;
                        }
                        status.complete = true;
                        break;
                    }
                    _ => {}
                }
            }
        }
    }
    if !status.complete && status.stopped_by.is_none() && !metadata_only {
        status.stopped_by = Some("the file ends before its data section does".into());
    }
    Ok(status)
}

/// Fills as much of `buf` as the input has (0 only at end of file).
fn read_some(input: &mut impl Read, buf: &mut [u8]) -> std::io::Result<usize> {
    let mut filled = 0;
    while filled < buf.len() {
        match input.read(&mut buf[filled..]) {
            Ok(0) => break,
            Ok(n) => filled += n,
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
            Err(e) => return Err(e),
        }
    }
    Ok(filled)
}

fn decode<T: serde::de::DeserializeOwned>(
    path: &Path,
    msg: &RawMessage<'_>,
) -> Result<T, RecordError> {
    super::json::from_slice(msg.data).map_err(|source| RecordError::Json {
        path: path.to_owned(),
        topic: msg.topic.to_owned(),
        source,
    })
}

/// Reads only `/world/tick`, calling `on_tick` for each tick in order (constant memory).
pub fn read_ticks(
    path: &Path,
    mut on_tick: impl FnMut(TickRecord) -> Result<(), RecordError>,
) -> Result<ReadStatus, RecordError> {
    scan_recording(path, |msg| {
        if msg.topic == TOPIC_TICK {
            on_tick(decode(path, msg)?)?;
        }
        Ok(())
    })
}

/// Reads every tick and every event into memory.
pub fn read_recording(path: &Path) -> Result<Recording, RecordError> {
    let mut ticks = Vec::new();
    let mut events = Vec::new();
    let status = scan_recording(path, |msg| {
        if msg.topic == TOPIC_TICK {
            ticks.push(decode(path, msg)?);
        } else if msg.topic == TOPIC_EVENTS {
            events.push(decode(path, msg)?);
        }
        Ok(())
    })?;
    Ok(Recording {
        status,
        ticks,
        events,
    })
}
