//! Run recordings as MCAP files (`docs/recording.md`).
//!
//! Every message is JSON with a JSON schema; poses are also published as a
//! `foxglove.SceneUpdate` so that Foxglove shows the robots moving.
//! `writer` records from the daemon without ever blocking it; `reader`
//! reads a file back, salvaging the readable prefix of an unfinished one.

pub mod channels;
pub mod metadata;
pub mod reader;
pub mod writer;

pub use channels::Topic;
pub use metadata::RunMetadata;
pub use reader::{Recorded, Recording};
pub use writer::{RecordSummary, Recorder};

use std::path::PathBuf;
use thiserror::Error;

/// Errors of recording and reading recordings.
#[derive(Debug, Error)]
pub enum RecordError {
    /// The recording file cannot be created or written at start.
    #[error("cannot record to {path}: {reason}")]
    Create {
        /// The file.
        path: PathBuf,
        /// Why.
        reason: String,
    },
    /// The recording file cannot be read.
    #[error("cannot read {path}: {source}")]
    Open {
        /// The file.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// The file is not MCAP, or nothing of it is readable.
    #[error("{path} is not a readable MCAP recording: {reason}")]
    NotMcap {
        /// The file.
        path: PathBuf,
        /// Why.
        reason: String,
    },
    /// A message does not match its channel's schema.
    #[error("message on {topic} at log time {log_time} ns is not valid: {reason}")]
    BadMessage {
        /// Its topic.
        topic: String,
        /// Its log time, ns.
        log_time: u64,
        /// Why.
        reason: String,
    },
    /// The recording lacks something a command needs.
    #[error("{0}")]
    Missing(String),
    /// Writing a recovered copy failed.
    #[error("cannot write {path}: {reason}")]
    Write {
        /// The file.
        path: PathBuf,
        /// Why.
        reason: String,
    },
}
