//! Reading a recording back: every message in file order, the run's
//! metadata, and whether the file was finished. An unfinished file (the
//! daemon was killed) is read up to its last complete chunk.

use super::channels::{Event, PoseFrame, RawDatagram, Topic};
use super::writer::RUN_METADATA;
use super::RecordError;
use crate::config::LabConfig;
use mcap::records::Record;
use serde::de::DeserializeOwned;
use serde::Serialize;
use std::collections::{BTreeMap, HashMap};
use std::path::{Path, PathBuf};

/// One message of a recording.
#[derive(Debug, Clone, PartialEq)]
pub struct Recorded {
    /// Its channel's topic name.
    pub topic_name: String,
    /// The topic, if it is one this version writes.
    pub topic: Option<Topic>,
    /// MCAP log time, ns since the Unix epoch.
    pub log_time: u64,
    /// The JSON bytes.
    pub data: Vec<u8>,
}

/// A recording read into memory.
#[derive(Debug, Clone)]
pub struct Recording {
    /// The file.
    pub path: PathBuf,
    /// The `puzzleswarm.run` metadata (command, version, config, start).
    pub run: super::RunMetadata,
    /// Every message, in file order.
    pub messages: Vec<Recorded>,
    /// Why reading stopped before the file's end (an unfinished file), or
    /// `None` for a complete one.
    pub unfinished: Option<String>,
    /// Channel schemas by topic name: (schema name, encoding, data).
    schemas: HashMap<String, (String, String, Vec<u8>)>,
}

/// What `puzzleswarm info` prints.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Info {
    /// The file.
    pub path: PathBuf,
    /// The command that recorded it (`run`, `demo`, `record`).
    pub command: String,
    /// Whether the file was finished (not cut short by a crash).
    pub finished: bool,
    /// From the first to the last message, s.
    pub duration_s: f64,
    /// Robot names, from the frames.
    pub robots: Vec<String>,
    /// Messages in all.
    pub messages: usize,
    /// Raw mocap datagrams.
    pub datagrams: usize,
    /// Raw datagrams that are not well-formed for their protocol (Vicon:
    /// decodes; NatNet: a known message header).
    pub malformed_datagrams: usize,
    /// Decoded pose frames.
    pub frames: usize,
    /// Frames in which some robot was missing.
    pub incomplete_frames: usize,
    /// Mean frame rate, Hz.
    pub frame_rate_hz: f64,
    /// Controller ticks.
    pub ticks: usize,
    /// Rounds of commands sent.
    pub command_rounds: usize,
    /// Stages reached, in order.
    pub stages: Vec<String>,
    /// Events by kind.
    pub events: BTreeMap<String, usize>,
    /// Per topic: messages and bytes of JSON (before compression).
    pub topics: BTreeMap<String, (usize, usize)>,
}

impl Recording {
    /// Reads `path`.
    pub fn read(path: &Path) -> Result<Self, RecordError> {
        let bytes = std::fs::read(path).map_err(|source| RecordError::Open {
            path: path.to_path_buf(),
            source,
        })?;
        Self::from_bytes(&bytes, path)
    }

    /// Reads a recording held in `bytes` (`path` only names it).
    pub fn from_bytes(bytes: &[u8], path: &Path) -> Result<Self, RecordError> {
        let not_mcap = |reason: String| RecordError::NotMcap {
            path: path.to_path_buf(),
            reason,
        };
        let records = mcap::read::ChunkFlattener::new_with_options(
            bytes,
            mcap::read::Options::IgnoreEndMagic.into(),
        )
        .map_err(|e| not_mcap(e.to_string()))?;
        let mut schema_by_id: HashMap<u16, (String, String, Vec<u8>)> = HashMap::new();
        let mut topic_by_channel: HashMap<u16, String> = HashMap::new();
        let mut rec = Recording {
            path: path.to_path_buf(),
            run: super::RunMetadata::default(),
            messages: Vec::new(),
            unfinished: Some("the file has no footer".into()),
            schemas: HashMap::new(),
        };
        let mut seen_header = false;
        for r in records {
            let r = match r {
                Ok(r) => r,
                Err(e) => {
                    if !seen_header {
                        return Err(not_mcap(e.to_string()));
                    }
                    rec.unfinished = Some(format!("cut short: {e}"));
                    break;
                }
            };
            match r {
                Record::Header(_) => seen_header = true,
                Record::Schema { header, data } => {
                    schema_by_id
                        .insert(header.id, (header.name, header.encoding, data.into_owned()));
                }
                Record::Channel(c) => {
                    if let Some(s) = schema_by_id.get(&c.schema_id) {
                        rec.schemas.insert(c.topic.clone(), s.clone());
                    }
                    topic_by_channel.insert(c.id, c.topic);
                }
                Record::Message { header, data } => {
                    let topic_name = topic_by_channel
                        .get(&header.channel_id)
                        .cloned()
                        .unwrap_or_default();
                    rec.messages.push(Recorded {
                        topic: Topic::from_name(&topic_name),
                        topic_name,
                        log_time: header.log_time,
                        data: data.into_owned(),
                    });
                }
                Record::Metadata(m) if m.name == RUN_METADATA => {
                    rec.run = super::RunMetadata::from_map(m.metadata)
                }
                Record::Footer(_) => rec.unfinished = None,
                _ => {}
            }
        }
        if !seen_header {
            return Err(not_mcap("no MCAP header".into()));
        }
        Ok(rec)
    }

    /// Whether the run's end is missing: the file is unfinished, or it was
    /// recovered from an unfinished one (`puzzleswarm recover`).
    pub fn cut_short(&self) -> bool {
        self.unfinished.is_some() || self.run.recovered.is_some()
    }

    /// The messages on `topic`, in order.
    pub fn on(&self, topic: Topic) -> impl Iterator<Item = &Recorded> {
        self.messages.iter().filter(move |m| m.topic == Some(topic))
    }

    /// Decodes `m`'s JSON.
    pub fn decode<T: DeserializeOwned>(m: &Recorded) -> Result<T, RecordError> {
        serde_json::from_slice(&m.data).map_err(|e| RecordError::BadMessage {
            topic: m.topic_name.clone(),
            log_time: m.log_time,
            reason: e.to_string(),
        })
    }

    /// The lab configuration the run used (from its metadata).
    pub fn config(&self) -> Result<LabConfig, RecordError> {
        let text = self.run.config.as_deref().ok_or_else(|| {
            RecordError::Missing(format!(
                "{} holds no configuration; pass --config",
                self.path.display()
            ))
        })?;
        LabConfig::from_recorded_toml(text).map_err(|e| {
            RecordError::Missing(format!(
                "{}: the recorded configuration is not valid here ({e}); pass --config",
                self.path.display()
            ))
        })
    }

    /// Summary for `puzzleswarm info`.
    pub fn info(&self) -> Result<Info, RecordError> {
        let mut info = Info {
            path: self.path.clone(),
            command: self.run.command.clone(),
            finished: self.unfinished.is_none(),
            duration_s: 0.0,
            robots: Vec::new(),
            messages: self.messages.len(),
            datagrams: 0,
            malformed_datagrams: 0,
            frames: 0,
            incomplete_frames: 0,
            frame_rate_hz: 0.0,
            ticks: 0,
            command_rounds: 0,
            stages: Vec::new(),
            events: BTreeMap::new(),
            topics: BTreeMap::new(),
        };
        if let (Some(a), Some(b)) = (
            self.messages.iter().map(|m| m.log_time).min(),
            self.messages.iter().map(|m| m.log_time).max(),
        ) {
            info.duration_s = (b - a) as f64 * 1e-9;
        }
        let (mut first, mut last) = (f64::INFINITY, f64::NEG_INFINITY);
        for m in &self.messages {
            let e = info.topics.entry(m.topic_name.clone()).or_default();
            e.0 += 1;
            e.1 += m.data.len();
            match m.topic {
                Some(Topic::MocapRaw) => {
                    info.datagrams += 1;
                    let d: RawDatagram = Self::decode(m)?;
                    if decode_base64(&d.data)
                        .is_none_or(|b| !crate::wire::mocap::well_formed(d.mocap, &b))
                    {
                        info.malformed_datagrams += 1;
                    }
                }
                Some(Topic::MocapFrame) => {
                    let f: PoseFrame = Self::decode(m)?;
                    info.frames += 1;
                    if !f.complete {
                        info.incomplete_frames += 1;
                    }
                    first = first.min(f.t);
                    last = last.max(f.t);
                    if info.robots.is_empty() {
                        info.robots = f.robots.iter().map(|r| r.name.clone()).collect();
                    }
                }
                Some(Topic::Tick) => {
                    info.ticks += 1;
                    let v: serde_json::Value = Self::decode(m)?;
                    if let Some(s) = v.get("stage").and_then(|s| s.as_str()) {
                        if info.stages.last().map(String::as_str) != Some(s) {
                            info.stages.push(s.to_string());
                        }
                    }
                }
                Some(Topic::Commands) => info.command_rounds += 1,
                Some(Topic::Event) => {
                    let e: Event = Self::decode(m)?;
                    *info.events.entry(e.kind.to_string()).or_default() += 1;
                }
                _ => {}
            }
        }
        if info.frames > 1 && last > first {
            info.frame_rate_hz = (info.frames - 1) as f64 / (last - first);
        }
        Ok(info)
    }

    /// Writes what was readable into a finished MCAP file at `out`.
    pub fn write_copy(&self, out: &Path) -> Result<usize, RecordError> {
        let err = |reason: String| RecordError::Write {
            path: out.to_path_buf(),
            reason,
        };
        let file = std::fs::File::create(out).map_err(|e| err(super::writer::describe(&e)))?;
        let mut w = mcap::WriteOptions::new()
            .compression(Some(mcap::Compression::Zstd))
            .profile("")
            .create(std::io::BufWriter::new(file))
            .map_err(|e| err(super::writer::describe(&e)))?;
        let mut channels: HashMap<String, u16> = HashMap::new();
        for m in &self.messages {
            let id = match channels.get(&m.topic_name) {
                Some(id) => *id,
                None => {
                    let sid = match self.schemas.get(&m.topic_name) {
                        Some((name, enc, data)) => w
                            .add_schema(name, enc, data)
                            .map_err(|e| err(super::writer::describe(&e)))?,
                        None => 0,
                    };
                    let id = w
                        .add_channel(sid, &m.topic_name, "json", &BTreeMap::new())
                        .map_err(|e| err(super::writer::describe(&e)))?;
                    channels.insert(m.topic_name.clone(), id);
                    id
                }
            };
            let header = mcap::records::MessageHeader {
                channel_id: id,
                sequence: 0,
                log_time: m.log_time,
                publish_time: m.log_time,
            };
            w.write_to_known_channel(&header, &m.data)
                .map_err(|e| err(super::writer::describe(&e)))?;
        }
        if !self.run.is_empty() {
            let mut run = self.run.clone();
            if let Some(why) = &self.unfinished {
                run.recovered = Some(why.clone());
            }
            w.write_metadata(&mcap::records::Metadata {
                name: RUN_METADATA.into(),
                metadata: run.to_map(),
            })
            .map_err(|e| err(super::writer::describe(&e)))?;
        }
        w.finish().map_err(|e| err(super::writer::describe(&e)))?;
        Ok(self.messages.len())
    }
}

/// The bytes of a base64 string (`None` if it is not valid base64).
pub fn decode_base64(s: &str) -> Option<Vec<u8>> {
    use base64::Engine;
    base64::engine::general_purpose::STANDARD.decode(s).ok()
}

/// The base64 text of `bytes`.
pub fn encode_base64(bytes: &[u8]) -> String {
    use base64::Engine;
    base64::engine::general_purpose::STANDARD.encode(bytes)
}
