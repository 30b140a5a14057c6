//! `[mission]` and its `[[mission.stage]]` entries, as a lab writes them.
//!
//! ```toml
//! [mission]
//! stage_time_limit_s = 120        # default per stage
//!
//! [[mission.stage]]
//! kind = "form"                   # shape defaults to [goal].shape
//!
//! [[mission.stage]]
//! kind = "drive"
//! distance_m = 0.3                # or to = [x, y], or time_s = 5
//! speed_m_s = 0.04
//!
//! [[mission.stage]]
//! kind = "decouple"
//! distance_m = 0.03
//! ```

use crate::control::ControlParams;
use crate::geometry::Pose;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// `[mission]`: the stages run in order.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MissionConfig {
    /// Time a stage may take when it sets no `time_limit_s`, s (time with
    /// every robot held by a safety rule does not count).
    #[serde(default = "default_stage_time_limit")]
    pub stage_time_limit_s: f64,
    /// The stages (`[[mission.stage]]`); default one `form` of `[goal]`.
    #[serde(rename = "stage", default = "form_goal")]
    pub stages: Vec<StageConfig>,
}

fn default_stage_time_limit() -> f64 {
    120.0
}

fn form_goal() -> Vec<StageConfig> {
    vec![StageConfig::of(StageKind::Form(FormStage { shape: None }))]
}

impl Default for MissionConfig {
    /// One `form` stage of `[goal]`: what `run` did before missions.
    fn default() -> Self {
        MissionConfig {
            stage_time_limit_s: default_stage_time_limit(),
            stages: form_goal(),
        }
    }
}

impl StageConfig {
    /// A stage of `kind` with the mission's time limit and `[control]`'s gains.
    pub fn of(kind: StageKind) -> Self {
        StageConfig {
            time_limit_s: None,
            control: None,
            kind,
        }
    }
}

/// One `[[mission.stage]]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StageConfig {
    /// This stage's time limit, s (default `mission.stage_time_limit_s`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub time_limit_s: Option<f64>,
    /// Gains of `[control]` that differ in this stage (any key of `[control]`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub control: Option<toml::Table>,
    /// What the stage does.
    #[serde(flatten)]
    pub kind: StageKind,
}

/// What a stage does (`kind = "..."`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case")]
pub enum StageKind {
    /// Form a goal configuration with Alg. 3; done when every goal pair is
    /// connected.
    Form(FormStage),
    /// The assembly drives along its heading, every connection pair kept
    /// by the QP.
    Drive(DriveStage),
    /// The robots separate until every two are a distance apart.
    Decouple(DecoupleStage),
    /// Robots drive to individual poses.
    Goto(GotoStage),
    /// Everyone stopped for a time, or until `ctl resume`.
    Hold(HoldStage),
}

impl StageKind {
    /// The stage's kind as written in the file.
    pub fn name(&self) -> &'static str {
        match self {
            StageKind::Form(_) => "form",
            StageKind::Drive(_) => "drive",
            StageKind::Decouple(_) => "decouple",
            StageKind::Goto(_) => "goto",
            StageKind::Hold(_) => "hold",
        }
    }
}

/// `kind = "form"`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FormStage {
    /// Goal (`line:N`, `mesh:...`, or a file of slot poses); default
    /// `[goal].shape`. Pins and heading come from `[goal]`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub shape: Option<String>,
}

/// `kind = "drive"`: exactly one of `distance_m`, `to` and `time_s`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DriveStage {
    /// Distance along the assembly's heading, m (negative: backwards).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub distance_m: Option<f64>,
    /// Drive until the assembly's centroid reaches this point `[x, y]`, m
    /// (it must lie on the assembly's line of travel).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub to: Option<[f64; 2]>,
    /// Drive for this long, s (forwards; time held does not count).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub time_s: Option<f64>,
    /// Cruise speed, m/s; never below the slowest speed every robot can
    /// drive (10 % above its start-up PWM: about 0.11 m/s for a pilot with
    /// the paper's calibration), or some robots would stand still and pull
    /// the assembly apart.
    #[serde(default = "default_drive_speed")]
    pub speed_m_s: f64,
    /// Done within this distance of the end, m.
    #[serde(default = "default_drive_tolerance")]
    pub tolerance_m: f64,
}

impl DriveStage {
    /// A drive of `distance_m` metres at the default speed.
    pub fn distance(distance_m: f64) -> Self {
        DriveStage {
            distance_m: Some(distance_m),
            to: None,
            time_s: None,
            speed_m_s: default_drive_speed(),
            tolerance_m: default_drive_tolerance(),
        }
    }
}

fn default_drive_speed() -> f64 {
    0.1
}
fn default_drive_tolerance() -> f64 {
    0.003
}

/// `kind = "decouple"`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DecoupleStage {
    /// Done when every two robots' bodies are at least this far apart, m.
    #[serde(default = "default_decouple_distance")]
    pub distance_m: f64,
    /// Speed of the fastest robot once its speed has risen for `ramp_s`,
    /// m/s (see `mission::motion::Decouple`: the others get fractions of
    /// it, a fraction below what the robot can drive is raised to that, and
    /// each is capped by its feasibility region).
    #[serde(default = "default_decouple_speed")]
    pub speed_m_s: f64,
    /// Seconds after which each robot's speed, rising from its start-up
    /// speed, reaches its share of `speed_m_s` (0: at once); it rises on at
    /// that rate, capped by the robot's feasibility region, until the
    /// stage is done, so that knobs let go at about the least pull that
    /// pops them.
    #[serde(default = "default_decouple_ramp")]
    pub ramp_s: f64,
}

impl Default for DecoupleStage {
    fn default() -> Self {
        DecoupleStage {
            distance_m: default_decouple_distance(),
            speed_m_s: default_decouple_speed(),
            ramp_s: default_decouple_ramp(),
        }
    }
}

fn default_decouple_ramp() -> f64 {
    2.0
}

fn default_decouple_distance() -> f64 {
    0.03
}
fn default_decouple_speed() -> f64 {
    0.15
}

/// `kind = "goto"`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GotoStage {
    /// Target pose `[x, y, theta]` (m, rad) per robot name; robots without
    /// one stay where they are.
    pub targets: BTreeMap<String, Pose>,
    /// A robot has arrived within this distance, m ...
    #[serde(default = "default_goto_tolerance")]
    pub tolerance_m: f64,
    /// ... and this heading error, rad.
    #[serde(default = "default_goto_heading")]
    pub heading_tolerance: f64,
}

fn default_goto_tolerance() -> f64 {
    0.01
}
fn default_goto_heading() -> f64 {
    0.1
}

/// `kind = "hold"`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HoldStage {
    /// Hold for this long, s; without it, until `ctl resume`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub time_s: Option<f64>,
}

fn positive(v: f64) -> bool {
    v.is_finite() && v > 0.0
}

impl MissionConfig {
    /// Checks what types alone cannot; `base` is `[control]`, `robots` the
    /// configured robot names. Errors are `(key, message)`.
    pub fn validate(
        &self,
        base: &ControlParams,
        robots: &[String],
    ) -> Result<(), (String, String)> {
        if !positive(self.stage_time_limit_s) {
            return Err((
                "mission.stage_time_limit_s".into(),
                "must be a positive number of seconds".into(),
            ));
        }
        if self.stages.is_empty() {
            return Err((
                "mission.stage".into(),
                "needs at least one [[mission.stage]]".into(),
            ));
        }
        for (k, st) in self.stages.iter().enumerate() {
            let key = |f: &str| format!("mission.stage[{k}].{f}");
            let bad = |f: &str, m: &str| Err((key(f), m.to_string()));
            if st.time_limit_s.is_some_and(|t| !positive(t)) {
                return bad("time_limit_s", "must be a positive number of seconds");
            }
            st.params(base).map_err(|m| (key("control"), m))?;
            match &st.kind {
                StageKind::Form(_) => {}
                StageKind::Drive(d) => {
                    let ends = [d.distance_m.is_some(), d.to.is_some(), d.time_s.is_some()];
                    if ends.iter().filter(|e| **e).count() != 1 {
                        return bad(
                            "distance_m",
                            "a drive needs exactly one of distance_m, to and time_s",
                        );
                    }
                    if d.distance_m.is_some_and(|v| !v.is_finite() || v == 0.0) {
                        return bad("distance_m", "must be a non-zero number of metres");
                    }
                    if d.to.is_some_and(|p| !p.iter().all(|v| v.is_finite())) {
                        return bad("to", "must be [x, y] in metres");
                    }
                    if d.time_s.is_some_and(|t| !positive(t)) {
                        return bad("time_s", "must be a positive number of seconds");
                    }
                    if !positive(d.speed_m_s) {
                        return bad("speed_m_s", "must be a positive speed in m/s");
                    }
                    if !positive(d.tolerance_m) {
                        return bad("tolerance_m", "must be a positive number of metres");
                    }
                }
                StageKind::Decouple(d) => {
                    if !positive(d.distance_m) {
                        return bad("distance_m", "must be a positive number of metres");
                    }
                    if !positive(d.speed_m_s) {
                        return bad("speed_m_s", "must be a positive speed in m/s");
                    }
                    if !(d.ramp_s.is_finite() && d.ramp_s >= 0.0) {
                        return bad("ramp_s", "must be a number of seconds, 0 or more");
                    }
                }
                StageKind::Goto(g) => {
                    if g.targets.is_empty() {
                        return bad("targets", "names no robot");
                    }
                    for (name, p) in &g.targets {
                        if !robots.contains(name) {
                            return Err((
                                key(&format!("targets.{name}")),
                                format!("`{name}` is not a configured robot"),
                            ));
                        }
                        if !(p.x.is_finite() && p.y.is_finite() && p.theta.is_finite()) {
                            return Err((
                                key(&format!("targets.{name}")),
                                "must be [x, y, theta] in m and rad".into(),
                            ));
                        }
                    }
                    if !positive(g.tolerance_m) || !positive(g.heading_tolerance) {
                        return bad("tolerance_m", "tolerances must be positive");
                    }
                }
                StageKind::Hold(h) => {
                    if h.time_s.is_some_and(|t| !positive(t)) {
                        return bad("time_s", "must be a positive number of seconds");
                    }
                }
            }
        }
        Ok(())
    }
}

impl StageConfig {
    /// This stage's gains: `base` with the stage's `control` keys over it
    /// (unknown keys and bad values are errors).
    pub fn params(&self, base: &ControlParams) -> Result<ControlParams, String> {
        match &self.control {
            Some(over) => ControlParams::overlaid(base, over),
            None => Ok(*base),
        }
    }

    /// Time this stage may take, s.
    pub fn time_limit(&self, mission: &MissionConfig) -> f64 {
        self.time_limit_s.unwrap_or(mission.stage_time_limit_s)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(text: &str) -> MissionConfig {
        toml::from_str(text).expect("parses")
    }

    #[test]
    fn stages_parse_with_defaults_and_overrides() {
        let m = parse(
            r#"
            [[stage]]
            kind = "form"
            shape = "mesh:2,2"
            control = { align = { k_rho = 1.5 } }
            [[stage]]
            kind = "drive"
            distance_m = 0.3
            [[stage]]
            kind = "decouple"
            [[stage]]
            kind = "hold"
            "#,
        );
        assert_eq!(m.stages.len(), 4);
        assert_eq!(m.stage_time_limit_s, 120.0);
        let base = ControlParams::default();
        assert_eq!(m.stages[0].params(&base).unwrap().align.k_rho, 1.5);
        // the rest of the stage's table is `[control]`'s, not the default
        let mut tuned = base;
        tuned.align.k_alpha = 2.5;
        assert_eq!(m.stages[0].params(&tuned).unwrap().align.k_alpha, 2.5);
        match &m.stages[1].kind {
            StageKind::Drive(d) => assert_eq!((d.distance_m, d.speed_m_s), (Some(0.3), 0.1)),
            other => panic!("not a drive: {other:?}"),
        }
        m.validate(&base, &["a".into()]).expect("valid");
    }

    #[test]
    fn errors_name_the_stage_and_key() {
        let base = ControlParams::default();
        let names = vec!["p11".to_string()];
        let err = |text: &str| parse(text).validate(&base, &names).unwrap_err();
        let (k, m) = err("[[stage]]\nkind = \"drive\"\ndistance_m = 0.3\ntime_s = 2");
        assert_eq!(k, "mission.stage[0].distance_m");
        assert!(m.contains("exactly one"), "{m}");
        let (k, _) = err("[[stage]]\nkind = \"form\"\ncontrol = { k_rhoo = 1 }");
        assert_eq!(k, "mission.stage[0].control");
        let (k, m) = err("[[stage]]\nkind = \"goto\"\ntargets = { p99 = [0, 0, 0] }");
        assert_eq!(k, "mission.stage[0].targets.p99");
        assert!(m.contains("not a configured robot"), "{m}");
        assert!(toml::from_str::<MissionConfig>("[[stage]]\nkind = \"fly\"").is_err());
        assert!(toml::from_str::<MissionConfig>("[[stage]]\nkind = \"hold\"\nspeed = 1").is_err());
    }
}
