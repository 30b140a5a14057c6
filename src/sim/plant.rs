//! Randomized plants: each simulated run draws its world, its mocap and
//! every robot's motors from documented ranges (`docs/simulator.md`), so
//! that a controller is measured on plants it was not tuned on.
//!
//! A draw is a pure function of a seed: the same seed gives the same plant,
//! and the draw uses its own random stream, so a run's starts do not change
//! with the plant.

use super::mocap::MocapParams;
use super::world::{Plant, WorldParams};
use crate::robot::Calibration;
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64;
use serde::Serialize;

/// Which plant a simulated run uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum PlantChoice {
    /// The simulator's one nominal plant (`WorldParams::default()`, the
    /// default mocap model, motors within ±3 % of the calibration).
    Nominal,
    /// A plant drawn from [`PlantRanges::default`] by the run's seed.
    #[default]
    Random,
}

impl std::str::FromStr for PlantChoice {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "nominal" => Ok(PlantChoice::Nominal),
            "random" => Ok(PlantChoice::Random),
            other => Err(format!("`{other}`: expected `nominal` or `random`")),
        }
    }
}

/// A closed range `[lo, hi]` a parameter is drawn from uniformly (or
/// log-uniformly, see [`PlantRanges::slip_weight`]).
pub type Range = [f64; 2];

/// The ranges a random plant is drawn from. Each is wider than what one
/// lab's robots show, on purpose: a controller that forms across all of
/// them does not depend on any one plant (the reasons per range are in
/// `docs/simulator.md`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct PlantRanges {
    /// Per run a spread s; each wheel's gain is drawn from 1 ± s.
    pub wheel_gain_spread: Range,
    /// Per run a factor on every robot's configured start-up PWM (M_min);
    /// each robot then differs from it by ±5 %.
    pub m_min_scale: Range,
    /// Motor time constant, s.
    pub motor_tau: Range,
    /// Latch distance of the connection points, m.
    pub latch_distance: Range,
    /// Latch angle (headings equal mod 90° within it), rad.
    pub latch_angle: Range,
    /// Probability that knobs latch by proximity alone (guided in by their
    /// chamfer) rather than only when pressed in.
    pub proximity_latch: f64,
    /// Pull or shear speed that pops a knob out, m/s ...
    pub pop_speed: Range,
    /// ... held this long, s.
    pub pop_time: Range,
    /// Weight of sideways slip against rolling mismatch in an assembly
    /// (drawn log-uniformly).
    pub slip_weight: Range,
    /// Mocap latency, s.
    pub mocap_latency: Range,
    /// Mocap position noise (standard deviation per axis), m; the heading
    /// noise scales with it (0.2 mm ↔ 0.2°).
    pub mocap_noise: Range,
    /// Probability that an object is missing from a mocap frame.
    pub occlusion: Range,
}

impl Default for PlantRanges {
    fn default() -> Self {
        PlantRanges {
            wheel_gain_spread: [0.0, 0.08],
            m_min_scale: [0.6, 1.3],
            motor_tau: [0.02, 0.1],
            latch_distance: [0.002, 0.005],
            latch_angle: [3f64.to_radians(), 8f64.to_radians()],
            proximity_latch: 0.5,
            pop_speed: [0.015, 0.05],
            pop_time: [0.2, 0.5],
            slip_weight: [5.0, 500.0],
            mocap_latency: [0.0, 0.02],
            mocap_noise: [0.0001, 0.0005],
            occlusion: [0.0, 0.02],
        }
    }
}

/// Heading noise per metre of position noise (0.2 mm ↔ 0.2°), rad/m.
const HEADING_PER_POSITION_NOISE: f64 = 0.2 * std::f64::consts::PI / 180.0 / 0.0002;

/// Spread of the plant's k_v and k_ω around the calibration (± fraction),
/// and of the nominal plant's wheel gains.
const NOMINAL_SPREAD: f64 = 0.03;

/// Each robot's start-up PWM differs from the run's scaled value by this
/// (± fraction).
const M_MIN_JITTER: f64 = 0.05;

/// One drawn parameter of a run, for explaining failures: its name and
/// where in its range it fell (0 at the low end, 1 at the high end; a
/// yes/no parameter is 0 or 1).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Drawn {
    /// The parameter (a [`PlantRanges`] field name).
    pub name: &'static str,
    /// The value drawn, in SI units (or 0/1).
    pub value: f64,
    /// Its position in the range, 0–1.
    pub position: f64,
}

/// A run's world and mocap, and how its robots' motors are drawn.
#[derive(Debug, Clone, PartialEq)]
pub struct PlantDraw {
    /// World constants.
    pub world: WorldParams,
    /// Mocap model.
    pub mocap: MocapParams,
    /// The values drawn (empty for the nominal plant).
    pub drawn: Vec<Drawn>,
    wheel_gain_spread: f64,
    m_min_scale: f64,
}

fn uniform(rng: &mut Pcg64, r: Range) -> f64 {
    if r[1] > r[0] {
        rng.random_range(r[0]..=r[1])
    } else {
        r[0]
    }
}

fn position(r: Range, v: f64) -> f64 {
    if r[1] > r[0] {
        ((v - r[0]) / (r[1] - r[0])).clamp(0.0, 1.0)
    } else {
        0.5
    }
}

impl PlantDraw {
    /// The nominal plant: `world` and `mocap` as given, motors within ±3 %.
    pub fn nominal(world: WorldParams, mocap: MocapParams) -> Self {
        PlantDraw {
            world,
            mocap,
            drawn: Vec::new(),
            wheel_gain_spread: NOMINAL_SPREAD,
            m_min_scale: 1.0,
        }
    }

    /// A plant drawn from `ranges` by `seed`; `world` and `mocap` give
    /// everything the ranges do not (body side, rates, gap, ...).
    pub fn random(ranges: &PlantRanges, world: WorldParams, mocap: MocapParams, seed: u64) -> Self {
        let mut rng = Pcg64::seed_from_u64(seed ^ 0x7261_6e64_706c);
        let mut drawn = Vec::new();
        let mut take = |name: &'static str, r: Range, value: Option<f64>| {
            let v = value.unwrap_or_else(|| uniform(&mut rng, r));
            drawn.push(Drawn {
                name,
                value: v,
                position: position(r, v),
            });
            v
        };
        let wheel_gain_spread = take("wheel_gain_spread", ranges.wheel_gain_spread, None);
        let m_min_scale = take("m_min_scale", ranges.m_min_scale, None);
        let mut world = world;
        world.motor_tau = take("motor_tau", ranges.motor_tau, None);
        world.latch_distance = take("latch_distance", ranges.latch_distance, None);
        world.latch_angle = take("latch_angle", ranges.latch_angle, None);
        world.pop_speed = take("pop_speed", ranges.pop_speed, None);
        world.pop_time = take("pop_time", ranges.pop_time, None);
        let mut mocap = mocap;
        mocap.latency = take("mocap_latency", ranges.mocap_latency, None);
        mocap.noise_position = take("mocap_noise", ranges.mocap_noise, None);
        mocap.noise_heading = HEADING_PER_POSITION_NOISE * mocap.noise_position;
        mocap.occlusion = take("occlusion", ranges.occlusion, None);
        // log-uniform: its position is on the log scale
        let ln = [ranges.slip_weight[0].ln(), ranges.slip_weight[1].ln()];
        let ln_slip = take("slip_weight", ln, None);
        world.slip_weight = ln_slip.exp();
        let proximity = rng.random_bool(ranges.proximity_latch.clamp(0.0, 1.0));
        world.press_in = !proximity;
        drawn.push(Drawn {
            name: "proximity_latch",
            value: f64::from(u8::from(proximity)),
            position: f64::from(u8::from(proximity)),
        });
        if let Some(d) = drawn.iter_mut().find(|d| d.name == "slip_weight") {
            d.value = world.slip_weight;
        }
        PlantDraw {
            world,
            mocap,
            drawn,
            wheel_gain_spread,
            m_min_scale,
        }
    }

    /// The draw `choice` asks for.
    pub fn choose(choice: PlantChoice, world: WorldParams, mocap: MocapParams, seed: u64) -> Self {
        match choice {
            PlantChoice::Nominal => Self::nominal(world, mocap),
            PlantChoice::Random => Self::random(&PlantRanges::default(), world, mocap, seed),
        }
    }

    /// A robot's true motors, for a robot configured with `cal`, drawn from
    /// `rng` (the run's own stream, after its starts).
    pub fn robot(&self, cal: &Calibration, rng: &mut Pcg64) -> Plant {
        let mut spread = |s: f64| 1.0 + uniform(rng, [-s, s]);
        let k_v = cal.k_v * spread(NOMINAL_SPREAD);
        let k_omega = cal.k_omega * spread(NOMINAL_SPREAD);
        let gain = [
            spread(self.wheel_gain_spread),
            spread(self.wheel_gain_spread),
        ];
        let jitter = if self.drawn.is_empty() {
            1.0
        } else {
            spread(M_MIN_JITTER)
        };
        let m_min = (cal.m_min as f64 * self.m_min_scale * jitter).round() as i32;
        Plant {
            k_v,
            k_omega,
            m_min: m_min.clamp(1, cal.m_max),
            gain,
            swapped_leads: cal.swap_wheels,
        }
    }

    /// One line naming every value drawn, for a log.
    pub fn describe(&self) -> String {
        if self.drawn.is_empty() {
            return "nominal plant".into();
        }
        let parts: Vec<String> = self
            .drawn
            .iter()
            .map(|d| format!("{}={}", d.name, short(d.value)))
            .collect();
        format!("random plant: {}", parts.join(" "))
    }
}

/// A value with four significant digits.
fn short(v: f64) -> String {
    if v == 0.0 || (1e-3..1e4).contains(&v.abs()) {
        format!("{}", (v * 1e4).round() / 1e4)
    } else {
        format!("{v:.3e}")
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::robot::RobotKind;

    #[test]
    fn a_draw_is_a_function_of_its_seed_and_stays_in_range() {
        let r = PlantRanges::default();
        let a = PlantDraw::random(&r, WorldParams::default(), MocapParams::default(), 5);
        let b = PlantDraw::random(&r, WorldParams::default(), MocapParams::default(), 5);
        assert_eq!(a, b);
        let c = PlantDraw::random(&r, WorldParams::default(), MocapParams::default(), 6);
        assert_ne!(a.world, c.world);
        let mut proximity = 0;
        for seed in 0..200 {
            let d = PlantDraw::random(&r, WorldParams::default(), MocapParams::default(), seed);
            let w = d.world;
            assert!((r.motor_tau[0]..=r.motor_tau[1]).contains(&w.motor_tau));
            assert!((r.latch_distance[0]..=r.latch_distance[1]).contains(&w.latch_distance));
            assert!((r.slip_weight[0]..=r.slip_weight[1] + 1e-9).contains(&w.slip_weight));
            assert!((r.mocap_latency[0]..=r.mocap_latency[1]).contains(&d.mocap.latency));
            proximity += usize::from(!w.press_in);
            assert!(d.drawn.iter().all(|x| (0.0..=1.0).contains(&x.position)));
            let cal = Calibration::for_kind(RobotKind::NonPilot);
            let p = d.robot(&cal, &mut Pcg64::seed_from_u64(seed));
            let lo = (cal.m_min as f64 * 0.6 * 0.95).floor() as i32;
            let hi = (cal.m_min as f64 * 1.3 * 1.05).ceil() as i32;
            assert!((lo..=hi).contains(&p.m_min), "{}", p.m_min);
            assert!(p.gain.iter().all(|g| (0.92..=1.08).contains(g)));
        }
        assert!((60..140).contains(&proximity), "{proximity} of 200");
    }

    #[test]
    fn the_nominal_plant_keeps_the_world_and_the_start_up_pwm() {
        let d = PlantDraw::nominal(WorldParams::default(), MocapParams::default());
        assert_eq!(d.world, WorldParams::default());
        let cal = Calibration::for_kind(RobotKind::Pilot);
        assert_eq!(d.robot(&cal, &mut Pcg64::seed_from_u64(1)).m_min, cal.m_min);
        assert!(d.describe().contains("nominal"));
    }
}
