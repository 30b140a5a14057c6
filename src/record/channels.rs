//! The channels of a recording: topics, their JSON schemas, their messages.
//!
//! Times inside messages (`t`) are seconds since the station started, the
//! clock the controller ran on; MCAP log times are that plus the wall-clock
//! start, in nanoseconds since the Unix epoch.

use crate::control::TickReport;
use crate::drive::WheelCommand;
use crate::geometry::{Pose, RobotBody};
use crate::robot::RobotKind;
use crate::safety::HoldReason;
use serde::{Deserialize, Serialize};
use serde_json::json;

/// A recording's channels.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Topic {
    /// Each mocap datagram exactly as received, with source and time.
    MocapRaw,
    /// Each assembled pose frame, decoded (m, rad).
    MocapFrame,
    /// The robots' bodies as Foxglove cubes, one update per frame.
    Scene,
    /// Each controller tick: stage, pairs, busy flags, QP status and time.
    Tick,
    /// Each round of wheel commands sent, with its cause.
    Commands,
    /// Each answer a robot sent back.
    Answer,
    /// Faults, stage changes and operator commands.
    Event,
}

impl Topic {
    /// Every topic, in channel-id order.
    pub const ALL: [Topic; 7] = [
        Topic::MocapRaw,
        Topic::MocapFrame,
        Topic::Scene,
        Topic::Tick,
        Topic::Commands,
        Topic::Answer,
        Topic::Event,
    ];

    /// The MCAP topic name.
    pub fn name(self) -> &'static str {
        match self {
            Topic::MocapRaw => "/mocap/raw",
            Topic::MocapFrame => "/mocap/frame",
            Topic::Scene => "/scene",
            Topic::Tick => "/control/tick",
            Topic::Commands => "/robots/commands",
            Topic::Answer => "/robots/answers",
            Topic::Event => "/events",
        }
    }

    /// The topic of an MCAP topic name.
    pub fn from_name(name: &str) -> Option<Topic> {
        Topic::ALL.into_iter().find(|t| t.name() == name)
    }

    /// The schema's name.
    pub fn schema_name(self) -> &'static str {
        match self {
            Topic::MocapRaw => "puzzleswarm.RawDatagram",
            Topic::MocapFrame => "puzzleswarm.PoseFrame",
            Topic::Scene => "foxglove.SceneUpdate",
            Topic::Tick => "puzzleswarm.Tick",
            Topic::Commands => "puzzleswarm.Commands",
            Topic::Answer => "puzzleswarm.Answer",
            Topic::Event => "puzzleswarm.Event",
        }
    }

    /// The JSON schema (draft 2020-12) of the topic's messages.
    pub fn schema(self) -> serde_json::Value {
        let t = json!({"type": "number", "description": "seconds since the station started"});
        let obj = |title: &str, props: serde_json::Value, required: &[&str]| {
            json!({
                "$schema": "https://json-schema.org/draft/2020-12/schema",
                "title": title,
                "type": "object",
                "properties": props,
                "required": required,
            })
        };
        match self {
            Topic::MocapRaw => obj(
                self.schema_name(),
                json!({
                    "t": t,
                    "source": {"type": "string", "description": "sender, ip:port"},
                    "data": {"type": "string", "contentEncoding": "base64", "description": "the datagram's bytes"},
                    "queued": {"type": "boolean", "description": "more datagrams were waiting: its frames were observed, not ticked (absent: false)"},
                    "mocap": {"type": "string", "enum": ["vicon-udp", "natnet"], "description": "the protocol (absent: vicon-udp)"},
                }),
                &["t", "source", "data"],
            ),
            Topic::MocapFrame => obj(
                self.schema_name(),
                json!({
                    "t": t,
                    "frame_number": {"type": "integer"},
                    "complete": {"type": "boolean", "description": "every configured robot's datagram arrived"},
                    "robots": {"type": "array", "items": {
                        "type": "object",
                        "properties": {
                            "name": {"type": "string"},
                            "pose": {"description": "null when occluded",
                                "type": ["object", "null"],
                                "properties": {
                                    "x": {"type": "number", "description": "m"},
                                    "y": {"type": "number", "description": "m"},
                                    "theta": {"type": "number", "description": "rad"}}}
                        }}},
                }),
                &["t", "frame_number", "complete", "robots"],
            ),
            Topic::Scene => scene_schema(),
            Topic::Tick => obj(
                self.schema_name(),
                json!({
                    "t": t,
                    "stage": {"type": "string"},
                    "tick_time_s": {"type": "number"},
                    "holds": {"type": "array", "items": {"type": ["string", "null"],
                        "enum": ["stale", "out-of-arena", "partner", "link-lost", "operator", null]}},
                    "start_up_pwm": {"type": "array", "items": {"type": "integer"}, "description": "each robot's M_min as learned online (drive::startup), PWM"},
                    "report": {"type": "object", "description": "control::TickReport: dt, pairs (robots, phase, contact_error, heading_error, approach, retries), busy, completed, started, broken, qp_status, qp_fallback, qp_iterations, qp_solve_time_s, maintained, maintained_violations, formed, roles (per robot, on form ticks)"},
                }),
                &["t", "stage", "report"],
            ),
            Topic::Commands => obj(
                self.schema_name(),
                json!({
                    "t": t,
                    "cause": {"type": "string", "enum": ["tick", "blackout", "operator", "shutdown"]},
                    "commands": {"type": "array", "items": {"type": "object", "properties": {
                        "name": {"type": "string"},
                        "left": {"type": "integer", "description": "PWM"},
                        "right": {"type": "integer", "description": "PWM"}}}},
                }),
                &["t", "cause", "commands"],
            ),
            Topic::Answer => obj(
                self.schema_name(),
                json!({"t": t, "robot": {"type": "string"}}),
                &["t", "robot"],
            ),
            Topic::Event => obj(
                self.schema_name(),
                json!({
                    "t": t,
                    "kind": {"type": "string"},
                    "detail": {"type": "string"},
                }),
                &["t", "kind", "detail"],
            ),
        }
    }
}

/// `/mocap/raw`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RawDatagram {
    /// Receive time, s.
    pub t: f64,
    /// Sender `ip:port`.
    pub source: String,
    /// The bytes, base64.
    pub data: String,
    /// More datagrams were already waiting when this one was handled: the
    /// frames it completed were observed but not ticked (the station ticks
    /// only on the newest). Absent (false) in older recordings.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub queued: bool,
    /// The protocol: `vicon-udp` or `natnet` (absent in older recordings:
    /// Vicon).
    #[serde(default)]
    pub mocap: crate::wire::mocap::MocapKind,
}

/// A pose in `/mocap/frame`, m and rad.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PoseXyTheta {
    /// m.
    pub x: f64,
    /// m.
    pub y: f64,
    /// rad.
    pub theta: f64,
}

/// One robot in `/mocap/frame`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FramePose {
    /// Mocap object name.
    pub name: String,
    /// `None` when occluded.
    pub pose: Option<PoseXyTheta>,
}

/// `/mocap/frame`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PoseFrame {
    /// Time the frame completed, s.
    pub t: f64,
    /// Vicon FrameNumber.
    pub frame_number: u32,
    /// Every configured robot's datagram arrived.
    pub complete: bool,
    /// Per configured robot.
    pub robots: Vec<FramePose>,
}

impl PoseFrame {
    /// The frame of `poses` (configuration order) for robots `names`.
    pub fn new(
        t: f64,
        frame_number: u32,
        complete: bool,
        names: &[String],
        poses: &[Option<Pose>],
    ) -> Self {
        PoseFrame {
            t,
            frame_number,
            complete,
            robots: names
                .iter()
                .zip(poses)
                .map(|(name, p)| FramePose {
                    name: name.clone(),
                    pose: p.map(|p| PoseXyTheta {
                        x: micro(p.x),
                        y: micro(p.y),
                        theta: micro(p.theta),
                    }),
                })
                .collect(),
        }
    }
}

/// `v` rounded to 1e-6 (µm, µrad): the decoded views of a frame carry no
/// more (the mocap sends mm; `/mocap/raw` keeps the exact bytes).
fn micro(v: f64) -> f64 {
    (v * 1e6).round() / 1e6
}

/// `/control/tick` as written.
#[derive(Debug, Clone, Serialize)]
pub struct TickMessage<'a> {
    /// Tick time, s.
    pub t: f64,
    /// Stage name.
    pub stage: &'a str,
    /// Wall time the tick took, s.
    pub tick_time_s: f64,
    /// Why each robot is held (`null`: not held).
    pub holds: &'a [Option<HoldReason>],
    /// Each robot's start-up PWM (M_min) as learned so far.
    pub start_up_pwm: &'a [i32],
    /// The controller's report.
    pub report: &'a TickReport,
}

/// Why a round of commands was sent.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum CommandCause {
    /// A tick: the controller's, or the calibration sweep's.
    Tick,
    /// The mocap stream is gone: stops to everyone.
    Blackout,
    /// `ctl stop`.
    Operator,
    /// The station is exiting.
    Shutdown,
}

/// One robot's command in `/robots/commands`.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct NamedCommand {
    /// Robot name.
    pub name: String,
    /// Left PWM.
    pub left: i32,
    /// Right PWM.
    pub right: i32,
}

/// `/robots/commands`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Commands {
    /// Send time, s.
    pub t: f64,
    /// Why.
    pub cause: CommandCause,
    /// Per robot.
    pub commands: Vec<NamedCommand>,
}

impl Commands {
    /// The round `commands` (configuration order) for robots `names`.
    pub fn new(t: f64, cause: CommandCause, names: &[String], commands: &[WheelCommand]) -> Self {
        Commands {
            t,
            cause,
            commands: names
                .iter()
                .zip(commands)
                .map(|(name, c)| NamedCommand {
                    name: name.clone(),
                    left: c.left,
                    right: c.right,
                })
                .collect(),
        }
    }

    /// The commands in order, without names.
    pub fn wheel_commands(&self) -> Vec<WheelCommand> {
        self.commands
            .iter()
            .map(|c| WheelCommand {
                left: c.left,
                right: c.right,
            })
            .collect()
    }
}

/// `/robots/answers`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Answer {
    /// Receive time, s.
    pub t: f64,
    /// Robot name.
    pub robot: String,
}

/// `/events`: the one event type of the crate.
pub use crate::events::{Event, EventKind};

/// The `foxglove.SceneUpdate` of one frame: each seen robot a cube of the
/// body's size (pilots orange, non-pilots blue) with an arrow for its
/// heading, in frame `world`.
/// What the scene shows besides the robots: the arena, the goal pairs
/// (coloured by phase) and which robots the safety supervisor holds.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct SceneExtras<'a> {
    /// `safety.arena`, drawn as its outline.
    pub arena: Option<[[f64; 2]; 2]>,
    /// The goal pairs of the tick: a line between the two robots, grey
    /// while pending, amber while executing, green when connected.
    pub pairs: &'a [crate::control::PairReport],
    /// Per robot: held by the safety supervisor (drawn red).
    pub held: Vec<bool>,
}

/// A Foxglove line strip through `points` (m, on the floor at height `z`).
fn line_strip(
    points: &[[f64; 2]],
    z: f64,
    thickness: f64,
    color: serde_json::Value,
) -> serde_json::Value {
    let pts: Vec<serde_json::Value> = points
        .iter()
        .map(|p| json!({"x": micro(p[0]), "y": micro(p[1]), "z": z}))
        .collect();
    json!({
        "type": 0,
        "pose": {"position": {"x": 0.0, "y": 0.0, "z": 0.0}, "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}},
        "thickness": thickness, "scale_invariant": false,
        "points": pts, "color": color, "colors": [], "indices": []
    })
}

/// One `foxglove.SceneUpdate`: a cube, heading arrow and name per robot
/// seen (pilots orange, non-pilots blue, held robots red), and the extras.
pub fn scene_update(
    log_time_ns: u64,
    names: &[String],
    kinds: &[RobotKind],
    body: &RobotBody,
    poses: &[Option<Pose>],
    extras: &SceneExtras<'_>,
) -> serde_json::Value {
    let stamp = json!({"sec": log_time_ns / 1_000_000_000, "nsec": log_time_ns % 1_000_000_000});
    let l = body.side;
    let mut entities: Vec<serde_json::Value> = names
        .iter()
        .zip(kinds)
        .zip(poses)
        .enumerate()
        .filter_map(|(k, ((name, kind), p))| {
            let p = (*p)?;
            let held = extras.held.get(k).copied().unwrap_or(false);
            let (s, c) = (0.5 * p.theta).sin_cos();
            let orientation = json!({"x": 0.0, "y": 0.0, "z": micro(s), "w": micro(c)});
            let (x, y) = (micro(p.x), micro(p.y));
            let color = match (held, kind) {
                (true, _) => json!({"r": 0.9, "g": 0.1, "b": 0.1, "a": 0.9}),
                (false, RobotKind::Pilot) => json!({"r": 0.95, "g": 0.55, "b": 0.1, "a": 0.9}),
                (false, RobotKind::NonPilot) => json!({"r": 0.2, "g": 0.45, "b": 0.9, "a": 0.9}),
            };
            Some(json!({
                "timestamp": stamp,
                "frame_id": "world",
                "id": name,
                "lifetime": {"sec": 0, "nsec": 0},
                "frame_locked": false,
                "metadata": [
                    {"key": "kind", "value": match kind { RobotKind::Pilot => "pilot", RobotKind::NonPilot => "non-pilot" }},
                    {"key": "held", "value": if held { "true" } else { "false" }}
                ],
                "arrows": [{
                    "pose": {"position": {"x": x, "y": y, "z": l}, "orientation": orientation},
                    "shaft_length": 0.6 * l, "shaft_diameter": 0.1 * l,
                    "head_length": 0.3 * l, "head_diameter": 0.25 * l,
                    "color": {"r": 1.0, "g": 1.0, "b": 1.0, "a": 1.0}
                }],
                "cubes": [{
                    "pose": {"position": {"x": x, "y": y, "z": 0.5 * l}, "orientation": orientation},
                    "size": {"x": l, "y": l, "z": l},
                    "color": color
                }],
                "spheres": [], "cylinders": [], "lines": [], "triangles": [],
                "texts": [{
                    "pose": {"position": {"x": x, "y": y, "z": 1.6 * l}, "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}},
                    "billboard": true, "font_size": 12.0, "scale_invariant": true,
                    "color": {"r": 1.0, "g": 1.0, "b": 1.0, "a": 1.0}, "text": name
                }],
                "models": []
            }))
        })
        .collect();
    let lines_entity = |id: &str, lines: Vec<serde_json::Value>| {
        json!({
            "timestamp": stamp, "frame_id": "world", "id": id,
            "lifetime": {"sec": 0, "nsec": 0}, "frame_locked": false, "metadata": [],
            "arrows": [], "cubes": [], "spheres": [], "cylinders": [], "lines": lines,
            "triangles": [], "texts": [], "models": []
        })
    };
    let pair_lines: Vec<serde_json::Value> = extras
        .pairs
        .iter()
        .filter_map(|pr| {
            let a = poses.get(pr.robots[0]).copied().flatten()?;
            let b = poses.get(pr.robots[1]).copied().flatten()?;
            let color = match pr.phase {
                crate::control::PairPhase::Pending => {
                    json!({"r": 0.6, "g": 0.6, "b": 0.6, "a": 0.6})
                }
                crate::control::PairPhase::Executing => {
                    json!({"r": 1.0, "g": 0.75, "b": 0.0, "a": 0.9})
                }
                crate::control::PairPhase::Connected => {
                    json!({"r": 0.1, "g": 0.8, "b": 0.2, "a": 0.9})
                }
            };
            Some(line_strip(
                &[[a.x, a.y], [b.x, b.y]],
                1.2 * l,
                0.1 * l,
                color,
            ))
        })
        .collect();
    entities.push(lines_entity("pairs", pair_lines));
    // each docking robot's target: the body's outline there, amber
    let targets: Vec<serde_json::Value> = extras
        .pairs
        .iter()
        .filter_map(|pr| pr.target)
        .map(|p| {
            let h = 0.5 * l;
            let corner = |dx: f64, dy: f64| {
                let (s, c) = p.theta.sin_cos();
                [p.x + c * dx - s * dy, p.y + s * dx + c * dy]
            };
            let outline = [
                corner(h, h),
                corner(-h, h),
                corner(-h, -h),
                corner(h, -h),
                corner(h, h),
                corner(h, 0.0),
                corner(0.0, 0.0),
            ];
            line_strip(
                &outline,
                0.002,
                0.05 * l,
                json!({"r": 1.0, "g": 0.75, "b": 0.0, "a": 0.9}),
            )
        })
        .collect();
    entities.push(lines_entity("targets", targets));
    if let Some([[x0, y0], [x1, y1]]) = extras.arena {
        let outline = [[x0, y0], [x1, y0], [x1, y1], [x0, y1], [x0, y0]];
        let white = json!({"r": 1.0, "g": 1.0, "b": 1.0, "a": 0.5});
        entities.push(lines_entity(
            "arena",
            vec![line_strip(&outline, 0.0, 0.005, white)],
        ));
    }
    json!({"deletions": [], "entities": entities})
}

/// The part of Foxglove's `foxglove.SceneUpdate` JSON schema this recorder
/// writes (Foxglove recognises the schema by its name).
fn scene_schema() -> serde_json::Value {
    let vec3 = json!({"type": "object", "properties": {"x": {"type": "number"}, "y": {"type": "number"}, "z": {"type": "number"}}});
    let quat = json!({"type": "object", "properties": {"x": {"type": "number"}, "y": {"type": "number"}, "z": {"type": "number"}, "w": {"type": "number"}}});
    let pose = json!({"type": "object", "properties": {"position": vec3, "orientation": quat}});
    let color = json!({"type": "object", "properties": {"r": {"type": "number"}, "g": {"type": "number"}, "b": {"type": "number"}, "a": {"type": "number"}}});
    let time = json!({"type": "object", "properties": {"sec": {"type": "integer", "minimum": 0}, "nsec": {"type": "integer", "minimum": 0, "maximum": 999_999_999}}});
    json!({
        "title": "foxglove.SceneUpdate",
        "description": "An update to the entities displayed in a 3D scene",
        "$comment": "Generated by puzzleswarm; a subset of https://github.com/foxglove/foxglove-sdk schemas/jsonschema/SceneUpdate.json",
        "type": "object",
        "properties": {
            "deletions": {"type": "array", "items": {"type": "object"}},
            "entities": {"type": "array", "items": {
                "type": "object",
                "properties": {
                    "timestamp": time,
                    "frame_id": {"type": "string"},
                    "id": {"type": "string"},
                    "lifetime": time,
                    "frame_locked": {"type": "boolean"},
                    "metadata": {"type": "array", "items": {"type": "object", "properties": {"key": {"type": "string"}, "value": {"type": "string"}}}},
                    "arrows": {"type": "array", "items": {"type": "object", "properties": {"pose": pose, "shaft_length": {"type": "number"}, "shaft_diameter": {"type": "number"}, "head_length": {"type": "number"}, "head_diameter": {"type": "number"}, "color": color}}},
                    "cubes": {"type": "array", "items": {"type": "object", "properties": {"pose": pose, "size": vec3, "color": color}}},
                    "spheres": {"type": "array"},
                    "cylinders": {"type": "array"},
                    "lines": {"type": "array", "items": {"type": "object", "properties": {"type": {"type": "integer"}, "pose": pose, "thickness": {"type": "number"}, "scale_invariant": {"type": "boolean"}, "points": {"type": "array", "items": vec3}, "color": color, "colors": {"type": "array"}, "indices": {"type": "array"}}}},
                    "triangles": {"type": "array"},
                    "texts": {"type": "array", "items": {"type": "object", "properties": {"pose": pose, "billboard": {"type": "boolean"}, "font_size": {"type": "number"}, "scale_invariant": {"type": "boolean"}, "color": color, "text": {"type": "string"}}}},
                    "models": {"type": "array"}
                }
            }}
        }
    })
}
