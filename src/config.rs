//! A lab's configuration: one TOML file with the network, the robots, the
//! goal, every gain of the control core and the safety rules. Unknown keys
//! are errors; `validate` names the key that is wrong.
//!
//! `puzzleswarm check-config FILE` validates a file and prints the effective
//! configuration (defaults filled in). See `docs/configuration.md`.

use crate::control::ControlParams;
use crate::geometry::{RobotBody, DEFAULT_BODY_SIDE};
use crate::plan::{Goal, GoalHeading, PilotPins};
use crate::robot::{Calibration, FeasibilityRegion, RobotKind, RobotSpec};
use crate::safety::SafetyParams;
use serde::{Deserialize, Serialize};
use std::net::{IpAddr, SocketAddr};
use thiserror::Error;

/// Errors of the configuration layer.
#[derive(Debug, Error)]
pub enum ConfigError {
    /// The file could not be read.
    #[error("cannot read {path}: {source}")]
    Read {
        /// The file.
        path: String,
        /// The reason.
        source: std::io::Error,
    },
    /// Not valid TOML, a key unknown, or a value of the wrong type.
    #[error("{0}")]
    Parse(String),
    /// A value is out of range or inconsistent; names the key.
    #[error("{key}: {message}")]
    Invalid {
        /// The offending key, e.g. `robot[2].address`.
        key: String,
        /// What is wrong.
        message: String,
    },
}

/// `[control]` keys of earlier builds, removed since, each with the reason
/// a lab file naming it is refused; a recording's configuration reads
/// without them.
pub const REMOVED_CONTROL_KEYS: &[(&str, &str)] = &[
    ("avoid_margin", LOST),
    ("avoid_horizon", LOST),
    ("side_press", LOST),
    ("staging_distance", LOST),
    ("slow_distance", BARRIER),
    ("slow_speed", BARRIER),
];

/// Why a feature's key that lost is refused.
const LOST: &str = "was removed: it was off by default and lost on the formation bench \
                    (docs/decisions/006-fewer-knobs.md); delete it";

/// Why the keys of slowing near others are refused.
const BARRIER: &str = "was removed: the QP's barrier rows ([control.barrier], \
                       docs/decisions/014-avoidance-as-barrier-rows.md) slow robots near \
                       each other now; delete it";

/// The `[control]` table and every mission stage's `control` table, each
/// with its key path (`control`, `mission.stage[i].control`).
fn control_tables(table: &mut toml::Table) -> Vec<(String, &mut toml::Table)> {
    let mut out = Vec::new();
    for (name, value) in table.iter_mut() {
        match (name.as_str(), value) {
            ("control", toml::Value::Table(t)) => out.push(("control".to_string(), t)),
            ("mission", toml::Value::Table(m)) => {
                if let Some(toml::Value::Array(stages)) = m.get_mut("stage") {
                    for (i, stage) in stages.iter_mut().enumerate() {
                        if let Some(toml::Value::Table(c)) = stage.get_mut("control") {
                            out.push((format!("mission.stage[{i}].control"), c));
                        }
                    }
                }
            }
            _ => {}
        }
    }
    out
}

/// Refuses a table that names a removed key, or a key of the flat
/// `[control]` table of earlier builds where it no longer is, naming its key
/// path and where it went.
fn refuse_removed(table: &mut toml::Table) -> Result<(), ConfigError> {
    for (path, control) in control_tables(table) {
        if let Some((key, why)) = REMOVED_CONTROL_KEYS
            .iter()
            .find(|(k, _)| control.contains_key(*k))
        {
            return Err(invalid(format!("{path}.{key}"), *why));
        }
        if let Some((key, moved)) = control
            .keys()
            .find_map(|k| ControlParams::table_of(k).map(|t| (k, t)))
        {
            return Err(invalid(
                format!("{path}.{key}"),
                format!(
                    "moved to the `{moved}` table of [control] ([control.{moved}] in a lab \
                     file, `{moved} = {{ ... }}` in a stage's control; docs/configuration.md)"
                ),
            ));
        }
    }
    Ok(())
}

/// Keys of the flat `[control]` table of earlier builds whose 0 switched
/// their mechanism off, and the switch that does it now.
const OFF_AT_ZERO: [(&str, &str); 4] = [
    ("release_distance", "enabled"),
    ("give_way_margin", "enabled"),
    ("make_way_margin", "enabled"),
    ("graze_speed", "graze"),
];

/// Moves every key of the flat `[control]` table of earlier builds in
/// `control` into the table it belongs to now (a 0 that switched a
/// mechanism off becomes its switch, off).
fn move_flat_keys(control: &mut toml::Table) {
    let flat: Vec<(String, &'static str)> = control
        .keys()
        .filter_map(|k| ControlParams::table_of(k).map(|t| (k.clone(), t)))
        .collect();
    for (key, table) in flat {
        if let Some(v) = control.remove(&key) {
            if let toml::Value::Table(t) = control
                .entry(table)
                .or_insert_with(|| toml::Value::Table(toml::Table::new()))
            {
                let off = OFF_AT_ZERO
                    .iter()
                    .find(|(k, _)| *k == key)
                    .filter(|_| v.as_float() == Some(0.0) || v.as_integer() == Some(0));
                match off {
                    Some((_, switch)) => t.insert(switch.to_string(), toml::Value::Boolean(false)),
                    None => t.insert(key, v),
                };
            }
        }
    }
}

/// The text of the file at `path`.
fn read(path: &std::path::Path) -> Result<String, ConfigError> {
    std::fs::read_to_string(path).map_err(|source| ConfigError::Read {
        path: path.display().to_string(),
        source,
    })
}

/// The error for a bad value at `key`.
pub(crate) fn invalid(key: impl Into<String>, message: impl Into<String>) -> ConfigError {
    ConfigError::Invalid {
        key: key.into(),
        message: message.into(),
    }
}

/// How wheel commands reach the robots.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Transport {
    /// One UDP datagram per command to each robot's `address`.
    #[default]
    Udp,
    /// The published firmware unchanged: robots connect to `tcp_listen` and
    /// are identified by their source IP (the host part of `address`).
    TcpLegacy,
}

/// `[network.natnet]`: where Motive is and how it streams (used when
/// `network.mocap = "natnet"`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct NatNetConfig {
    /// Motive's command port (NAT_CONNECT, model definitions, keep-alives
    /// are sent there); default `127.0.0.1:1510`.
    pub server: SocketAddr,
    /// The multicast group to join on `mocap_listen` when Motive streams
    /// multicast (its default is 239.255.42.99); unset: unicast.
    pub multicast_group: Option<std::net::Ipv4Addr>,
    /// Motive's "Up Axis" streaming setting: `y` (its default) or `z`.
    pub up_axis: crate::wire::natnet::UpAxis,
}

impl Default for NatNetConfig {
    fn default() -> Self {
        NatNetConfig {
            server: SocketAddr::from(([127, 0, 0, 1], 1510)),
            multicast_group: None,
            up_axis: Default::default(),
        }
    }
}

/// `[network]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Network {
    /// Which motion capture streams: `vicon-udp` (Vicon Tracker's UDP
    /// Object Stream, the default) or `natnet` (OptiTrack Motive).
    pub mocap: crate::wire::mocap::MocapKind,
    /// Where the mocap stream arrives (Vicon: Tracker's target port; NatNet:
    /// Motive's data port, 1511 unless changed).
    pub mocap_listen: SocketAddr,
    /// Source IPs allowed to send mocap datagrams; empty accepts any (with a
    /// warning at start-up).
    pub mocap_allow: Vec<IpAddr>,
    /// `udp` or `tcp-legacy`.
    pub transport: Transport,
    /// For `tcp-legacy`: where robots connect.
    pub tcp_listen: SocketAddr,
    /// The control socket of `puzzleswarm ctl` (keep it on localhost).
    pub control_socket: SocketAddr,
    /// Motive's address and streaming settings (NatNet only).
    pub natnet: NatNetConfig,
}

impl Default for Network {
    fn default() -> Self {
        Network {
            mocap: Default::default(),
            mocap_listen: SocketAddr::from(([0, 0, 0, 0], 51001)),
            mocap_allow: Vec::new(),
            transport: Transport::Udp,
            tcp_listen: SocketAddr::from(([0, 0, 0, 0], 8080)),
            control_socket: SocketAddr::from(([127, 0, 0, 1], 51050)),
            natnet: NatNetConfig::default(),
        }
    }
}

/// `[live]`: the run served live to Foxglove (`docs/live.md`).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LiveConfig {
    /// Where to serve Foxglove's WebSocket protocol, e.g.
    /// `"127.0.0.1:8765"`; unset: no live view.
    pub listen: Option<SocketAddr>,
    /// Allow `listen` off loopback (any host that reaches it can watch the
    /// run and stop the robots); default false.
    pub allow_remote: bool,
}

/// `[[robot]]`: one robot.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RobotConfig {
    /// Name: the robot's Vicon object name (1–23 ASCII characters).
    pub name: String,
    /// `pilot` or `non-pilot`.
    pub kind: RobotKind,
    /// Where its firmware listens (UDP), or its IP with any port (TCP).
    pub address: SocketAddr,
    /// Wheel calibration; default: the paper's for the kind.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub calibration: Option<Calibration>,
    /// Feasibility region; default: the paper's for the kind.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub region: Option<FeasibilityRegion>,
}

impl RobotConfig {
    /// The robot as the control core sees it, defaults filled in.
    pub fn spec(&self) -> RobotSpec {
        let mut s = RobotSpec::with_defaults(self.name.clone(), self.kind);
        if let Some(c) = self.calibration {
            s.calibration = c;
        }
        if let Some(r) = self.region {
            s.region = r;
        }
        s
    }
}

/// `[goal]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GoalConfig {
    /// `line:N`, `mesh:R1,R2,...` or a TOML file of `[[slot]]` poses.
    pub shape: String,
    /// `front`, `back`, `front,back` or `none`.
    #[serde(default = "no_pins")]
    pub pin_pilots: String,
    /// World heading of the goal's front (rad), or `"auto"`.
    #[serde(default)]
    pub heading: GoalHeading,
    /// Body side L, m.
    #[serde(default = "default_side")]
    pub body_side: f64,
}

fn no_pins() -> String {
    "none".into()
}
fn default_side() -> f64 {
    DEFAULT_BODY_SIDE
}

/// The whole file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LabConfig {
    /// `[network]`.
    #[serde(default)]
    pub network: Network,
    /// `[goal]`.
    pub goal: GoalConfig,
    /// `[control]`: every gain and threshold of the core.
    #[serde(default)]
    pub control: ControlParams,
    /// `[safety]`.
    #[serde(default)]
    pub safety: SafetyParams,
    /// `[mission]`: the stages to run; default one `form` of `[goal]`.
    #[serde(default)]
    pub mission: crate::mission::MissionConfig,
    /// `[calibrate]`: the grid and timing of `calibrate sweep`.
    #[serde(default)]
    pub calibrate: crate::calibrate::SweepConfig,
    /// `[live]`: the Foxglove live view (off unless `listen` is set).
    #[serde(default)]
    pub live: LiveConfig,
    /// `[[robot]]`.
    #[serde(rename = "robot")]
    pub robots: Vec<RobotConfig>,
}

impl LabConfig {
    /// A station on one machine with its mocap source: mocap on
    /// `mocap_listen`, allowed from that address's host only, the control
    /// socket at `control_socket`, these robots and goal, every gain,
    /// safety rule and the mission at their defaults.
    pub fn local(
        mocap_listen: std::net::SocketAddr,
        control_socket: std::net::SocketAddr,
        goal: GoalConfig,
        robots: Vec<RobotConfig>,
    ) -> Self {
        LabConfig {
            network: Network {
                mocap_listen,
                mocap_allow: vec![mocap_listen.ip()],
                control_socket,
                ..Network::default()
            },
            goal,
            control: Default::default(),
            safety: Default::default(),
            mission: Default::default(),
            calibrate: Default::default(),
            live: Default::default(),
            robots,
        }
    }

    /// Parses TOML text (no validation beyond types and known keys).
    pub fn from_toml(text: &str) -> Result<Self, ConfigError> {
        if let Ok(mut table) = toml::from_str::<toml::Table>(text) {
            refuse_removed(&mut table)?;
        }
        toml::from_str(text).map_err(|e| ConfigError::Parse(e.to_string()))
    }

    /// Parses the configuration a recording holds: as [`from_toml`](Self::from_toml),
    /// except that keys since removed ([`REMOVED_CONTROL_KEYS`]) are dropped
    /// and keys of the flat `[control]` table of earlier builds are moved to
    /// their tables, so recordings of earlier builds still read and replay.
    pub fn from_recorded_toml(text: &str) -> Result<Self, ConfigError> {
        let mut table: toml::Table =
            toml::from_str(text).map_err(|e| ConfigError::Parse(e.to_string()))?;
        for (_, control) in control_tables(&mut table) {
            for (key, _) in REMOVED_CONTROL_KEYS {
                control.remove(*key);
            }
            move_flat_keys(control);
        }
        table
            .try_into()
            .map_err(|e: toml::de::Error| ConfigError::Parse(e.to_string()))
    }

    /// Reads and validates a file.
    pub fn load(path: &std::path::Path) -> Result<Self, ConfigError> {
        let cfg = Self::from_toml(&read(path)?)?;
        cfg.validate()?;
        Ok(cfg)
    }

    /// The `[control]` table of the TOML file at `path` (a lab's
    /// configuration, or a file holding only `[control]`) over the
    /// defaults, validated: how `bench formation --control` and the
    /// examples take gains to try.
    pub fn control_from_file(path: &std::path::Path) -> Result<ControlParams, ConfigError> {
        let mut table: toml::Table =
            toml::from_str(&read(path)?).map_err(|e| ConfigError::Parse(e.to_string()))?;
        refuse_removed(&mut table)?;
        let control = table.remove("control").ok_or_else(|| {
            invalid(
                "control",
                format!("{} has no [control] table", path.display()),
            )
        })?;
        let params: ControlParams = control
            .try_into()
            .map_err(|e: toml::de::Error| invalid("control", e.to_string()))?;
        params.validate().map_err(|m| invalid("control", m))?;
        Ok(params)
    }

    /// The effective configuration as TOML.
    pub fn to_toml(&self) -> String {
        toml::to_string(self).unwrap_or_else(|e| format!("# cannot print the configuration: {e}\n"))
    }

    /// The goal, parsed and pinned.
    pub fn goal(&self) -> Result<Goal, ConfigError> {
        self.goal_settings()?
            .goal(None)
            .map_err(|e| invalid("goal.shape", e.to_string()))
    }

    /// Checks everything that types alone cannot.
    pub fn validate(&self) -> Result<(), ConfigError> {
        if let Some(at) = self.live.listen {
            if !at.ip().is_loopback() && !self.live.allow_remote {
                return Err(invalid(
                    "live.listen",
                    format!("{at} is not on loopback: anyone reaching it could stop the robots; set live.allow_remote = true to mean it"),
                ));
            }
        }
        if self.robots.is_empty() {
            return Err(invalid("robot", "at least one [[robot]] is needed"));
        }
        for (k, r) in self.robots.iter().enumerate() {
            let key = |f: &str| format!("robot[{k}].{f}");
            if r.name.is_empty()
                || r.name.len() >= 24
                || !r.name.bytes().all(|c| c.is_ascii_graphic())
            {
                return Err(invalid(
                    key("name"),
                    format!(
                        "`{}` must be 1–23 printable ASCII characters (the Vicon name field)",
                        r.name
                    ),
                ));
            }
            if let Some(j) = self.robots[..k].iter().position(|o| o.name == r.name) {
                return Err(invalid(
                    key("name"),
                    format!("`{}` is also robot[{j}]'s name", r.name),
                ));
            }
            if self.network.transport == Transport::Udp {
                if let Some(j) = self.robots[..k].iter().position(|o| o.address == r.address) {
                    return Err(invalid(
                        key("address"),
                        format!("{} is also robot[{j}]'s address", r.address),
                    ));
                }
            }
            if let Some(c) = &r.calibration {
                c.validate().map_err(|m| invalid(key("calibration"), m))?;
            }
            if let Some(g) = &r.region {
                g.validate().map_err(|m| invalid(key("region"), m))?;
            }
        }
        if !(self.goal.body_side.is_finite() && self.goal.body_side > 0.0) {
            return Err(invalid(
                "goal.body_side",
                "must be a positive number of metres",
            ));
        }
        if let GoalHeading::Fixed(h) = self.goal.heading {
            if !h.is_finite() {
                return Err(invalid(
                    "goal.heading",
                    "must be a number of radians or \"auto\"",
                ));
            }
        }
        self.check_goal(&self.goal()?, &self.goal.shape, "goal.shape")?;
        self.control.validate().map_err(|m| {
            // the message starts with the key, e.g. "control.align.k_bias = 3 must ..."
            let key = m.split_whitespace().next().unwrap_or("control").to_string();
            invalid(key, m)
        })?;
        let names: Vec<String> = self.robots.iter().map(|r| r.name.clone()).collect();
        self.mission
            .validate(&self.control, &names)
            .map_err(|(key, m)| invalid(key, m))?;
        let settings = self.goal_settings()?;
        for (k, st) in self.mission.stages.iter().enumerate() {
            if let crate::mission::StageKind::Form(f) = &st.kind {
                let key = format!("mission.stage[{k}].shape");
                let shape = f.shape.as_deref().unwrap_or(&self.goal.shape);
                let goal = settings
                    .goal(Some(shape))
                    .map_err(|e| invalid(key.clone(), e.to_string()))?;
                self.check_goal(&goal, shape, &key)?;
            }
        }
        self.calibrate
            .validate()
            .map_err(|(key, m)| invalid(key, m))?;
        let s = &self.safety;
        if !(s.stale_after.is_finite() && s.stale_after > 0.0) {
            return Err(invalid(
                "safety.stale_after",
                "must be a positive number of seconds",
            ));
        }
        if !(s.repeat_stop.is_finite() && s.repeat_stop > 0.0) {
            return Err(invalid(
                "safety.repeat_stop",
                "must be a positive number of seconds",
            ));
        }
        if !(s.link_timeout.is_finite() && s.link_timeout > 0.0) {
            return Err(invalid(
                "safety.link_timeout",
                "must be a positive number of seconds",
            ));
        }
        if !(s.tick_budget.is_finite() && s.tick_budget > 0.0) {
            return Err(invalid(
                "safety.tick_budget",
                "must be a positive fraction of the frame period",
            ));
        }
        if let Some([lo, hi]) = s.arena {
            if !(lo[0] < hi[0] && lo[1] < hi[1]) || lo.iter().chain(&hi).any(|v| !v.is_finite()) {
                return Err(invalid(
                    "safety.arena",
                    "must be [[x_min, y_min], [x_max, y_max]] with min < max",
                ));
            }
        }
        if !self.network.control_socket.ip().is_loopback() {
            return Err(invalid(
                "network.control_socket",
                "must be on localhost (anyone who reaches it can stop or resume robots)",
            ));
        }
        Ok(())
    }

    /// Checks a goal (of `[goal]` or a `form` stage, named by `key`) against
    /// the robots: slot count and pinned kinds.
    fn check_goal(&self, goal: &Goal, shape: &str, key: &str) -> Result<(), ConfigError> {
        goal.validate(&RobotBody::new(self.goal.body_side))
            .map_err(|e| invalid(key, e.to_string()))?;
        if goal.len() != self.robots.len() {
            return Err(invalid(
                key,
                format!(
                    "`{}` has {} slots but {} robots are configured",
                    shape,
                    goal.len(),
                    self.robots.len()
                ),
            ));
        }
        for kind in [RobotKind::Pilot, RobotKind::NonPilot] {
            let wanted = goal.slots.iter().filter(|s| s.kind == Some(kind)).count();
            let have = self.robots.iter().filter(|r| r.kind == kind).count();
            if wanted > have {
                return Err(invalid(
                    "goal.pin_pilots",
                    format!(
                        "pins {wanted} {} slot(s) but {have} such robots are configured",
                        kind.as_str()
                    ),
                ));
            }
        }
        Ok(())
    }

    /// What a mission's `form` stages take from `[goal]`.
    pub fn goal_settings(&self) -> Result<crate::mission::GoalSettings, ConfigError> {
        let pins: PilotPins = self
            .goal
            .pin_pilots
            .parse()
            .map_err(|e: crate::plan::PlanError| invalid("goal.pin_pilots", e.to_string()))?;
        Ok(crate::mission::GoalSettings {
            shape: self.goal.shape.clone(),
            pins,
            heading: self.goal.heading,
            body: RobotBody::new(self.goal.body_side),
            arena: self.safety.arena,
        })
    }

    /// The robots as the control core sees them.
    pub fn specs(&self) -> Vec<RobotSpec> {
        self.robots.iter().map(RobotConfig::spec).collect()
    }

    /// Warnings worth printing at start-up (not errors).
    pub fn warnings(&self) -> Vec<String> {
        let mut w = Vec::new();
        if self.network.mocap_allow.is_empty() {
            w.push(format!(
                "network.mocap_allow is empty: mocap datagrams from any host reaching {} are accepted",
                self.network.mocap_listen
            ));
        }
        w
    }
}

/// The smallest valid lab for unit tests: `line:2`, pilot `p11` and
/// non-pilot `p12` on loopback.
#[cfg(test)]
pub(crate) const MINIMAL_LAB: &str = r#"
[goal]
shape = "line:2"

[[robot]]
name = "p11"
kind = "pilot"
address = "127.0.0.11:47000"

[[robot]]
name = "p12"
kind = "non-pilot"
address = "127.0.0.12:47000"
"#;

#[cfg(test)]
mod tests {
    use super::*;

    const MINIMAL: &str = MINIMAL_LAB;

    #[test]
    fn minimal_file_gets_defaults() {
        let c = LabConfig::from_toml(MINIMAL).unwrap();
        c.validate().unwrap();
        assert_eq!(c.network.mocap_listen.port(), 51001);
        assert_eq!(c.control, ControlParams::default());
        assert_eq!(
            c.specs()[0].calibration,
            Calibration::for_kind(RobotKind::Pilot)
        );
        assert_eq!(c.warnings().len(), 1);
        // the printed effective configuration reads back the same
        let back = LabConfig::from_toml(&c.to_toml()).unwrap();
        assert_eq!(back, c);
    }

    fn err(text: &str) -> String {
        match LabConfig::from_toml(text) {
            Err(e) => e.to_string(),
            Ok(c) => c.validate().unwrap_err().to_string(),
        }
    }

    #[test]
    fn errors_name_the_key() {
        assert!(
            err(&MINIMAL.replace("[goal]", "[goal]\nshap = 1")).contains("unknown field `shap`")
        );
        assert!(err(&MINIMAL.replace("line:2", "line:3"))
            .starts_with("goal.shape: `line:3` has 3 slots but 2 robots"));
        assert!(err(&MINIMAL.replace("\"p12\"", "\"p11\"")).starts_with("robot[1].name"));
        assert!(
            err(&MINIMAL.replace("127.0.0.12:47000", "127.0.0.11:47000"))
                .starts_with("robot[1].address")
        );
        assert!(err(&MINIMAL.replace("kind = \"pilot\"", "kind = \"pilot\"\ncalibration = { k_v = -1.0, k_omega = 0.01, m_min = 60, m_max = 250 }")).starts_with("robot[0].calibration: k_v"));
        assert!(
            err(&format!("{MINIMAL}\n[control.align]\nk_bias = 3.0\n")).contains("align.k_bias")
        );
        assert!(err(&MINIMAL.replace(
            "shape = \"line:2\"",
            "shape = \"line:2\"\npin_pilots = \"front,back\""
        ))
        .starts_with("goal.pin_pilots"));
        assert!(err(&format!(
            "{MINIMAL}\n[network]\ncontrol_socket = \"0.0.0.0:51050\"\n"
        ))
        .starts_with("network.control_socket"));
        assert!(err(&format!(
            "{MINIMAL}\n[safety]\narena = [[1.0, 0.0], [0.0, 1.0]]\n"
        ))
        .starts_with("safety.arena"));
        assert!(
            err(&MINIMAL.replace("kind = \"pilot\"", "kind = \"pirate\""))
                .contains("unknown variant `pirate`")
        );
    }

    /// A key removed since an earlier build: a lab file naming it is
    /// refused with the key, a recording's configuration reads without it.
    #[test]
    fn removed_keys_are_refused_in_a_lab_file_and_dropped_from_a_recording() {
        // the key and the message of the refusal of `text`
        let refused = |text: &str| match LabConfig::from_toml(text) {
            Err(ConfigError::Invalid { key, message }) => (key, message),
            other => panic!("{other:?}"),
        };
        let old = format!("{MINIMAL}\n[control]\nside_press = 0.05\nk_rho = 2.0\n");
        let (key, message) = refused(&old);
        assert_eq!(key, "control.side_press");
        assert!(message.contains("removed"), "{message}");
        let staged = old.replace("side_press = 0.05\nk_rho = 2.0", "")
            + "[[mission.stage]]\nkind = \"form\"\ncontrol = { staging_distance = 0.02 }\n";
        assert_eq!(
            refused(&staged).0,
            "mission.stage[0].control.staging_distance"
        );
        // a key of the flat table of earlier builds names its table now
        let flat = format!("{MINIMAL}\n[control]\nk_rho = 2.0\n");
        let (key, message) = refused(&flat);
        assert_eq!(key, "control.k_rho");
        assert!(message.contains("[control.align]"), "{message}");
        // a replaced key names what replaced it
        let slow = format!("{MINIMAL}\n[control]\nslow_distance = 0.03\n");
        let (key, message) = refused(&slow);
        assert_eq!(key, "control.slow_distance");
        assert!(message.contains("[control.barrier]"), "{message}");
        assert!(LabConfig::from_recorded_toml(&slow).is_ok());
        let cfg = LabConfig::from_recorded_toml(&old).unwrap();
        assert_eq!(cfg.control.align.k_rho, 2.0, "the other keys are kept");
        // a 0 that switched a mechanism off is its switch now
        let off = format!("{MINIMAL}\n[control]\nrelease_distance = 0.0\ngive_way_margin = 0.02\n");
        let cfg = LabConfig::from_recorded_toml(&off).unwrap();
        assert!(!cfg.control.release.enabled);
        assert_eq!(
            cfg.control.release.release_distance,
            ControlParams::default().release.release_distance
        );
        assert!(cfg.control.give_way.enabled);
        assert_eq!(cfg.control.give_way.give_way_margin, 0.02);
        assert!(LabConfig::from_recorded_toml(&staged).is_ok());
    }

    #[test]
    fn gains_to_try_come_from_a_control_table() {
        let dir = std::env::temp_dir().join(format!("puzzleswarm-control-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let good = dir.join("good.toml");
        std::fs::write(&good, "[control.align]\nk_rho = 3.0\n").unwrap();
        let p = LabConfig::control_from_file(&good).unwrap();
        assert_eq!(p.align.k_rho, 3.0);
        assert_eq!(p.align.k_alpha, ControlParams::default().align.k_alpha);
        let none = dir.join("none.toml");
        std::fs::write(&none, "[goal]\nshape = \"line:2\"\n").unwrap();
        assert!(LabConfig::control_from_file(&none)
            .unwrap_err()
            .to_string()
            .contains("no [control] table"));
        let bad = dir.join("bad.toml");
        std::fs::write(&bad, "[control]\nk_rhoo = 3.0\n").unwrap();
        assert!(LabConfig::control_from_file(&bad)
            .unwrap_err()
            .to_string()
            .contains("k_rhoo"));
        let _ = std::fs::remove_dir_all(&dir);
    }
}
