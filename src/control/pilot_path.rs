//! A pilot's coarse move to a pre-dock pose (issue #24's pilot rule: about
//! precision, not motion): a path of arcs and straights, driven forward and
//! backward, no tighter than the turns the pilot's feasibility region
//! allows, inside the arena and clear of the other robots; and its
//! following on the mocap, planned again when the pilot drifts off it.
//!
//! The candidates are the Reeds–Shepp words between the two poses (Reeds
//! and Shepp, "Optimal paths for a car that goes both forwards and
//! backwards", 1990), from the `reeds_shepp` crate. Each is integrated here
//! and kept only if it ends at the goal and every sample of it keeps the
//! pilot's body inside the arena and `clearance` away from every obstacle;
//! the shortest kept one wins, each cusp counted as `cusp_cost` metres
//! (a cusp is a stop and a start at the start-up PWM).

use super::align::{pure_pursuit, Way};
use crate::geometry::{wrap_angle, PlacedSquare, Pose};
use crate::robot::RobotSpec;
use reeds_shepp_lib as rs;
use serde::{Deserialize, Serialize};

/// Gains of a pilot's own move to its slot (`[control.pilot]`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PilotParams {
    /// The path's arcs are this many times wider than the tightest turn
    /// the pilot can make at its top speed ([`turn_radius`]): headroom for
    /// the feedback, ≥ 1.
    pub radius_margin: f64,
    /// The pre-dock pose lies this far (m) out along the slot's axis; the
    /// last straight stretch from there is driven on the axis.
    pub standoff: f64,
    /// Before its pair's turn the pilot waits this far (m) out along its
    /// slot's axis, out of the way of the robots docking before it.
    pub wait_standoff: f64,
    /// Gap kept from every other robot's body along the path, m.
    pub clearance: f64,
    /// Length a cusp costs in the choice of path, m.
    pub cusp_cost: f64,
    /// Distance ahead the follower steers to, m.
    pub lookahead: f64,
    /// The pre-dock pose counts as reached within this distance (m) ...
    pub arrive: f64,
    /// ... and this heading error, rad.
    pub arrive_heading: f64,
    /// Further than this (m) from the path, or from the axis on the last
    /// stretch, the pilot plans a new path from where it is.
    pub off_path: f64,
    /// When no path is clear, planning is tried again after this long, s;
    /// a pilot that has waited this long three times over for a robot on
    /// its path plans a new one round it.
    pub retry_after: f64,
    /// The pilot waits while another robot's body is nearer than this (m)
    /// to where its body will be over the next `yield_ahead` of its path.
    pub yield_gap: f64,
    /// How far along its path (m) a pilot looks for robots in its way.
    pub yield_ahead: f64,
    /// After this many searches in a row that found no clear path, the
    /// operator is asked to put the pilot at its pose by hand (the `place`
    /// step: `place-pilot` event, `ctl status`), ≥ 1.
    pub place_after: u32,
}

impl Default for PilotParams {
    fn default() -> Self {
        PilotParams {
            radius_margin: 1.25,
            standoff: 0.25,
            wait_standoff: 0.4,
            clearance: 0.02,
            cusp_cost: 0.3,
            lookahead: 0.1,
            arrive: 0.015,
            arrive_heading: 0.06,
            off_path: 0.05,
            retry_after: 1.0,
            yield_gap: 0.01,
            yield_ahead: 0.15,
            place_after: 5,
        }
    }
}

impl PilotParams {
    /// Checks the gains; the error names the key.
    pub fn validate(&self) -> Result<(), String> {
        use crate::control::params::{check_non_negative, check_positive};
        if !(self.radius_margin.is_finite() && self.radius_margin >= 1.0) {
            return Err(format!(
                "control.pilot.radius_margin = {} must be at least 1",
                self.radius_margin
            ));
        }
        check_positive(
            "control.pilot",
            &[
                ("standoff", self.standoff),
                ("wait_standoff", self.wait_standoff),
                ("lookahead", self.lookahead),
                ("arrive", self.arrive),
                ("arrive_heading", self.arrive_heading),
                ("off_path", self.off_path),
                ("retry_after", self.retry_after),
                ("yield_ahead", self.yield_ahead),
            ],
        )?;
        check_non_negative(
            "control.pilot",
            &[
                ("clearance", self.clearance),
                ("cusp_cost", self.cusp_cost),
                ("yield_gap", self.yield_gap),
            ],
        )?;
        if self.place_after == 0 {
            return Err("control.pilot.place_after must be at least 1".into());
        }
        if self.arrive >= self.off_path {
            return Err("control.pilot.arrive must be below control.pilot.off_path".into());
        }
        Ok(())
    }

    /// The path settings for pilot `spec` driving at `v` (m/s).
    pub fn path_settings(&self, spec: &RobotSpec, v: f64) -> PathSettings {
        PathSettings {
            radius: self.radius_margin * turn_radius(spec, v),
            clearance: self.clearance,
            cusp_cost: self.cusp_cost,
            step: 0.01,
        }
    }

    /// The follower's tolerances.
    pub fn follow_settings(&self) -> FollowSettings {
        FollowSettings {
            lookahead: self.lookahead,
            arrive: self.arrive,
            arrive_heading: self.arrive_heading,
            off_path: self.off_path,
        }
    }
}

/// How paths are chosen ([`PilotParams::path_settings`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PathSettings {
    /// Turning radius of every arc, m.
    pub radius: f64,
    /// Gap kept from every obstacle's body along the whole path, m.
    pub clearance: f64,
    /// Length a cusp costs in the choice, m.
    pub cusp_cost: f64,
    /// Distance between the samples checked, m.
    pub step: f64,
}

/// Where a path may go.
#[derive(Debug, Clone, Copy)]
pub struct Workspace<'a> {
    /// `[[x_min, y_min], [x_max, y_max]]` (m) the body must stay inside.
    pub arena: Option<[[f64; 2]; 2]>,
    /// Side of every robot's square body, m.
    pub side: f64,
    /// Bodies to keep `clearance` from.
    pub obstacles: &'a [Pose],
}

/// The tightest turn (radius, m) a robot driving at `v` (m/s, ≠ 0) can
/// make: the region's (v/ω on its O–A edge), or wider where the inner
/// wheel would fall below the start-up PWM. With both wheels at least
/// `M_min` and `S = 2|v|/k_v` their sum (Eq. 10), `|ω|/|v| ≤ 2·k_ω/k_v ·
/// (S − 2·M_min)/S`: a pilot of the paper turns no tighter than about 1 m
/// at its top speed, and not at all at its start-up speed.
pub fn turn_radius(spec: &RobotSpec, v: f64) -> f64 {
    let c = &spec.calibration;
    let sum = 2.0 * v.abs() / c.k_v;
    let m_min = f64::from(c.m_min.max(0));
    let by_pwm = 2.0 * c.k_omega / c.k_v * ((sum - 2.0 * m_min) / sum).max(0.0);
    let kappa = by_pwm.min(spec.region.slope_start());
    if kappa > 0.0 {
        1.0 / kappa
    } else {
        f64::INFINITY
    }
}

/// One piece of a path: a straight or an arc of one curvature, driven one
/// way.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Segment {
    /// Forward or backing up.
    pub way: Way,
    /// ω/v along it, 1/m (+: the left turn of a robot driving forward).
    pub curvature: f64,
    /// Distance travelled, m (≥ 0).
    pub length: f64,
}

impl Segment {
    /// The pose after travelling `l` (m) of this segment from `from`.
    pub fn advance(&self, from: &Pose, l: f64) -> Pose {
        let d = self.way.sign() * l;
        let turn = self.curvature * d;
        if turn.abs() < 1e-9 {
            let (s, c) = from.theta.sin_cos();
            return Pose::new(from.x + d * c, from.y + d * s, from.theta);
        }
        let r = 1.0 / self.curvature;
        let (s0, c0) = from.theta.sin_cos();
        let (s1, c1) = (from.theta + turn).sin_cos();
        Pose::new(
            from.x + r * (s1 - s0),
            from.y - r * (c1 - c0),
            wrap_angle(from.theta + turn),
        )
    }
}

/// A path from `start`: segments driven one after the other.
#[derive(Debug, Clone, PartialEq)]
pub struct PilotPath {
    /// Where it starts.
    pub start: Pose,
    /// What it drives.
    pub segments: Vec<Segment>,
}

impl PilotPath {
    /// Distance travelled, m.
    pub fn length(&self) -> f64 {
        self.segments.iter().map(|s| s.length).sum()
    }

    /// Changes of way (stops and starts) along it.
    pub fn cusps(&self) -> usize {
        self.segments
            .windows(2)
            .filter(|w| w[0].way != w[1].way)
            .count()
    }

    /// The pose at the start of each segment, and the end pose last.
    pub fn corners(&self) -> Vec<Pose> {
        let mut out = vec![self.start];
        for s in &self.segments {
            let last = *out.last().expect("starts with the start");
            out.push(s.advance(&last, s.length));
        }
        out
    }

    /// Where it ends.
    pub fn end(&self) -> Pose {
        *self.corners().last().expect("never empty")
    }

    /// Poses along it at most `step` (m) apart, each with its segment, the
    /// end included.
    pub fn samples(&self, step: f64) -> Vec<(usize, Pose)> {
        let corners = self.corners();
        let mut out = vec![(0, self.start)];
        for (k, s) in self.segments.iter().enumerate() {
            let n = (s.length / step).ceil().max(1.0) as usize;
            for i in 1..=n {
                out.push((k, s.advance(&corners[k], s.length * i as f64 / n as f64)));
            }
        }
        out
    }
}

/// A workspace with its obstacles' bodies placed once, for the many
/// samples of a search.
struct Placed<'a> {
    space: &'a Workspace<'a>,
    bodies: Vec<PlacedSquare>,
}

impl<'a> Placed<'a> {
    fn new(space: &'a Workspace<'a>) -> Self {
        let bodies = space
            .obstacles
            .iter()
            .map(|o| PlacedSquare::new(space.side, o))
            .collect();
        Placed { space, bodies }
    }

    /// Whether some obstacle k is nearer than `gaps(k)` (m) to the body at
    /// `p`.
    fn nearer(&self, p: &Pose, gaps: impl Fn(usize) -> f64) -> bool {
        let me = PlacedSquare::new(self.space.side, p);
        self.bodies
            .iter()
            .enumerate()
            .any(|(k, b)| me.separation(b) < gaps(k))
    }

    /// Whether the body at `p` is inside the arena and at least `gaps(k)`
    /// (m) from obstacle k.
    fn clear_by(&self, p: &Pose, gaps: impl Fn(usize) -> f64) -> bool {
        if let Some([lo, hi]) = self.space.arena {
            let h = self.space.side / 2.0;
            let corners = p.transform_points([[h, h], [h, -h], [-h, -h], [-h, h]]);
            if corners
                .iter()
                .any(|c| c[0] < lo[0] || c[1] < lo[1] || c[0] > hi[0] || c[1] > hi[1])
            {
                return false;
            }
        }
        !self.nearer(p, gaps)
    }

    /// Whether the body at `p` is inside the arena and `clearance` from
    /// every obstacle.
    fn clear(&self, p: &Pose, clearance: f64) -> bool {
        self.clear_by(p, |_| clearance)
    }

    /// How near (m) a path from `start` may come to each obstacle:
    /// `clearance`, or where the start is already nearer, what it has less
    /// a millimetre (a pilot beside a robot may drive away from it, not
    /// closer).
    fn allowed_gaps(&self, start: &Pose, clearance: f64) -> Vec<f64> {
        let me = PlacedSquare::new(self.space.side, start);
        self.bodies
            .iter()
            .map(|b| clearance.min(me.separation(b) - 0.001))
            .collect()
    }

    /// The first of `words` (all from one start) whose samples all stay in
    /// the workspace ([`Placed::allowed_gaps`]).
    fn first_clear(&self, words: Vec<PilotPath>, settings: &PathSettings) -> Option<PilotPath> {
        let gaps = self.allowed_gaps(&words.first()?.start, settings.clearance);
        words.into_iter().find(|p| {
            p.samples(settings.step)
                .iter()
                .all(|(_, q)| self.clear_by(q, |k| gaps[k]))
        })
    }
}

/// Whether any of `space`'s obstacles is nearer than `gap` (m) to the
/// body at any of `poses`, ahead of a pilot at `now` (an obstacle already
/// nearer than `gap` only if it gets nearer still).
pub fn in_the_way(now: &Pose, poses: &[Pose], space: &Workspace, gap: f64) -> bool {
    let placed = Placed::new(space);
    let gaps = placed.allowed_gaps(now, gap);
    poses.iter().any(|p| placed.nearer(p, |k| gaps[k]))
}

/// The Reeds–Shepp words from `start` to `goal` at `radius`, as paths that
/// really end at `goal` (each word is integrated and checked).
pub fn candidates(start: Pose, goal: Pose, radius: f64) -> Vec<PilotPath> {
    let scale = |p: &Pose| rs::Pose {
        x: p.x / radius,
        y: p.y / radius,
        theta_degree: p.theta.to_degrees(),
    };
    rs::get_all_paths(scale(&start), scale(&goal))
        .into_iter()
        .map(|word| PilotPath {
            start,
            segments: word
                .iter()
                .map(|e| Segment {
                    way: match e.gear {
                        rs::Gear::Forward => Way::Forward,
                        rs::Gear::Backwards => Way::Backward,
                    },
                    curvature: match e.steering {
                        rs::Steering::Left => 1.0 / radius,
                        rs::Steering::Right => -1.0 / radius,
                        rs::Steering::Straight => 0.0,
                    },
                    length: e.param.abs() * radius,
                })
                .collect(),
        })
        .filter(|p| {
            let e = p.end();
            p.length().is_finite()
                && e.distance(&goal) < 1e-6 * radius.max(1.0)
                && wrap_angle(e.theta - goal.theta).abs() < 1e-6
        })
        .collect()
}

/// Spacing of the grid of via poses tried when no single word is clear, m.
const VIA_STEP: f64 = 0.25;
/// Headings of the via poses (evenly spaced over the circle).
const VIA_HEADINGS: usize = 4;
/// Via poses whose pair of words is checked, cheapest first: enough to
/// find a way round a crowded middle, few enough to stay a few ms.
const VIA_TRIED: usize = 48;
/// Without an arena, via poses lie within this of the start, m.
const VIA_REACH: f64 = 1.0;

/// The cheapest path from `start` to `goal` that stays in `space`: one
/// Reeds–Shepp word, or where none is clear (an arena too small for the
/// turn, robots in the way) two words through a via pose of a grid over
/// the arena, which allows up to five cusps. `None` when neither is (then
/// the pilot must be placed by hand, or wait for a clearer scene).
pub fn plan(
    start: Pose,
    goal: Pose,
    settings: &PathSettings,
    space: &Workspace,
) -> Option<PilotPath> {
    if !(settings.radius.is_finite() && settings.radius > 0.0) {
        return None; // a robot that cannot turn at this speed
    }
    let placed = Placed::new(space);
    if let Some(p) = placed.first_clear(sorted_words(start, goal, settings), settings) {
        return Some(p);
    }
    let [lo, hi] = space.arena.unwrap_or([
        [start.x - VIA_REACH, start.y - VIA_REACH],
        [start.x + VIA_REACH, start.y + VIA_REACH],
    ]);
    let cells = |a: f64, b: f64| ((b - a) / VIA_STEP).floor().max(0.0) as usize;
    let mut vias: Vec<(f64, Pose)> = Vec::new();
    for i in 0..=cells(lo[0], hi[0]) {
        for j in 0..=cells(lo[1], hi[1]) {
            for h in 0..VIA_HEADINGS {
                let theta = std::f64::consts::TAU * h as f64 / VIA_HEADINGS as f64;
                let via = Pose::new(
                    lo[0] + VIA_STEP * i as f64,
                    lo[1] + VIA_STEP * j as f64,
                    wrap_angle(theta),
                );
                if !placed.clear(&via, settings.clearance) {
                    continue;
                }
                let best = |a: Pose, b: Pose| {
                    candidates(a, b, settings.radius)
                        .iter()
                        .map(|p| cost(p, settings))
                        .fold(f64::INFINITY, f64::min)
                };
                let c = best(start, via) + best(via, goal);
                if c.is_finite() {
                    vias.push((c, via));
                }
            }
        }
    }
    vias.sort_by(|a, b| a.0.total_cmp(&b.0));
    vias.into_iter().take(VIA_TRIED).find_map(|(_, via)| {
        let a = placed.first_clear(sorted_words(start, via, settings), settings)?;
        let b = placed.first_clear(sorted_words(via, goal, settings), settings)?;
        let mut segments = a.segments;
        segments.extend(b.segments);
        Some(PilotPath { start, segments })
    })
}

/// A path's length plus its cusps' cost, m.
fn cost(p: &PilotPath, settings: &PathSettings) -> f64 {
    p.length() + settings.cusp_cost * p.cusps() as f64
}

/// The words from `a` to `b`, cheapest first.
fn sorted_words(a: Pose, b: Pose, settings: &PathSettings) -> Vec<PilotPath> {
    let mut words = candidates(a, b, settings.radius);
    words.sort_by(|x, y| cost(x, settings).total_cmp(&cost(y, settings)));
    words
}

/// What following a path asks for this tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Follow {
    /// Drive this (v, ω), m/s and rad/s.
    Drive([f64; 2]),
    /// The end is reached: within `arrive` of it.
    Arrived,
    /// Further than `off_path` from the path: plan again from here.
    OffPath,
}

/// Following one path on the mocap: pure pursuit of a point `lookahead`
/// ahead on the segment being driven, the next segment taken when the end
/// of this one is passed.
#[derive(Debug, Clone, PartialEq)]
pub struct Follower {
    path: PilotPath,
    corners: Vec<Pose>,
    segment: usize,
}

/// Tolerances of a [`Follower`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FollowSettings {
    /// Distance ahead of the pilot's foot point it steers to, m.
    pub lookahead: f64,
    /// A segment end counts as passed within this distance, m.
    pub arrive: f64,
    /// ... and the path's end within this heading error too, rad.
    pub arrive_heading: f64,
    /// Further than this from the segment being driven is off the path, m.
    pub off_path: f64,
}

impl Follower {
    /// Starts at the path's first segment.
    pub fn new(path: PilotPath) -> Self {
        let corners = path.corners();
        Follower {
            path,
            corners,
            segment: 0,
        }
    }

    /// Poses of the path from the foot point of a pilot at `pose` on, at
    /// most `step` (m) apart, for `distance` (m) or to the path's end.
    pub fn ahead(&self, pose: &Pose, distance: f64, step: f64) -> Vec<Pose> {
        let mut out = Vec::new();
        let mut left = distance;
        for k in self.segment..self.path.segments.len() {
            let seg = self.path.segments[k];
            let from = self.corners[k];
            let along = if k == self.segment {
                foot(&seg, &from, pose).0
            } else {
                0.0
            };
            let span = (seg.length - along).min(left).max(0.0);
            let n = (span / step).ceil() as usize;
            for i in 0..=n {
                out.push(seg.advance(&from, along + span * i as f64 / n.max(1) as f64));
            }
            left -= span;
            if left <= 0.0 {
                break;
            }
        }
        out
    }

    /// The command for a pilot at `pose` driving at `speed` (m/s, > 0).
    pub fn command(&mut self, pose: &Pose, speed: f64, s: &FollowSettings) -> Follow {
        let last = self.path.segments.len();
        loop {
            if self.segment >= last {
                let end = self.corners[last];
                let e = end.relative(pose);
                let off = e.x.hypot(e.y);
                return if off < s.arrive && wrap_angle(e.theta).abs() < s.arrive_heading {
                    Follow::Arrived
                } else if off > s.off_path {
                    Follow::OffPath
                } else {
                    // Short of the end or past it: straight back onto it.
                    let way = Way::of(e.x);
                    Follow::Drive(pure_pursuit(
                        pose,
                        end.position(),
                        way,
                        speed,
                        s.lookahead.max(e.x.abs()),
                    ))
                };
            }
            let seg = self.path.segments[self.segment];
            let from = self.corners[self.segment];
            let (along, across) = foot(&seg, &from, pose);
            if across > s.off_path {
                return Follow::OffPath;
            }
            if along >= seg.length - s.arrive {
                self.segment += 1;
                continue;
            }
            let carrot = seg.advance(&from, (along + s.lookahead).min(seg.length));
            let carrot = if along + s.lookahead > seg.length {
                // Past the segment's end the carrot runs on along its
                // tangent, so a cusp is driven into straight.
                let over = along + s.lookahead - seg.length;
                let straight = Segment {
                    curvature: 0.0,
                    ..seg
                };
                straight.advance(&carrot, over)
            } else {
                carrot
            };
            return Follow::Drive(pure_pursuit(
                pose,
                carrot.position(),
                seg.way,
                speed,
                s.lookahead,
            ));
        }
    }
}

/// Where the robot at `p` projects onto `seg` driven from `from`: the
/// distance along it (clamped to the segment) and the distance across.
fn foot(seg: &Segment, from: &Pose, p: &Pose) -> (f64, f64) {
    if seg.curvature == 0.0 {
        let local = from.inverse().transform_point(p.position());
        let along = (seg.way.sign() * local[0]).clamp(0.0, seg.length);
        return (along, seg.advance(from, along).distance(p));
    }
    // The arc's centre, and the angle swept from `from` to the robot.
    let r = 1.0 / seg.curvature;
    let (s0, c0) = from.theta.sin_cos();
    let centre = [from.x - r * s0, from.y + r * c0];
    let a0 = (from.y - centre[1]).atan2(from.x - centre[0]);
    let a = (p.y - centre[1]).atan2(p.x - centre[0]);
    let swept = wrap_angle(a - a0) * seg.way.sign() * seg.curvature.signum();
    let along = (swept * r.abs()).clamp(0.0, seg.length);
    (along, seg.advance(from, along).distance(p))
}

#[cfg(test)]
mod tests;
