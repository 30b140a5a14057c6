//! Every gain and threshold of the control core, with defaults. Deserialises
//! from the `[control]` table of a lab's TOML file; unknown keys are errors.

use serde::{Deserialize, Serialize};

/// Gains and thresholds of the configuration controller (Alg. 3), the pair
/// alignment (Eq. 2) and the maintenance QP (Eq. 5–8). SI units throughout.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ControlParams {
    /// ε of Eq. 6: how far (per axis, m) the two points of a maintained
    /// connection pair may be apart after the next Δt.
    pub epsilon: f64,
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
    /// A column head placing itself beside the column it will join is
    /// turned by this much (rad) towards it about its slot's centre, so
    /// that it presses its knobs in sideways at the end of its drive. A
    /// head that latched on the way, and so stands straight, counts as
    /// placed too.
    pub staging_tilt: f64,
    /// A robot docking nose to tail into a pose that touches another robot
    /// side on steers onto a line this far (m) off the target's axis, away
    /// from that robot, so that its corner does not catch the neighbour's
    /// face on the way in; its knobs take the offset as they latch.
    pub neighbour_clearance: f64,
    /// ... and, within `graze_gap` (m) of that neighbour's face, closes on
    /// it no faster than this (m/s): passing along the face it grazes it
    /// instead of pressing in, since knobs engage when pushed in (keep it
    /// below the knobs' press speed, 1 mm/s in the simulator). Converging
    /// on its offset line, a robot latched to the neighbour where their
    /// knobs lined up half a body short of its slot. 0 switches this off.
    pub graze_speed: f64,
    /// See `graze_speed` (m).
    pub graze_gap: f64,
    /// Two lone robots moving at once whose paths, predicted under their
    /// commands for `give_way_horizon`, would bring them within this (m) of
    /// each other: the one further from its target waits (see
    /// `control::give_way`); 0 switches this off.
    pub give_way_margin: f64,
    /// How far ahead (s) `give_way_margin` predicts the paths.
    pub give_way_horizon: f64,
    /// An idle lone robot that comes within this (m) of the corridor a
    /// robot docks along drives straight out of it (see
    /// `control::make_way`); 0 switches this off.
    pub make_way_margin: f64,
    /// Two robots Alg. 3 does not hold together whose connection points
    /// stay within this (m) of each other, face to face and aligned, and
    /// not as their goal slots are, count as an unplanned coupling; the
    /// driven side pulls out of it (see `control::release`). 0 switches
    /// releasing off.
    pub release_distance: f64,
    /// ... after they have sat so for this long, s ...
    pub release_after: f64,
    /// ... driving straight out at this speed, m/s (at least the robot's
    /// start-up speed), until their points are twice `release_distance`
    /// apart.
    pub release_speed: f64,
    /// A pre-positioned robot counts as in place within this distance (m)
    /// across its axis (along it: twice this at its slot, four times this
    /// at a staging pose, where its column takes the error up later) ...
    pub place_distance: f64,
    /// ... and this heading error (rad).
    pub place_heading: f64,
    /// QP weight on the linear-speed error (s²/m²).
    pub weight_v: f64,
    /// QP weight on the turn-rate error (s²/rad²).
    pub weight_omega: f64,
    /// Quadratic penalty on a connection-pair slack (1/m²).
    pub slack_quadratic: f64,
    /// Linear penalty on a connection-pair slack (1/m).
    pub slack_linear: f64,
    /// Δt used on the first tick and whenever the measured one is unusable, s.
    pub nominal_dt: f64,
    /// Measured Δt is clamped into [dt_min, dt_max], s.
    pub dt_min: f64,
    /// See `dt_min`.
    pub dt_max: f64,
    /// Iteration cap of the QP solver.
    pub qp_max_iter: u32,
    /// Eq. 10 weight μ_v on the linear-speed error of the PWM mapping.
    pub mu_v: f64,
    /// Eq. 10 weight μ_ω on the turn-rate error of the PWM mapping.
    pub mu_omega: f64,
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

impl Default for ControlParams {
    fn default() -> Self {
        ControlParams {
            epsilon: 0.004,
            connect_distance: 0.001,
            connect_heading: 0.02,
            connect_window: 0.1,
            break_distance: 0.012,
            k_rho: 1.5,
            k_alpha: 4.0,
            k_beta: -1.5,
            k_bias: 0.3,
            predock_distance: 0.1,
            lookahead: 0.025,
            insert_length: 0.012,
            corridor_width: 0.004,
            corridor_slope: 0.15,
            corridor_heading: 0.25,
            settle_ticks: 100,
            settle_distance: 0.0005,
            staging_tilt: 0.04,
            neighbour_clearance: 0.003,
            graze_speed: 0.0007,
            graze_gap: 0.006,
            give_way_margin: 0.01,
            give_way_horizon: 0.6,
            make_way_margin: 0.01,
            release_distance: 0.005,
            release_after: 0.3,
            release_speed: 0.05,
            place_distance: 0.001,
            place_heading: 0.015,
            weight_v: 1.0,
            weight_omega: 0.01,
            slack_quadratic: 1e8,
            slack_linear: 1e5,
            nominal_dt: 0.01,
            dt_min: 0.001,
            dt_max: 0.2,
            qp_max_iter: 50,
            mu_v: 1.0,
            mu_omega: 0.01,
            startup: crate::drive::StartupParams::default(),
            barrier: crate::control::barrier::BarrierParams::default(),
            pilot: crate::control::pilot_path::PilotParams::default(),
        }
    }
}

impl ControlParams {
    /// Checks every value is finite and in a sensible range; the error names
    /// the key.
    pub fn validate(&self) -> Result<(), String> {
        let positive = [
            ("epsilon", self.epsilon),
            ("connect_distance", self.connect_distance),
            ("connect_heading", self.connect_heading),
            ("connect_window", self.connect_window),
            ("break_distance", self.break_distance),
            ("k_rho", self.k_rho),
            ("k_alpha", self.k_alpha),
            ("place_distance", self.place_distance),
            ("predock_distance", self.predock_distance),
            ("lookahead", self.lookahead),
            ("insert_length", self.insert_length),
            ("corridor_width", self.corridor_width),
            ("corridor_heading", self.corridor_heading),
            ("settle_distance", self.settle_distance),
            ("place_heading", self.place_heading),
            ("give_way_horizon", self.give_way_horizon),
            ("release_after", self.release_after),
            ("release_speed", self.release_speed),
            ("weight_v", self.weight_v),
            ("weight_omega", self.weight_omega),
            ("slack_quadratic", self.slack_quadratic),
            ("nominal_dt", self.nominal_dt),
            ("dt_min", self.dt_min),
            ("dt_max", self.dt_max),
            ("mu_v", self.mu_v),
            ("mu_omega", self.mu_omega),
        ];
        for (key, v) in positive {
            if !(v.is_finite() && v > 0.0) {
                return Err(format!("control.{key} = {v} must be a positive number"));
            }
        }
        let non_negative = [
            ("slack_linear", self.slack_linear),
            ("corridor_slope", self.corridor_slope),
            ("staging_tilt", self.staging_tilt),
            ("neighbour_clearance", self.neighbour_clearance),
            ("graze_speed", self.graze_speed),
            ("graze_gap", self.graze_gap),
            ("release_distance", self.release_distance),
            ("make_way_margin", self.make_way_margin),
            ("give_way_margin", self.give_way_margin),
        ];
        for (key, v) in non_negative {
            if !(v.is_finite() && v >= 0.0) {
                return Err(format!("control.{key} = {v} must be zero or positive"));
            }
        }
        if !(self.k_beta.is_finite() && self.k_beta <= 0.0) {
            return Err(format!(
                "control.k_beta = {} must be zero or negative",
                self.k_beta
            ));
        }
        if !(0.0..=1.0).contains(&self.k_bias) {
            return Err(format!(
                "control.k_bias = {} must be within [0, 1]",
                self.k_bias
            ));
        }
        if self.dt_min > self.dt_max {
            return Err("control.dt_min must not exceed control.dt_max".into());
        }
        if self.break_distance <= self.connect_distance {
            return Err("control.break_distance must exceed control.connect_distance".into());
        }
        if self.qp_max_iter == 0 {
            return Err("control.qp_max_iter must be at least 1".into());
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
        let p: ControlParams = toml::from_str("epsilon = 0.005").unwrap();
        assert_eq!(p.epsilon, 0.005);
        assert_eq!(p.k_rho, ControlParams::default().k_rho);
        assert!(toml::from_str::<ControlParams>("epsilonn = 0.005").is_err());
        let bad = ControlParams {
            k_bias: 2.0,
            ..Default::default()
        };
        assert!(bad.validate().unwrap_err().contains("k_bias"));
    }
}
