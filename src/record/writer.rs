//! Writing a recording without ever holding up the daemon.
//!
//! The caller serialises a message and hands it to a bounded queue; a
//! writer thread puts it into the MCAP file and ends the current chunk (a
//! flush to the OS) every [`FLUSH_EVERY`], so after a crash or SIGKILL the
//! file is readable up to its last fraction of a second (`reader` salvages
//! an unfinished file). If the disk fills or a write fails, the error is
//! logged once, recording stops, and the daemon goes on: nothing here can
//! stop the safety behaviour. A full queue drops messages (counted).

use super::channels::Topic;
use super::RecordError;
use serde::Serialize;
use std::collections::BTreeMap;
use std::io::{BufWriter, Seek, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::mpsc::{sync_channel, RecvTimeoutError, SyncSender, TrySendError};
use std::sync::Arc;
use std::time::{Duration, Instant, SystemTime};

/// How often the writer ends a chunk and flushes the file.
pub const FLUSH_EVERY: Duration = Duration::from_millis(500);

/// zstd level of the chunks: a recording of a 4-robot run is about a
/// quarter of its JSON, at well under 1 % of one core.
pub const COMPRESSION_LEVEL: u32 = 9;

/// Messages waiting for the writer thread before new ones are dropped.
pub const QUEUE: usize = 65_536;

/// Name of the metadata record describing the run.
pub const RUN_METADATA: &str = "puzzleswarm.run";

/// How a recording went.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct RecordSummary {
    /// The file.
    pub path: PathBuf,
    /// Messages written.
    pub messages: u64,
    /// Messages dropped (queue full, or after a write error).
    pub dropped: u64,
    /// The write error that stopped the recording, if any.
    pub error: Option<String>,
}

enum Job {
    Message {
        channel: u16,
        log_time: u64,
        data: Vec<u8>,
    },
}

/// Records a run to an MCAP file from a writer thread.
pub struct Recorder {
    tx: Option<SyncSender<Job>>,
    thread: Option<std::thread::JoinHandle<(u64, Option<String>)>>,
    channels: Vec<(Topic, u16)>,
    dropped: Arc<AtomicU64>,
    failed: Arc<AtomicBool>,
    path: PathBuf,
    start_unix_ns: u64,
}

/// The default recording path: `runs/<UTC time>-<command>.mcap`.
pub fn default_path(command: &str) -> PathBuf {
    let stamp = humantime::format_rfc3339_seconds(SystemTime::now())
        .to_string()
        .replace(':', "-");
    PathBuf::from("runs").join(format!("{stamp}-{command}.mcap"))
}

/// `e` with its chain of causes (the MCAP crate's I/O error hides the
/// operating system's reason, e.g. "no space left on device", in its source).
pub(crate) fn describe(e: &dyn std::error::Error) -> String {
    let mut s = e.to_string();
    let mut cause = e.source();
    while let Some(c) = cause {
        s += &format!(": {c}");
        cause = c.source();
    }
    s
}

/// `t` in ns since the Unix epoch (0 before it).
pub fn unix_ns(t: SystemTime) -> u64 {
    t.duration_since(SystemTime::UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos() as u64)
}

/// The log time (ns since the Unix epoch) of station time `t` (s) in a run
/// that started at `start_unix_ns`.
pub fn log_time_ns(start_unix_ns: u64, t: f64) -> u64 {
    start_unix_ns.saturating_add((t.max(0.0) * 1e9) as u64)
}

impl Recorder {
    /// Creates `path` (and its directory) and starts recording; `run` goes
    /// into the file's `puzzleswarm.run` metadata (command, version, the
    /// effective configuration). Fails now, before anything moves, if the
    /// file cannot be created or written.
    pub fn create(path: &Path, run: super::RunMetadata) -> Result<Self, RecordError> {
        let err = |reason: String| RecordError::Create {
            path: path.to_path_buf(),
            reason,
        };
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir)
                .map_err(|e| err(format!("cannot create {}: {e}", dir.display())))?;
        }
        let file = std::fs::File::create(path).map_err(|e| err(describe(&e)))?;
        Self::with_writer(BufWriter::new(file), path, run)
    }

    /// Records into `w` (any seekable sink; `path` is only for messages).
    pub fn with_writer<W: Write + Seek + Send + 'static>(
        w: W,
        path: &Path,
        mut run: super::RunMetadata,
    ) -> Result<Self, RecordError> {
        let err = |reason: String| RecordError::Create {
            path: path.to_path_buf(),
            reason,
        };
        let mut writer = mcap::WriteOptions::new()
            .compression(Some(mcap::Compression::Zstd))
            .compression_level(COMPRESSION_LEVEL)
            .profile("")
            .library(concat!("puzzleswarm ", env!("CARGO_PKG_VERSION")))
            .create(w)
            .map_err(|e| err(describe(&e)))?;
        let mut channels = Vec::new();
        for topic in Topic::ALL {
            let schema = serde_json::to_vec(&topic.schema()).expect("schemas serialise");
            let sid = writer
                .add_schema(topic.schema_name(), "jsonschema", &schema)
                .map_err(|e| err(describe(&e)))?;
            let cid = writer
                .add_channel(sid, topic.name(), "json", &BTreeMap::new())
                .map_err(|e| err(describe(&e)))?;
            channels.push((topic, cid));
        }
        let start = SystemTime::now();
        let start_unix_ns = unix_ns(start);
        run.start_unix_ns = Some(start_unix_ns);
        run.version
            .get_or_insert_with(|| env!("CARGO_PKG_VERSION").into());
        writer
            .write_metadata(&mcap::records::Metadata {
                name: RUN_METADATA.into(),
                metadata: run.to_map(),
            })
            .map_err(|e| err(describe(&e)))?;
        // Push the header out now: an unwritable target fails here, at start.
        writer.flush().map_err(|e| err(describe(&e)))?;

        let (tx, rx) = sync_channel::<Job>(QUEUE);
        let dropped = Arc::new(AtomicU64::new(0));
        let failed = Arc::new(AtomicBool::new(false));
        let (d, f, p) = (dropped.clone(), failed.clone(), path.to_path_buf());
        let thread = std::thread::Builder::new()
            .name("recorder".into())
            .spawn(move || {
                let mut written = 0u64;
                let mut error: Option<String> = None;
                let mut last_flush = Instant::now();
                let mut sequence = 0u32;
                let fail = |e: mcap::McapError, error: &mut Option<String>| {
                    tracing::error!(
                        "recording to {} stopped: {}; the run goes on unrecorded",
                        p.display(),
                        describe(&e)
                    );
                    f.store(true, Ordering::Relaxed);
                    *error = Some(describe(&e));
                };
                loop {
                    let wait = FLUSH_EVERY.saturating_sub(last_flush.elapsed());
                    match rx.recv_timeout(wait) {
                        Ok(Job::Message {
                            channel,
                            log_time,
                            data,
                        }) => {
                            if error.is_some() {
                                d.fetch_add(1, Ordering::Relaxed);
                                continue;
                            }
                            sequence = sequence.wrapping_add(1);
                            let header = mcap::records::MessageHeader {
                                channel_id: channel,
                                sequence,
                                log_time,
                                publish_time: log_time,
                            };
                            match writer.write_to_known_channel(&header, &data) {
                                Ok(()) => written += 1,
                                Err(e) => {
                                    d.fetch_add(1, Ordering::Relaxed);
                                    fail(e, &mut error);
                                }
                            }
                        }
                        Err(RecvTimeoutError::Timeout) => {}
                        Err(RecvTimeoutError::Disconnected) => break,
                    }
                    if last_flush.elapsed() >= FLUSH_EVERY {
                        last_flush = Instant::now();
                        if error.is_none() {
                            if let Err(e) = writer.flush() {
                                fail(e, &mut error);
                            }
                        }
                    }
                }
                if error.is_none() {
                    if let Err(e) = writer.finish() {
                        fail(e, &mut error);
                    }
                }
                (written, error)
            })
            .map_err(|e| err(format!("cannot start the writer thread: {e}")))?;
        Ok(Recorder {
            tx: Some(tx),
            thread: Some(thread),
            channels,
            dropped,
            failed,
            path: path.to_path_buf(),
            start_unix_ns,
        })
    }

    /// The file.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The MCAP log time of station time `t` (s), ns since the Unix epoch.
    pub fn log_time(&self, t: f64) -> u64 {
        log_time_ns(self.start_unix_ns, t)
    }

    /// Whether a write error has stopped the recording.
    pub fn failed(&self) -> bool {
        self.failed.load(Ordering::Relaxed)
    }

    /// Queues `msg` on `topic` at station time `t`; never blocks (a full
    /// queue drops the message, counted).
    pub fn record<T: Serialize>(&self, topic: Topic, t: f64, msg: &T) {
        match serde_json::to_vec(msg) {
            Ok(data) => self.record_json(topic, t, data),
            Err(_) => {
                self.dropped.fetch_add(1, Ordering::Relaxed);
            }
        }
    }

    /// Queues a message already serialised to JSON (see [`record`](Self::record)).
    pub fn record_json(&self, topic: Topic, t: f64, data: Vec<u8>) {
        let Some(tx) = &self.tx else { return };
        let channel = self
            .channels
            .iter()
            .find(|(tp, _)| *tp == topic)
            .map(|(_, c)| *c)
            .unwrap_or(0);
        let job = Job::Message {
            channel,
            log_time: self.log_time(t),
            data,
        };
        match tx.try_send(job) {
            Ok(()) => {}
            Err(TrySendError::Full(_)) | Err(TrySendError::Disconnected(_)) => {
                let n = self.dropped.fetch_add(1, Ordering::Relaxed) + 1;
                if n.is_power_of_two() {
                    tracing::warn!("recording queue full: {n} message(s) dropped");
                }
            }
        }
    }

    /// Ends the recording: the rest of the queue is written, the file
    /// finished with its summary and index.
    pub fn finish(mut self) -> RecordSummary {
        self.tx.take();
        let (messages, error) = match self.thread.take().map(|t| t.join()) {
            Some(Ok(r)) => r,
            Some(Err(_)) => (0, Some("the writer thread panicked".into())),
            None => (0, None),
        };
        RecordSummary {
            path: self.path.clone(),
            messages,
            dropped: self.dropped.load(Ordering::Relaxed),
            error,
        }
    }
}

impl Drop for Recorder {
    fn drop(&mut self) {
        self.tx.take();
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::io::Cursor;

    /// A sink that accepts `room` bytes and then fails like a full disk.
    struct FullDisk {
        inner: Cursor<Vec<u8>>,
        room: usize,
    }

    impl Write for FullDisk {
        fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
            if self.inner.get_ref().len() + buf.len() > self.room {
                return Err(std::io::Error::new(
                    std::io::ErrorKind::StorageFull,
                    "no space left on device",
                ));
            }
            self.inner.write(buf)
        }
        fn flush(&mut self) -> std::io::Result<()> {
            Ok(())
        }
    }

    impl Seek for FullDisk {
        fn seek(&mut self, pos: std::io::SeekFrom) -> std::io::Result<u64> {
            self.inner.seek(pos)
        }
    }

    #[test]
    fn a_full_disk_stops_the_recording_not_the_caller() {
        let sink = FullDisk {
            inner: Cursor::new(Vec::new()),
            room: 20_000,
        };
        let r = Recorder::with_writer(sink, Path::new("full.mcap"), Default::default()).unwrap();
        let big = serde_json::json!({"t": 0.0, "kind": "fault", "detail": "x".repeat(2_000)});
        let t0 = Instant::now();
        for k in 0..2_000 {
            r.record(Topic::Event, k as f64 * 0.01, &big);
        }
        // Queuing never waits for the disk.
        assert!(t0.elapsed() < Duration::from_secs(5));
        std::thread::sleep(FLUSH_EVERY * 3);
        assert!(r.failed());
        let s = r.finish();
        let e = s.error.expect("the write error is reported");
        assert!(e.contains("no space left"), "{e}");
        assert!(s.dropped > 0);
        assert!(s.messages < 2_000);
    }

    #[test]
    fn an_unwritable_path_is_an_error_at_start() {
        let e = Recorder::create(Path::new("/proc/puzzleswarm/x.mcap"), Default::default())
            .err()
            .expect("cannot create under /proc");
        assert!(
            e.to_string()
                .contains("cannot record to /proc/puzzleswarm/x.mcap"),
            "{e}"
        );
    }

    #[test]
    fn log_times_count_from_the_wall_clock_start() {
        let r = Recorder::with_writer(
            Cursor::new(Vec::new()),
            Path::new("m.mcap"),
            Default::default(),
        )
        .unwrap();
        assert_eq!(r.log_time(1.5) - r.log_time(0.0), 1_500_000_000);
        assert_eq!(r.log_time(-1.0), r.log_time(0.0));
        drop(r);
    }
}
