//! A recording's `puzzleswarm.run` metadata, typed: what recorded the run,
//! with which configuration and build. In the MCAP file it is a string map
//! (the keys are the field names; other keys are kept in `extra`).

use crate::config::LabConfig;
use std::collections::BTreeMap;

/// What a recording says about its run.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct RunMetadata {
    /// The command that recorded it: `run`, `demo`, `record`,
    /// `calibrate-sweep` (empty if the file does not say).
    pub command: String,
    /// The effective lab configuration, TOML.
    pub config: Option<String>,
    /// The robot a calibration sweep drove.
    pub robot: Option<String>,
    /// The build that recorded it (the writer sets it).
    pub version: Option<String>,
    /// When recording started, ns since the Unix epoch (the writer sets it).
    pub start_unix_ns: Option<u64>,
    /// `recover` salvaged the file from an unfinished one: why it was.
    pub recovered: Option<String>,
    /// Anything else, by name (the demo's `seed`, `goal`, `pilots`).
    pub extra: BTreeMap<String, String>,
}

impl RunMetadata {
    /// A run of `command` with `cfg` in effect.
    pub fn new(command: &str, cfg: &LabConfig) -> Self {
        RunMetadata {
            command: command.to_string(),
            config: Some(cfg.to_toml()),
            ..Default::default()
        }
    }

    /// With the robot a calibration sweep drives.
    pub fn with_robot(mut self, robot: &str) -> Self {
        self.robot = Some(robot.to_string());
        self
    }

    /// With one more named value.
    pub fn with(mut self, key: &str, value: impl ToString) -> Self {
        self.extra.insert(key.to_string(), value.to_string());
        self
    }

    /// The string map stored in the file.
    pub fn to_map(&self) -> BTreeMap<String, String> {
        let mut m = self.extra.clone();
        if !self.command.is_empty() {
            m.insert("command".into(), self.command.clone());
        }
        let optional = [
            ("config", self.config.clone()),
            ("robot", self.robot.clone()),
            ("version", self.version.clone()),
            ("start_unix_ns", self.start_unix_ns.map(|t| t.to_string())),
            ("recovered", self.recovered.clone()),
        ];
        for (key, value) in optional {
            if let Some(v) = value {
                m.insert(key.into(), v);
            }
        }
        m
    }

    /// Reads the string map of a file (unknown keys go to `extra`).
    pub fn from_map(mut m: BTreeMap<String, String>) -> Self {
        RunMetadata {
            command: m.remove("command").unwrap_or_default(),
            config: m.remove("config"),
            robot: m.remove("robot"),
            version: m.remove("version"),
            start_unix_ns: m.remove("start_unix_ns").and_then(|t| t.parse().ok()),
            recovered: m.remove("recovered"),
            extra: m,
        }
    }

    /// Whether the file held no run metadata at all.
    pub fn is_empty(&self) -> bool {
        self.to_map().is_empty()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_map_round_trips_and_keeps_unknown_keys() {
        let cfg = LabConfig::from_toml(crate::config::MINIMAL_LAB).unwrap();
        let mut run = RunMetadata::new("calibrate-sweep", &cfg)
            .with_robot("p11")
            .with("seed", 7);
        run.start_unix_ns = Some(42);
        let map = run.to_map();
        assert_eq!(map["command"], "calibrate-sweep");
        assert_eq!(map["robot"], "p11");
        assert_eq!(map["seed"], "7");
        assert_eq!(RunMetadata::from_map(map), run);
        assert!(RunMetadata::from_map(BTreeMap::new()).is_empty());
    }
}
