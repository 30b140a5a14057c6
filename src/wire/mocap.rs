//! One motion-capture source for the station, whichever system streams:
//! datagrams in, frames of poses in the configured robots' order out, and
//! the requests the source needs sent back (NatNet's handshake). Sans-IO.

use super::natnet::{NatNetError, NatNetInput, NatNetSession, UpAxis};
use super::vicon;
use crate::geometry::Pose;
use serde::{Deserialize, Serialize};
use thiserror::Error;

/// Which motion-capture protocol arrives (`[network] mocap`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum MocapKind {
    /// Vicon Tracker's UDP Object Stream (REFERENCE §3).
    #[default]
    ViconUdp,
    /// OptiTrack Motive's NatNet 3.0–4.1 (docs/protocols.md).
    Natnet,
}

impl MocapKind {
    /// The name used in configurations and recordings.
    pub fn name(self) -> &'static str {
        match self {
            MocapKind::ViconUdp => "vicon-udp",
            MocapKind::Natnet => "natnet",
        }
    }
}

impl std::str::FromStr for MocapKind {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "vicon-udp" => Ok(MocapKind::ViconUdp),
            "natnet" => Ok(MocapKind::Natnet),
            other => Err(format!("`{other}`: expected `vicon-udp` or `natnet`")),
        }
    }
}

/// Whether `bytes` are well-formed for `kind` on their own: a Vicon
/// datagram that decodes, or a NatNet message header whose size fits. (A
/// NatNet frame's body needs the session's version to check.)
pub fn well_formed(kind: MocapKind, bytes: &[u8]) -> bool {
    match kind {
        MocapKind::ViconUdp => vicon::decode(bytes).is_ok(),
        MocapKind::Natnet => natnet::MessageHeader::parse(bytes)
            .is_ok_and(|h| usize::from(h.declared_size) + natnet::HEADER_LEN <= bytes.len()),
    }
}

/// Why a mocap datagram was dropped.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum MocapError {
    /// A bad Vicon datagram.
    #[error(transparent)]
    Vicon(#[from] vicon::DecodeError),
    /// A bad or premature NatNet packet.
    #[error(transparent)]
    NatNet(#[from] NatNetError),
}

impl MocapError {
    /// Whether the datagram came before the source was ready (NatNet's
    /// handshake not done) rather than with bad bytes.
    pub fn is_unready(&self) -> bool {
        matches!(self, MocapError::NatNet(e) if e.is_unready())
    }
}

/// A frame number this far behind the newest one handed out is a
/// restarted mocap system (numbering afresh), not a late frame.
pub const RESTART_JUMP: u32 = 1000;

/// Whether frame `n` is late: the newest frame handed out is `n` itself or
/// up to [`RESTART_JUMP`] frames after it (serial-number arithmetic, so the
/// frame number may wrap around).
pub fn is_late(newest: u32, n: u32) -> bool {
    newest.wrapping_sub(n) < RESTART_JUMP
}

/// One frame of poses.
#[derive(Debug, Clone, PartialEq)]
pub struct MocapFrame {
    /// The system's frame number.
    pub frame_number: u32,
    /// Each configured robot's pose (`None`: occluded or missing), m/rad.
    pub poses: Vec<Option<Pose>>,
    /// Whether every configured robot was in the frame.
    pub complete: bool,
    /// Objects in the frame that are not configured robots.
    pub unknown_objects: u64,
}

/// What a datagram told besides frames, worth a log line.
#[derive(Debug, Clone, PartialEq)]
pub enum MocapNotice {
    /// A NatNet server answered: its name and bitstream version, and the
    /// port it streams to.
    Server {
        /// Application name.
        server: String,
        /// Bitstream version, `major.minor`.
        version: String,
        /// Data port.
        data_port: u16,
    },
    /// NatNet model definitions arrived; robots without a rigid body of
    /// their name are listed.
    Models {
        /// Rigid bodies defined.
        rigid_bodies: usize,
        /// Configured robots not defined.
        missing: Vec<String>,
    },
}

/// What one datagram gave.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct MocapInput {
    /// Frames it completed (0, 1 or 2).
    pub frames: Vec<MocapFrame>,
    /// Something to log.
    pub notice: Option<MocapNotice>,
}

#[derive(Debug, Clone)]
enum Inner {
    Vicon(vicon::FrameAssembler),
    NatNet(NatNetSession),
}

/// The station's mocap source: a Vicon frame assembler or a NatNet session.
#[derive(Debug, Clone)]
pub struct MocapSource {
    inner: Inner,
}

impl MocapSource {
    /// A source of `kind` expecting these robots (mocap object or rigid-body
    /// names); `up` is Motive's up axis (NatNet only).
    pub fn new(kind: MocapKind, names: Vec<String>, up: UpAxis) -> Self {
        let inner = match kind {
            MocapKind::ViconUdp => Inner::Vicon(vicon::FrameAssembler::new(names)),
            MocapKind::Natnet => Inner::NatNet(NatNetSession::new(names, up)),
        };
        MocapSource { inner }
    }

    /// The protocol.
    pub fn kind(&self) -> MocapKind {
        match self.inner {
            Inner::Vicon(_) => MocapKind::ViconUdp,
            Inner::NatNet(_) => MocapKind::Natnet,
        }
    }

    /// Decodes one datagram. Never panics, whatever the bytes.
    pub fn push(&mut self, bytes: &[u8]) -> Result<MocapInput, MocapError> {
        match &mut self.inner {
            Inner::Vicon(a) => {
                let d = vicon::decode(bytes)?;
                let frames = a
                    .push(d)
                    .into_iter()
                    .map(|f| {
                        let (poses, unknown_objects) = a.poses(&f);
                        MocapFrame {
                            frame_number: f.frame_number,
                            poses,
                            complete: f.complete,
                            unknown_objects,
                        }
                    })
                    .collect();
                Ok(MocapInput {
                    frames,
                    notice: None,
                })
            }
            Inner::NatNet(s) => Ok(match s.push(bytes)? {
                NatNetInput::Frame(f) => MocapInput {
                    frames: vec![f],
                    notice: None,
                },
                NatNetInput::ServerInfo {
                    server,
                    version,
                    data_port,
                    ..
                } => MocapInput {
                    frames: Vec::new(),
                    notice: Some(MocapNotice::Server {
                        server,
                        version: format!("{}.{}", version.major, version.minor),
                        data_port,
                    }),
                },
                NatNetInput::Models {
                    rigid_bodies,
                    missing,
                } => MocapInput {
                    frames: Vec::new(),
                    notice: Some(MocapNotice::Models {
                        rigid_bodies,
                        missing,
                    }),
                },
                NatNetInput::Other(_) => MocapInput::default(),
            }),
        }
    }

    /// Frames dropped because a newer one was already handed out.
    pub fn late(&self) -> u64 {
        match &self.inner {
            Inner::Vicon(a) => a.late,
            Inner::NatNet(s) => s.late,
        }
    }

    /// Datagrams due at `t` for the server's command port (NatNet's
    /// handshake and keep-alive; none for Vicon, which only streams).
    pub fn due_requests(&mut self, t: f64) -> Vec<Vec<u8>> {
        match &mut self.inner {
            Inner::Vicon(_) => Vec::new(),
            Inner::NatNet(s) => s.due_requests(t),
        }
    }
}
