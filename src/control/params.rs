//! Every gain and threshold of the control core, with defaults, one table
//! per mechanism. Deserialises from the `[control]` table of a lab's TOML
//! file (`[control.align]`, `[control.docking]`, ...); unknown keys are
//! errors.

use serde::{Deserialize, Serialize};

/// Gains and thresholds of the configuration controller (Alg. 3), the pair
/// alignment (Eq. 2) and the maintenance QP (Eq. 5–8), one table per
/// mechanism. SI units throughout.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ControlParams {
    /// `[control.coupling]`: see [`CouplingParams`].
    pub coupling: CouplingParams,
    /// `[control.align]`: see [`AlignParams`].
    pub align: AlignParams,
    /// `[control.docking]`: see [`DockingParams`].
    pub docking: DockingParams,
    /// `[control.placing]`: see [`PlacingParams`].
    pub placing: PlacingParams,
    /// `[control.give_way]`: see [`GiveWayParams`].
    pub give_way: GiveWayParams,
    /// `[control.make_way]`: see [`MakeWayParams`].
    pub make_way: MakeWayParams,
    /// `[control.release]`: see [`ReleaseParams`].
    pub release: ReleaseParams,
    /// `[control.qp]`: see [`QpParams`].
    pub qp: QpParams,
    /// `[control.pwm]`: see [`PwmParams`].
    pub pwm: PwmParams,
    /// The start-up PWM learned online (`[control.startup]`,
    /// `drive::startup`).
    pub startup: crate::drive::StartupParams,
    /// Collision avoidance as barrier rows of the QP (`[control.barrier]`,
    /// `control::barrier`).
    pub barrier: crate::control::barrier::BarrierParams,
    /// A pilot's own move to its slot (`[control.pilot]`,
    /// `control::pilot_path`).
    pub pilot: crate::control::pilot_path::PilotParams,
}

/// Couplings judged from the poses (`control::coupling`, Alg. 3 line 14):
/// when a pair counts as connected, and when as broken.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CouplingParams {
    /// Alg. 3 line 14: a pair counts as connected when, averaged over
    /// `connect_window`, its connection points are closer than this (m):
    /// flush, as latched knobs hold them (`control::coupling`) ...
    pub connect_distance: f64,
    /// ... and the robots' relative heading is within this of the goal's (rad) ...
    pub connect_heading: f64,
    /// ... over the last this many seconds of frames.
    pub connect_window: f64,
    /// A connected pair whose points drift further apart than this (m) is
    /// taken as broken ("popped out") and executed again.
    pub break_distance: f64,
}

impl Default for CouplingParams {
    fn default() -> Self {
        CouplingParams {
            connect_distance: 0.001,
            connect_heading: 0.02,
            connect_window: 0.1,
            break_distance: 0.012,
        }
    }
}

/// Eq. 2's gains, θ_bias and the connection bias of Alg. 3 line 11 (`control::align`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AlignParams {
    /// Eq. 2 gain on the distance term (1/s): v = k_rho·(J⁺Δc)_v.
    pub k_rho: f64,
    /// Eq. 2 gain on the heading term (1/s): ω = k_alpha·Δθ.
    pub k_alpha: f64,
    /// θ_bias gain: θ_bias = (k_beta/k_alpha)·β with β the angle between the
    /// target heading and the direction to the target (polar pose control,
    /// negative for stability). 0 switches θ_bias off.
    pub k_beta: f64,
    /// Alg. 3 line 11: weight of the connection bias in the target input.
    pub k_bias: f64,
}

impl Default for AlignParams {
    fn default() -> Self {
        AlignParams {
            k_rho: 1.5,
            k_alpha: 4.0,
            k_beta: -1.5,
            k_bias: 0.3,
        }
    }
}

/// A robot's docking approach: pre-dock, on the axis, insert
/// (`control::align::Approach`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DockingParams {
    /// Docking: distance from the target, along its axis, to which the
    /// pre-dock phase leads a robot (m).
    pub predock_distance: f64,
    /// Docking: pure-pursuit look-ahead of the pre-dock phase (m); the
    /// tightest turn has radius `lookahead / 2`.
    pub lookahead: f64,
    /// Docking: length scale of the insert phase (m): lateral and heading
    /// errors decay over a few of these of travel.
    pub insert_length: f64,
    /// Docking: half-width of the insert corridor at the target (m) ...
    pub corridor_width: f64,
    /// ... growing by this much per metre from the target ...
    pub corridor_slope: f64,
    /// ... for robots within this heading error of the target (rad).
    pub corridor_heading: f64,
    /// Docking: ticks an inserting robot may go without coming
    /// `settle_distance` closer to its target (sitting at it without the
    /// pair completing, or held short of it by a body) before it backs out
    /// and tries again.
    pub settle_ticks: u32,
    /// Docking: along-axis distance that counts as "at the target" (m), and
    /// the progress that restarts the `settle_ticks` count.
    pub settle_distance: f64,
    /// A robot docking nose to tail into a pose that touches another robot
    /// side on steers onto a line this far (m) off the target's axis, away
    /// from that robot, so that its corner does not catch the neighbour's
    /// face on the way in; its knobs take the offset as they latch.
    pub neighbour_clearance: f64,
    /// Whether such a robot grazes the neighbour's face (`graze_speed`).
    pub graze: bool,
    /// ... and, within `graze_gap` (m) of that neighbour's face, closes on
    /// it no faster than this (m/s): passing along the face it grazes it
    /// instead of pressing in, since knobs engage when pushed in (keep it
    /// below the knobs' press speed, 1 mm/s in the simulator). Converging
    /// on its offset line, a robot latched to the neighbour where their
    /// knobs lined up half a body short of its slot.
    pub graze_speed: f64,
    /// See `graze_speed` (m).
    pub graze_gap: f64,
}

impl Default for DockingParams {
    fn default() -> Self {
        DockingParams {
            predock_distance: 0.1,
            lookahead: 0.025,
            insert_length: 0.012,
            corridor_width: 0.004,
            corridor_slope: 0.15,
            corridor_heading: 0.25,
            settle_ticks: 100,
            settle_distance: 0.0005,
            neighbour_clearance: 0.003,
            graze: true,
            graze_speed: 0.0007,
            graze_gap: 0.006,
        }
    }
}

/// A column head placing itself beside the structure (staging).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PlacingParams {
    /// A column head placing itself beside the column it will join is
    /// turned by this much (rad) towards it about its slot's centre, so
    /// that it presses its knobs in sideways at the end of its drive. A
    /// head that latched on the way, and so stands straight, counts as
    /// placed too.
    pub staging_tilt: f64,
    /// A pre-positioned robot counts as in place within this distance (m)
    /// across its axis (along it: twice this at its slot, four times this
    /// at a staging pose, where its column takes the error up later); also
    /// how far off the axis, away from a side neighbour, a head steers in
    /// from an end that already failed and a lone pilot drives its last
    /// stretch ...
    pub place_distance: f64,
    /// ... and this heading error (rad).
    pub place_heading: f64,
}

impl Default for PlacingParams {
    fn default() -> Self {
        PlacingParams {
            staging_tilt: 0.04,
            place_distance: 0.001,
            place_heading: 0.015,
        }
    }
}

/// Lone movers giving way (`control::give_way`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GiveWayParams {
    /// Whether lone movers give way at all.
    pub enabled: bool,
    /// Two lone robots moving at once whose paths, predicted under their
    /// commands for `give_way_horizon`, would bring them within this (m) of
    /// each other: the one further from its target waits (see
    /// `control::give_way`).
    pub give_way_margin: f64,
    /// How far ahead (s) `give_way_margin` predicts the paths.
    pub give_way_horizon: f64,
}

impl Default for GiveWayParams {
    fn default() -> Self {
        GiveWayParams {
            enabled: true,
            give_way_margin: 0.01,
            give_way_horizon: 0.6,
        }
    }
}

/// Idle robots making way (`control::make_way`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MakeWayParams {
    /// Whether idle robots make way at all.
    pub enabled: bool,
    /// An idle lone robot that comes within this (m) of the corridor a
    /// robot docks along drives straight out of it (see
    /// `control::make_way`).
    pub make_way_margin: f64,
}

impl Default for MakeWayParams {
    fn default() -> Self {
        MakeWayParams {
            enabled: true,
            make_way_margin: 0.01,
        }
    }
}

/// Unplanned couplings pulled apart (`control::release`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ReleaseParams {
    /// Whether unplanned couplings are released at all.
    pub enabled: bool,
    /// Two robots Alg. 3 does not hold together whose connection points
    /// stay within this (m) of each other, face to face and aligned, and
    /// not as their goal slots are, count as an unplanned coupling; the
    /// driven side pulls out of it (see `control::release`).
    pub release_distance: f64,
    /// ... after they have sat so for this long, s ...
    pub release_after: f64,
    /// ... driving straight out at this speed, m/s (at least the robot's
    /// start-up speed), until their points are twice `release_distance`
    /// apart.
    pub release_speed: f64,
}

impl Default for ReleaseParams {
    fn default() -> Self {
        ReleaseParams {
            enabled: true,
            release_distance: 0.005,
            release_after: 0.3,
            release_speed: 0.05,
        }
    }
}

/// The maintenance QP (Eq. 5–8) and its time step.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct QpParams {
    /// ε of Eq. 6: how far (per axis, m) the two points of a maintained
    /// connection pair may be apart after the next Δt.
    pub epsilon: f64,
    /// QP weight on the linear-speed error (s²/m²).
    pub weight_v: f64,
    /// QP weight on the turn-rate error (s²/rad²).
    pub weight_omega: f64,
    /// Quadratic penalty on a connection-pair slack (1/m²).
    pub slack_quadratic: f64,
    /// Linear penalty on a connection-pair slack (1/m).
    pub slack_linear: f64,
    /// Iteration cap of the QP solver.
    pub qp_max_iter: u32,
    /// Δt used on the first tick and whenever the measured one is unusable, s.
    pub nominal_dt: f64,
    /// Measured Δt is clamped into [dt_min, dt_max], s.
    pub dt_min: f64,
    /// See `dt_min`.
    pub dt_max: f64,
}

impl Default for QpParams {
    fn default() -> Self {
        QpParams {
            epsilon: 0.004,
            weight_v: 1.0,
            weight_omega: 0.01,
            slack_quadratic: 1e8,
            slack_linear: 1e5,
            qp_max_iter: 50,
            nominal_dt: 0.01,
            dt_min: 0.001,
            dt_max: 0.2,
        }
    }
}

/// Eq. 10's weights of the PWM mapping (`drive`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PwmParams {
    /// Eq. 10 weight μ_v on the linear-speed error of the PWM mapping.
    pub mu_v: f64,
    /// Eq. 10 weight μ_ω on the turn-rate error of the PWM mapping.
    pub mu_omega: f64,
}

impl Default for PwmParams {
    fn default() -> Self {
        PwmParams {
            mu_v: 1.0,
            mu_omega: 0.01,
        }
    }
}

/// The tables of `[control]` that hold the keys of the one flat table of
/// builds before 2026-12-21.
const FORMERLY_FLAT: [&str; 9] = [
    "coupling", "align", "docking", "placing", "give_way", "make_way", "release", "qp", "pwm",
];

/// Each `(key, value)` of the table `table` (`control`, `control.pilot`,
/// ...) must be a finite number above 0; the error names the first that
/// is not.
pub(crate) fn check_positive(table: &str, values: &[(&str, f64)]) -> Result<(), String> {
    match values.iter().find(|(_, v)| !(v.is_finite() && *v > 0.0)) {
        Some((key, v)) => Err(format!("{table}.{key} = {v} must be a positive number")),
        None => Ok(()),
    }
}

/// As [`check_positive`], for values that may also be 0.
pub(crate) fn check_non_negative(table: &str, values: &[(&str, f64)]) -> Result<(), String> {
    match values.iter().find(|(_, v)| !(v.is_finite() && *v >= 0.0)) {
        Some((key, v)) => Err(format!("{table}.{key} = {v} must be zero or positive")),
        None => Ok(()),
    }
}

impl ControlParams {
    /// The table (`align`, `docking`, ...) that `key`, a key of the flat
    /// `[control]` table of earlier builds, moved to; `None` for any other
    /// key.
    pub fn table_of(key: &str) -> Option<&'static str> {
        let tables = toml::Table::try_from(ControlParams::default()).ok()?;
        FORMERLY_FLAT.into_iter().find(|name| {
            tables
                .get(*name)
                .and_then(|t| t.as_table())
                .is_some_and(|t| t.contains_key(key))
        })
    }

    /// `base` with every key of `over` over it, tables merged key by key
    /// (a stage's `control = { qp = { epsilon = 0.003 } }` keeps the rest of
    /// `[control.qp]`); unknown keys and bad values are errors.
    pub fn overlaid(base: &ControlParams, over: &toml::Table) -> Result<ControlParams, String> {
        fn merge(into: &mut toml::Table, over: &toml::Table) {
            for (k, v) in over {
                match (into.get_mut(k), v) {
                    (Some(toml::Value::Table(a)), toml::Value::Table(b)) => merge(a, b),
                    _ => {
                        into.insert(k.clone(), v.clone());
                    }
                }
            }
        }
        let mut table = toml::Table::try_from(base).map_err(|e| e.to_string())?;
        merge(&mut table, over);
        let p: ControlParams = table
            .try_into()
            .map_err(|e: toml::de::Error| e.message().to_string())?;
        p.validate()?;
        Ok(p)
    }

    /// Checks every value is finite and in a sensible range; the error names
    /// the key.
    pub fn validate(&self) -> Result<(), String> {
        let positive = [
            ("qp.epsilon", self.qp.epsilon),
            ("coupling.connect_distance", self.coupling.connect_distance),
            ("coupling.connect_heading", self.coupling.connect_heading),
            ("coupling.connect_window", self.coupling.connect_window),
            ("coupling.break_distance", self.coupling.break_distance),
            ("align.k_rho", self.align.k_rho),
            ("align.k_alpha", self.align.k_alpha),
            ("placing.place_distance", self.placing.place_distance),
            ("docking.predock_distance", self.docking.predock_distance),
            ("docking.lookahead", self.docking.lookahead),
            ("docking.insert_length", self.docking.insert_length),
            ("docking.corridor_width", self.docking.corridor_width),
            ("docking.corridor_heading", self.docking.corridor_heading),
            ("docking.settle_distance", self.docking.settle_distance),
            ("placing.place_heading", self.placing.place_heading),
            ("give_way.give_way_horizon", self.give_way.give_way_horizon),
            ("give_way.give_way_margin", self.give_way.give_way_margin),
            ("make_way.make_way_margin", self.make_way.make_way_margin),
            ("release.release_distance", self.release.release_distance),
            ("docking.graze_speed", self.docking.graze_speed),
            ("release.release_after", self.release.release_after),
            ("release.release_speed", self.release.release_speed),
            ("qp.weight_v", self.qp.weight_v),
            ("qp.weight_omega", self.qp.weight_omega),
            ("qp.slack_quadratic", self.qp.slack_quadratic),
            ("qp.nominal_dt", self.qp.nominal_dt),
            ("qp.dt_min", self.qp.dt_min),
            ("qp.dt_max", self.qp.dt_max),
            ("pwm.mu_v", self.pwm.mu_v),
            ("pwm.mu_omega", self.pwm.mu_omega),
        ];
        check_positive("control", &positive)?;
        let non_negative = [
            ("qp.slack_linear", self.qp.slack_linear),
            ("docking.corridor_slope", self.docking.corridor_slope),
            ("placing.staging_tilt", self.placing.staging_tilt),
            (
                "docking.neighbour_clearance",
                self.docking.neighbour_clearance,
            ),
            ("docking.graze_gap", self.docking.graze_gap),
        ];
        check_non_negative("control", &non_negative)?;
        if !(self.align.k_beta.is_finite() && self.align.k_beta <= 0.0) {
            return Err(format!(
                "control.align.k_beta = {} must be zero or negative",
                self.align.k_beta
            ));
        }
        if !(0.0..=1.0).contains(&self.align.k_bias) {
            return Err(format!(
                "control.align.k_bias = {} must be within [0, 1]",
                self.align.k_bias
            ));
        }
        if self.qp.dt_min > self.qp.dt_max {
            return Err("control.qp.dt_min must not exceed control.qp.dt_max".into());
        }
        if self.coupling.break_distance <= self.coupling.connect_distance {
            return Err(
                "control.coupling.break_distance must exceed control.coupling.connect_distance"
                    .into(),
            );
        }
        if self.qp.qp_max_iter == 0 {
            return Err("control.qp.qp_max_iter must be at least 1".into());
        }
        self.barrier.validate()?;
        self.pilot.validate()?;
        self.startup.validate()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_valid_and_unknown_keys_rejected() {
        ControlParams::default().validate().unwrap();
        let p: ControlParams = toml::from_str("[qp]\nepsilon = 0.005").unwrap();
        assert_eq!(p.qp.epsilon, 0.005);
        assert_eq!(p.align.k_rho, ControlParams::default().align.k_rho);
        assert!(toml::from_str::<ControlParams>("[qp]\nepsilonn = 0.005").is_err());
        // a key of the old flat table names no mechanism: an error
        assert!(toml::from_str::<ControlParams>("epsilon = 0.005").is_err());
        let mut bad = ControlParams::default();
        bad.align.k_bias = 2.0;
        assert!(bad.validate().unwrap_err().contains("align.k_bias"));
    }
}
