//! OptiTrack NatNet (REFERENCE-style summary in docs/protocols.md), sans-IO:
//! the client side of Motive's command channel and the frames of its data
//! stream, for the bitstream versions labs run (3.0, 3.1, 4.0, 4.1).
//!
//! The byte layouts are the [`natnet`] crate's (decode and encode, checked
//! against the SDK's documented layouts per version); this module adds what
//! the station needs on top:
//!
//! - the **handshake**: NAT_CONNECT until a SERVERINFO names the bitstream
//!   version, then NAT_REQUEST_MODELDEF until the model definitions arrive,
//!   again whenever a frame says Motive's assets changed; a keep-alive for
//!   unicast streams ([`NatNetSession::due_requests`]);
//! - **names**: frames carry rigid-body ids, the model definitions map them
//!   to names, and names to the configured robots;
//! - **the ground plane**: Motive streams metres in a Y-up frame by default
//!   (or Z-up when so set); poses come out as (x, y, heading) in the
//!   station's right-handed Z-up frame, the heading being the direction of
//!   the rigid body's x axis;
//! - **tracking validity**: a body whose tracking-valid flag is clear is
//!   treated as occluded (`None`).

use super::mocap::{is_late, MocapFrame};
use crate::geometry::{wrap_angle, Pose};
use natnet::{Decoder, Message, ParsePolicy, Version};
use serde::{Deserialize, Serialize};
use std::collections::HashMap;
use thiserror::Error;

/// The bitstream versions this station decodes.
pub const SUPPORTED: [(u8, u8); 4] = [(3, 0), (3, 1), (4, 0), (4, 1)];

/// Seconds between repeats of an unanswered request (NAT_CONNECT,
/// NAT_REQUEST_MODELDEF) and between keep-alives.
pub const RETRY_S: f64 = 1.0;

/// Frame parameter bit: Motive's model list changed (NatNet SDK 4.1
/// `NatNetTypes.h`, `sFrameOfMocapData::params`).
const MODELS_CHANGED: u16 = 0x02;

/// A supported bitstream version, `major.minor` as written in files and on
/// the command line (`"4.1"`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(try_from = "String", into = "String")]
pub struct Bitstream {
    /// Major version.
    pub major: u8,
    /// Minor version.
    pub minor: u8,
}

impl Bitstream {
    /// NatNet 4.1 (Motive 3.x).
    pub const V4_1: Bitstream = Bitstream { major: 4, minor: 1 };

    /// As the crate's four-part version.
    pub fn version(self) -> Version {
        Version::new(self.major, self.minor, 0, 0)
    }
}

impl Default for Bitstream {
    fn default() -> Self {
        Bitstream::V4_1
    }
}

impl std::fmt::Display for Bitstream {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}.{}", self.major, self.minor)
    }
}

impl std::str::FromStr for Bitstream {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        let bad = || format!("`{s}` is not a supported NatNet version (3.0, 3.1, 4.0, 4.1)");
        let (a, b) = s.trim().split_once('.').ok_or_else(bad)?;
        let v = Bitstream {
            major: a.parse().map_err(|_| bad())?,
            minor: b.parse().map_err(|_| bad())?,
        };
        SUPPORTED
            .contains(&(v.major, v.minor))
            .then_some(v)
            .ok_or_else(bad)
    }
}

impl TryFrom<String> for Bitstream {
    type Error = String;
    fn try_from(s: String) -> Result<Self, String> {
        s.parse()
    }
}

impl From<Bitstream> for String {
    fn from(v: Bitstream) -> String {
        v.to_string()
    }
}

/// Motive's vertical axis (its streaming setting "Up Axis").
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum UpAxis {
    /// Motive's default: y up, the floor is x–z; mapped to the ground frame
    /// as (x, −z), so the frame stays right-handed with z up.
    #[default]
    Y,
    /// z up, the floor is x–y (taken as is).
    Z,
}

/// Why a NatNet packet was dropped.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum NatNetError {
    /// Not a well-formed NatNet packet for the negotiated version.
    #[error("not a NatNet packet: {0}")]
    Malformed(String),
    /// The server speaks a bitstream version this station does not decode.
    #[error(
        "NatNet server `{server}` speaks bitstream {version}; supported are 3.0, 3.1, 4.0 and 4.1"
    )]
    UnsupportedVersion {
        /// The server's application name.
        server: String,
        /// Its bitstream version.
        version: String,
    },
    /// A frame arrived before the server's version was known (no SERVERINFO
    /// yet, or an unsupported one).
    #[error("a frame of data before the server's bitstream version is known")]
    NoVersion,
    /// A frame arrived before the model definitions (rigid-body names).
    #[error("a frame of data before the model definitions (rigid-body names)")]
    NoModels,
    /// A rigid body with a NaN or infinite pose.
    #[error("rigid body `{0}` has a non-finite pose")]
    NonFinite(String),
}

impl NatNetError {
    /// Whether the packet was dropped because the handshake is not done
    /// (rather than because its bytes were bad).
    pub fn is_unready(&self) -> bool {
        matches!(
            self,
            NatNetError::NoVersion | NatNetError::NoModels | NatNetError::UnsupportedVersion { .. }
        )
    }
}

/// What one packet told.
#[derive(Debug, Clone, PartialEq)]
pub enum NatNetInput {
    /// SERVERINFO: the server and its bitstream version (now in use).
    ServerInfo {
        /// Motive's application name.
        server: String,
        /// The bitstream version frames are decoded with.
        version: Version,
        /// The data port the server streams to.
        data_port: u16,
        /// Whether it streams multicast.
        multicast: bool,
    },
    /// MODELDEF: the rigid bodies' names; `missing` lists the expected
    /// robots it does not name.
    Models {
        /// Rigid bodies defined.
        rigid_bodies: usize,
        /// Expected robots without a rigid body of their name.
        missing: Vec<String>,
    },
    /// A frame of data, its robots in the order given to
    /// [`NatNetSession::new`] (`complete`: every robot in it, tracked or
    /// not).
    Frame(MocapFrame),
    /// Any other message (its id): keep-alives, echoes, strings.
    Other(u16),
}

/// The client's state of one NatNet connection: version, names, and which
/// requests are due. Pure: time comes in as a value, bytes go out as values.
#[derive(Debug, Clone)]
pub struct NatNetSession {
    expected: Vec<String>,
    up: UpAxis,
    decoder: Option<Decoder>,
    /// Streaming id → index into `expected`, from the model definitions.
    slot_by_id: Option<HashMap<i32, usize>>,
    /// A frame said the model list changed: ask again.
    models_stale: bool,
    last_connect: f64,
    last_modeldef: f64,
    last_keepalive: f64,
    last_frame: Option<u32>,
    /// Frames dropped because a newer one had already been handed out.
    pub late: u64,
}

fn malformed(e: natnet::Error) -> NatNetError {
    NatNetError::Malformed(e.to_string())
}

/// Whether `(major, minor)` is a supported bitstream.
pub fn supported(v: Version) -> bool {
    SUPPORTED.contains(&(v.major, v.minor))
}

impl NatNetSession {
    /// A session expecting rigid bodies of these names, on a server with
    /// this up axis.
    pub fn new(expected: Vec<String>, up: UpAxis) -> Self {
        NatNetSession {
            expected,
            up,
            decoder: None,
            slot_by_id: None,
            models_stale: false,
            last_connect: f64::NEG_INFINITY,
            last_modeldef: f64::NEG_INFINITY,
            last_keepalive: f64::NEG_INFINITY,
            last_frame: None,
            late: 0,
        }
    }

    /// The bitstream version in use, once a SERVERINFO named a supported one.
    pub fn version(&self) -> Option<Version> {
        self.decoder.map(Decoder::version)
    }

    /// Whether rigid-body names are known.
    pub fn has_models(&self) -> bool {
        self.slot_by_id.is_some()
    }

    /// The requests due at `t` (s), as datagrams for the server's command
    /// port: NAT_CONNECT until a supported SERVERINFO, then
    /// NAT_REQUEST_MODELDEF until the names arrive (or again after a change),
    /// and a keep-alive every [`RETRY_S`] once connected.
    pub fn due_requests(&mut self, t: f64) -> Vec<Vec<u8>> {
        let mut out = Vec::new();
        if self.decoder.is_none() {
            if t - self.last_connect >= RETRY_S {
                self.last_connect = t;
                out.extend(request(natnet::command::connect_request()));
            }
            return out;
        }
        if (self.slot_by_id.is_none() || self.models_stale) && t - self.last_modeldef >= RETRY_S {
            self.last_modeldef = t;
            out.extend(request(natnet::command::request_modeldef()));
        }
        if t - self.last_keepalive >= RETRY_S {
            self.last_keepalive = t;
            out.push(natnet::command::keepalive_datagram().to_vec());
        }
        out
    }

    /// Decodes one packet (from the command or the data channel: they are
    /// told apart by message id). Never panics, whatever the bytes.
    pub fn push(&mut self, bytes: &[u8]) -> Result<NatNetInput, NatNetError> {
        let header = natnet::MessageHeader::parse(bytes).map_err(malformed)?;
        match header.message_id {
            natnet::NAT_SERVERINFO => self.server_info(bytes),
            natnet::NAT_MODELDEF => {
                let decoder = self.decoder.ok_or(NatNetError::NoVersion)?;
                match decoder.parse(bytes).map_err(malformed)?.into_message() {
                    Message::ModelDef(m) => Ok(self.models(&m)),
                    _ => Err(NatNetError::Malformed("MODELDEF did not decode".into())),
                }
            }
            natnet::NAT_FRAMEOFDATA => {
                let decoder = self.decoder.ok_or(NatNetError::NoVersion)?;
                let slots = self.slot_by_id.as_ref().ok_or(NatNetError::NoModels)?;
                let Message::FrameOfData(f) =
                    decoder.parse(bytes).map_err(malformed)?.into_message()
                else {
                    return Err(NatNetError::Malformed("frame did not decode".into()));
                };
                let frame = self.frame(&f, slots)?;
                if f.params & MODELS_CHANGED != 0 {
                    self.models_stale = true;
                }
                let number = frame.frame_number;
                if self.last_frame.is_some_and(|last| is_late(last, number)) {
                    self.late += 1;
                    return Ok(NatNetInput::Other(natnet::NAT_FRAMEOFDATA));
                }
                self.last_frame = Some(number);
                Ok(NatNetInput::Frame(frame))
            }
            id => Ok(NatNetInput::Other(id)),
        }
    }

    fn server_info(&mut self, bytes: &[u8]) -> Result<NatNetInput, NatNetError> {
        let info = natnet::ServerInfo::parse_with_policy(bytes, ParsePolicy::Compatible)
            .map_err(malformed)?;
        let v = info.protocol_version;
        if !supported(v) {
            self.decoder = None;
            self.slot_by_id = None;
            return Err(NatNetError::UnsupportedVersion {
                server: info.application_name,
                version: format!("{}.{}", v.major, v.minor),
            });
        }
        let decoder = Decoder::new(v)
            .map_err(malformed)?
            .with_policy(ParsePolicy::Compatible);
        if self.decoder.map(Decoder::version) != Some(v) {
            // a new or restarted server: names and frame numbers afresh
            self.slot_by_id = None;
            self.last_frame = None;
            self.last_modeldef = f64::NEG_INFINITY;
        }
        self.decoder = Some(decoder);
        Ok(NatNetInput::ServerInfo {
            server: info.application_name,
            version: v,
            data_port: info.connection.data_port,
            multicast: info.connection.multicast,
        })
    }

    fn models(&mut self, m: &natnet::ModelDef) -> NatNetInput {
        let mut slots = HashMap::new();
        let mut rigid_bodies = 0;
        for (name, id) in m.rigid_bodies() {
            rigid_bodies += 1;
            if let Some(k) = self.expected.iter().position(|e| e == name) {
                slots.insert(id, k);
            }
        }
        let missing = self
            .expected
            .iter()
            .enumerate()
            .filter(|(k, _)| !slots.values().any(|v| v == k))
            .map(|(_, n)| n.clone())
            .collect();
        self.slot_by_id = Some(slots);
        self.models_stale = false;
        NatNetInput::Models {
            rigid_bodies,
            missing,
        }
    }

    fn frame(
        &self,
        f: &natnet::FrameOfData,
        slots: &HashMap<i32, usize>,
    ) -> Result<MocapFrame, NatNetError> {
        let mut poses = vec![None; self.expected.len()];
        let mut seen = vec![false; self.expected.len()];
        let mut unknown_objects = 0;
        for b in &f.rigid_bodies {
            let Some(&k) = slots.get(&b.id) else {
                unknown_objects += 1;
                continue;
            };
            if seen[k] {
                continue;
            }
            seen[k] = true;
            if !b.tracking_valid() {
                continue;
            }
            let pose = ground_pose(self.up, b.position, b.orientation)
                .ok_or_else(|| NatNetError::NonFinite(self.expected[k].clone()))?;
            poses[k] = Some(pose);
        }
        Ok(MocapFrame {
            frame_number: f.frame_number as u32,
            poses,
            complete: seen.iter().all(|s| *s),
            unknown_objects,
        })
    }
}

fn request(r: Result<natnet::command::Request, natnet::command::CommandError>) -> Option<Vec<u8>> {
    r.ok().map(|r| r.as_bytes().to_vec())
}

/// A rigid body's position (m) and orientation (quaternion x, y, z, w) in
/// Motive's frame, as a pose in the ground plane: Y-up maps (x, y, z) to
/// (x, −z, y) and the quaternion's vector part likewise; the heading is the
/// yaw of the body's x axis, atan2(2(wz + xy), 1 − 2(y² + z²)). `None` for a
/// non-finite value.
pub fn ground_pose(up: UpAxis, position: [f32; 3], orientation: [f32; 4]) -> Option<Pose> {
    let p = position.map(f64::from);
    let [qx, qy, qz, qw] = orientation.map(f64::from);
    let (x, y, [qx, qy, qz]) = match up {
        UpAxis::Y => (p[0], -p[2], [qx, -qz, qy]),
        UpAxis::Z => (p[0], p[1], [qx, qy, qz]),
    };
    let yaw = (2.0 * (qw * qz + qx * qy)).atan2(1.0 - 2.0 * (qy * qy + qz * qz));
    [x, y, yaw]
        .iter()
        .all(|v| v.is_finite())
        .then(|| Pose::new(x, y, wrap_angle(yaw)))
}

/// The position and orientation Motive streams for a ground pose (the
/// inverse of [`ground_pose`] at height `z_m`): what the sim lab sends.
pub fn motive_pose(up: UpAxis, pose: &Pose, z_m: f64) -> ([f32; 3], [f32; 4]) {
    let (s, c) = (pose.theta / 2.0).sin_cos();
    match up {
        UpAxis::Y => (
            [pose.x as f32, z_m as f32, -pose.y as f32],
            [0.0, s as f32, 0.0, c as f32],
        ),
        UpAxis::Z => (
            [pose.x as f32, pose.y as f32, z_m as f32],
            [0.0, 0.0, s as f32, c as f32],
        ),
    }
}

/// The server side, for the sim lab and tests: SERVERINFO, MODELDEF and
/// frames as Motive sends them, at one bitstream version.
#[derive(Debug, Clone)]
pub struct NatNetServer {
    /// The bitstream version spoken.
    pub version: Version,
    /// Motive's up axis.
    pub up: UpAxis,
    /// The rigid bodies, by name; streaming id = index + 1.
    pub names: Vec<String>,
    /// The port frames are streamed to (advertised in SERVERINFO).
    pub data_port: u16,
}

impl NatNetServer {
    /// SERVERINFO.
    pub fn server_info(&self) -> Result<Vec<u8>, NatNetError> {
        natnet::ServerInfo {
            application_name: "puzzleswarm sim-lab".into(),
            server_version: Version::new(3, 1, 0, 0),
            protocol_version: self.version,
            high_res_clock_frequency: 1_000_000,
            connection: natnet::ConnectionInfo {
                data_port: self.data_port,
                multicast: false,
                multicast_group: [239, 255, 42, 99],
            },
        }
        .to_datagram()
        .map_err(malformed)
    }

    /// MODELDEF: one rigid body per name, no markers.
    pub fn model_def(&self) -> Result<Vec<u8>, NatNetError> {
        let datasets = self
            .names
            .iter()
            .enumerate()
            .map(|(k, n)| {
                natnet::DataSet::RigidBody(natnet::RigidBodyDef {
                    name: n.clone(),
                    id: k as i32 + 1,
                    parent_id: -1,
                    offset: [0.0; 3],
                    // no markers: `int32 0`, the marker count, in every
                    // supported version
                    tail: 0i32.to_le_bytes().to_vec(),
                })
            })
            .collect();
        natnet::ModelDef { datasets }
            .to_datagram(self.version)
            .map_err(malformed)
    }

    /// One frame: each body's ground pose, `None` streamed as a body whose
    /// tracking is not valid; `models_changed` sets that frame flag.
    pub fn frame(
        &self,
        number: u32,
        t: f64,
        poses: &[Option<Pose>],
        models_changed: bool,
    ) -> Result<Vec<u8>, NatNetError> {
        let bodies: Vec<natnet::PlannedBody> = poses
            .iter()
            .enumerate()
            .map(|(k, p)| match p {
                Some(p) => {
                    let (position, orientation) = motive_pose(self.up, p, 0.03);
                    natnet::PlannedBody::tracked(k as i32 + 1, position, orientation)
                }
                None => natnet::PlannedBody::dropout(k as i32 + 1),
            })
            .collect();
        let mut f =
            natnet::SyntheticServer::new(self.version, 1_000_000).frame(number as i32, t, &bodies);
        if models_changed {
            f.params |= MODELS_CHANGED;
        }
        f.to_datagram(self.version).map_err(malformed)
    }
}

#[cfg(test)]
mod tests;
