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
use crate::robot::FeasibilityRegion;
use reeds_shepp_lib as rs;

/// How paths are chosen (`[control.pilot]` gives the radius margin).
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

/// The tightest turn the region allows: radius = v/ω on its O–A edge, m.
pub fn min_turn_radius(region: &FeasibilityRegion) -> f64 {
    1.0 / region.slope_start()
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

/// Whether the body at `p` is inside `space` and `clearance` from every
/// obstacle.
fn clear(p: &Pose, space: &Workspace, clearance: f64) -> bool {
    if let Some([lo, hi]) = space.arena {
        let h = space.side / 2.0;
        let corners = p.transform_points([[h, h], [h, -h], [-h, -h], [-h, h]]);
        if corners
            .iter()
            .any(|c| c[0] < lo[0] || c[1] < lo[1] || c[0] > hi[0] || c[1] > hi[1])
        {
            return false;
        }
    }
    let me = PlacedSquare::new(space.side, p);
    space
        .obstacles
        .iter()
        .all(|o| me.separation(&PlacedSquare::new(space.side, o)) >= clearance)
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

/// The cheapest path from `start` to `goal` that stays in `space`, or
/// `None` when no Reeds–Shepp word does (then the pilot must be placed by
/// hand, or wait for a clearer scene).
pub fn plan(
    start: Pose,
    goal: Pose,
    settings: &PathSettings,
    space: &Workspace,
) -> Option<PilotPath> {
    let mut words = candidates(start, goal, settings.radius);
    let cost = |p: &PilotPath| p.length() + settings.cusp_cost * p.cusps() as f64;
    words.sort_by(|a, b| cost(a).total_cmp(&cost(b)));
    words.into_iter().find(|p| {
        p.samples(settings.step)
            .iter()
            .all(|(_, q)| clear(q, space, settings.clearance))
    })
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

    /// The path followed.
    pub fn path(&self) -> &PilotPath {
        &self.path
    }

    /// The segment being driven.
    pub fn segment(&self) -> usize {
        self.segment
    }

    /// The command for a pilot at `pose` driving at `speed` (m/s, > 0).
    pub fn command(&mut self, pose: &Pose, speed: f64, s: &FollowSettings) -> Follow {
        let last = self.path.segments.len();
        loop {
            if self.segment >= last {
                let end = self.corners[last];
                let e = end.relative(pose);
                return if e.x.hypot(e.y) < s.arrive && wrap_angle(e.theta).abs() < s.arrive_heading
                {
                    Follow::Arrived
                } else if e.x.hypot(e.y) > s.off_path {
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
        return (along, dist_to(seg.advance(from, along), p));
    }
    // The arc's centre, and the angle swept from `from` to the robot.
    let r = 1.0 / seg.curvature;
    let (s0, c0) = from.theta.sin_cos();
    let centre = [from.x - r * s0, from.y + r * c0];
    let a0 = (from.y - centre[1]).atan2(from.x - centre[0]);
    let a = (p.y - centre[1]).atan2(p.x - centre[0]);
    let swept = wrap_angle(a - a0) * seg.way.sign() * seg.curvature.signum();
    let along = (swept * r.abs()).clamp(0.0, seg.length);
    (along, dist_to(seg.advance(from, along), p))
}

fn dist_to(a: Pose, b: &Pose) -> f64 {
    a.distance(b)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::robot::RobotKind;

    fn settings() -> PathSettings {
        PathSettings {
            radius: 0.9,
            clearance: 0.01,
            cusp_cost: 0.2,
            step: 0.01,
        }
    }

    const ARENA: [[f64; 2]; 2] = [[-1.0, -1.0], [1.0, 1.0]];

    /// Every candidate ends at the goal, and no arc is tighter than asked.
    #[test]
    fn words_end_at_the_goal_with_the_radius_asked() {
        let start = Pose::new(0.1, -0.2, 2.0);
        let goal = Pose::new(-0.3, 0.25, -0.4);
        let words = candidates(start, goal, 0.9);
        assert!(words.len() >= 8, "{} words", words.len());
        for w in &words {
            assert!(w.end().distance(&goal) < 1e-6);
            for s in &w.segments {
                assert!(s.curvature.abs() <= 1.0 / 0.9 + 1e-12);
            }
        }
    }

    /// The pilot's region of the paper (Sec. V-A) turns no tighter than
    /// 0.61 m: the planned arcs at the default margin are wider.
    #[test]
    fn the_radius_follows_the_region() {
        let r = min_turn_radius(&FeasibilityRegion::for_kind(RobotKind::Pilot));
        assert!((r - 0.34 / 0.561).abs() < 1e-9, "{r}");
    }

    /// In a 2 m arena, a robot standing on the shortest word's way makes
    /// the plan take another word that keeps the body inside and clear of
    /// it; an arena too small for any word gives no path.
    #[test]
    fn the_path_stays_inside_the_arena_and_clear_of_robots() {
        let start = Pose::new(-0.3, 0.0, 0.0);
        let goal = Pose::new(0.2, 0.3, 1.5);
        let open = Workspace {
            arena: Some(ARENA),
            side: 0.05,
            obstacles: &[],
        };
        let shortest = plan(start, goal, &settings(), &open).expect("a path");
        let samples = shortest.samples(0.01);
        let obstacle = [samples[samples.len() / 2].1];
        let space = Workspace {
            obstacles: &obstacle,
            ..open
        };
        let p = plan(start, goal, &settings(), &space).expect("a path round it");
        assert!(p.length() >= shortest.length());
        assert!(shortest
            .samples(0.01)
            .iter()
            .any(|(_, q)| !clear(q, &space, 0.01)));
        for (_, q) in p.samples(0.005) {
            assert!(clear(&q, &space, 0.0099), "{q:?}");
        }
        let tiny = Workspace {
            arena: Some([[-0.33, -0.03], [0.23, 0.33]]),
            ..open
        };
        assert!(plan(start, goal, &settings(), &tiny).is_none());
    }

    /// A unicycle that follows the path inside the region reaches the end;
    /// one pushed off it is told to plan again.
    #[test]
    fn following_reaches_the_end_and_a_push_asks_for_a_new_path() {
        let region = FeasibilityRegion::for_kind(RobotKind::Pilot);
        let start = Pose::new(0.0, 0.0, 0.0);
        let goal = Pose::new(0.2, 0.3, std::f64::consts::PI);
        let space = Workspace {
            arena: Some(ARENA),
            side: 0.05,
            obstacles: &[],
        };
        let path = plan(start, goal, &settings(), &space).expect("a path");
        let fs = FollowSettings {
            lookahead: 0.08,
            arrive: 0.01,
            arrive_heading: 0.05,
            off_path: 0.05,
        };
        let mut f = Follower::new(path.clone());
        let mut pose = start;
        let mut arrived = false;
        for _ in 0..20_000 {
            match f.command(&pose, 0.1, &fs) {
                Follow::Drive(u) => {
                    let u = region.fit_curvature(u, region.v_max);
                    pose = pose.unicycle_step(u, 0.01);
                }
                Follow::Arrived => {
                    arrived = true;
                    break;
                }
                Follow::OffPath => panic!("drifted off at {pose:?}"),
            }
        }
        assert!(arrived, "ended at {pose:?}, goal {goal:?}");
        let mut f = Follower::new(path);
        let pushed = Pose::new(0.0, 0.2, 0.0);
        assert_eq!(f.command(&pushed, 0.1, &fs), Follow::OffPath);
    }
}
