//! Releasing unplanned couplings (our addition; the paper has none).
//!
//! A robot driving past another one can touch it face to face with headings
//! aligned, and passive knobs then latch whether the plan wanted it or not.
//! The controller cannot see a latch, only poses; but an unplanned coupling
//! shows in them: two robots that Alg. 3 does not hold together sit, for
//! a while, exactly as engaged knobs hold them (connection points
//! coincident, headings equal modulo 90°, face to face), and not as their
//! goal slots relate them. Left alone, the mover drags its accidental
//! partner for good — often the root, which carries every target with it,
//! so the whole formation runs away.
//!
//! The answer the knobs allow is to pull them out: the driven side drives
//! straight away from the touching face (or, side on, shears along it the
//! short way out of the overlap, which pops knobs as well), until the two
//! are clear, and then starts its docking approach again.

use super::align::Way;
use crate::geometry::{face_normal, wrap_angle, wrap_quarter, Pose, RobotBody};
use crate::plan::pairs::min_distance_pair;

/// How long a first release may last before the mover tries its approach
/// again, s (a release that has not separated the two by then starts
/// again, escalated: see [`Release::escalated`]).
pub const RELEASE_TIMEOUT: f64 = 3.0;

/// Each release of the same coupling that did not separate it pulls this
/// much faster than the one before (up to the robot's top speed) ...
const ESCALATION: f64 = 1.5;
/// ... and lasts this much longer (as a fraction of `RELEASE_TIMEOUT`),
/// up to `MAX_DURATION` × `RELEASE_TIMEOUT`.
const LONGER: f64 = 0.5;
/// See `LONGER`.
const MAX_DURATION: f64 = 3.0;

/// Robots in the relation their goal slots give them are not an unplanned
/// coupling: within this much along each axis, m ...
const CONSISTENT_OFFSET: f64 = 0.004;
/// ... and this much of heading, rad.
const CONSISTENT_HEADING: f64 = 0.1;
/// Side on, a robot whose centre is further along the releasing robot's
/// heading than this share of their distance is pulled out the short way
/// along the face, away from it; within it (fully beside), the way it is
/// unclear, and the release undoes the last motion.
const SHEAR_EVEN: f64 = 0.1;
/// Headings count as equal modulo 90° (knobs can engage) within this, rad.
const ENGAGE_HEADING: f64 = 0.1;

/// Whether robots at `a` and `b` sit as engaged knobs hold them, by
/// geometry alone: a connection point of each within `distance` (m) of one
/// of the other, headings equal modulo 90°, face to face. Returns the face
/// normal from `a` to `b`.
pub fn engaged(body: &RobotBody, a: &Pose, b: &Pose, distance: f64) -> Option<[f64; 2]> {
    if !a.within(b, 1.5 * body.side)
        || wrap_quarter(a.theta - b.theta).abs() > ENGAGE_HEADING
        || min_distance_pair(body, a, b).1 > distance
    {
        return None;
    }
    face_normal(body.side, a, b, distance)
}

/// Whether `a` and `b` stand as slots `slot_a` and `slot_b` of the goal do
/// (up to where the whole goal is).
pub fn as_in_goal(a: &Pose, b: &Pose, slot_a: &Pose, slot_b: &Pose) -> bool {
    let have = a.relative(b);
    let want = slot_a.relative(slot_b);
    (have.x - want.x).abs() < CONSISTENT_OFFSET
        && (have.y - want.y).abs() < CONSISTENT_OFFSET
        && wrap_angle(have.theta - want.theta).abs() < CONSISTENT_HEADING
}

/// An assembly pulling out of an unplanned coupling.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Release {
    /// The robot of the releasing assembly that touches `other`.
    pub member: usize,
    /// The robot it is coupled with.
    pub other: usize,
    /// The way the releasing robot pulls out, along its heading.
    pub way: Way,
    /// When the release started, s.
    pub started: f64,
    /// How many releases of this coupling before it did not separate it.
    pub effort: u32,
}

impl Release {
    /// A release of the assembly led by a robot at `leader`, whose
    /// `member` at `member_pose` touches `other` at `other_pose`, while the
    /// leader was asked for linear speed `v`: back away from a robot in
    /// front or behind; side on, shear along the face the short way out of
    /// the overlap (away from where `other` lies along the heading), or,
    /// fully beside it, by undoing the last motion (backward when it stood
    /// still).
    pub fn new(
        leader: &Pose,
        member: usize,
        member_pose: &Pose,
        other: usize,
        other_pose: &Pose,
        v: f64,
        now: f64,
    ) -> Self {
        let d = [other_pose.x - member_pose.x, other_pose.y - member_pose.y];
        let (s, c) = leader.theta.sin_cos();
        let ahead = d[0] * c + d[1] * s;
        let way = if ahead.abs() > SHEAR_EVEN * d[0].hypot(d[1]) {
            Way::of(-ahead)
        } else if v > 0.0 {
            Way::Backward
        } else {
            Way::Forward
        };
        Release {
            member,
            other,
            way,
            started: now,
            effort: 0,
        }
    }

    /// The same release after `effort` releases of this coupling that did
    /// not separate it: knobs stiffer than the first pull assumed get a
    /// harder and longer one.
    pub fn escalated(self, effort: u32) -> Self {
        Release { effort, ..self }
    }

    /// How long this release may last, s.
    pub fn timeout(&self) -> f64 {
        RELEASE_TIMEOUT * (1.0 + LONGER * self.effort as f64).min(MAX_DURATION)
    }

    /// The pull speed of this release, m/s: `base` escalated by its effort,
    /// within [`slowest`, `fastest`].
    pub fn speed(&self, base: f64, slowest: f64, fastest: f64) -> f64 {
        (base * ESCALATION.powi(self.effort as i32))
            .min(fastest)
            .max(slowest)
    }

    /// Whether the two robots' connection points are more than `clear` (m)
    /// apart: the coupling let go.
    pub fn separated(&self, body: &RobotBody, poses: &[Pose], clear: f64) -> bool {
        min_distance_pair(body, &poses[self.member], &poses[self.other]).1 > clear
    }

    /// Whether the release is over at `now`: separated (see
    /// [`Release::separated`]), or it timed out.
    pub fn finished(&self, body: &RobotBody, poses: &[Pose], clear: f64, now: f64) -> bool {
        now - self.started > self.timeout() || self.separated(body, poses, clear)
    }

    /// The command of the releasing leader: straight, at `speed` (m/s).
    pub fn command(&self, speed: f64) -> [f64; 2] {
        [self.way.sign() * speed, 0.0]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn body() -> RobotBody {
        RobotBody::new(0.05)
    }

    #[test]
    fn engaged_needs_aligned_faces_and_coincident_points() {
        let b = body();
        let a = Pose::new(0.0, 0.0, 0.0);
        // nose to tail, touching: engaged, normal along +x
        let n = engaged(&b, &a, &Pose::new(0.05, 0.0, 0.0), 0.005).unwrap();
        assert!((n[0] - 1.0).abs() < 1e-9 && n[1].abs() < 1e-9);
        // turned by 90°: still engaged (knobs on every face)
        assert!(engaged(
            &b,
            &a,
            &Pose::new(0.0, 0.05, std::f64::consts::FRAC_PI_2),
            0.005
        )
        .is_some());
        // 1 cm apart, turned 20°, or corner to corner: not engaged
        assert!(engaged(&b, &a, &Pose::new(0.06, 0.0, 0.0), 0.005).is_none());
        assert!(engaged(&b, &a, &Pose::new(0.05, 0.0, 0.35), 0.005).is_none());
        assert!(engaged(&b, &a, &Pose::new(0.05, 0.05, 0.0), 0.005).is_none());
    }

    #[test]
    fn goal_relation_is_up_to_where_the_goal_is() {
        let (s0, s1) = (Pose::new(0.0, 0.0, 0.0), Pose::new(-0.05, 0.0, 0.0));
        let a = Pose::new(1.0, 2.0, 1.0);
        let right = a.compose(&s0.relative(&s1));
        assert!(as_in_goal(&a, &right, &s0, &s1));
        // side by side instead of nose to tail: not as in the goal
        let wrong = a.compose(&Pose::new(0.0, 0.05, 0.0));
        assert!(!as_in_goal(&a, &wrong, &s0, &s1));
    }

    #[test]
    fn a_release_backs_away_from_what_it_hit_and_shears_side_on() {
        let me = Pose::new(0.0, 0.0, 0.0);
        // hit something in front: back off
        let r = Release::new(&me, 0, &me, 1, &Pose::new(0.05, 0.0, 0.0), 0.05, 0.0);
        assert_eq!(r.command(0.05), [-0.05, 0.0]);
        // something behind while reversing: drive forward
        let r = Release::new(&me, 0, &me, 1, &Pose::new(-0.05, 0.0, 0.0), -0.05, 0.0);
        assert_eq!(r.way, Way::Forward);
        // side on half a body behind, while driving backwards: shear
        // forwards, out of the overlap, not on along the face
        let half_behind = Pose::new(-0.025, 0.05, 0.0);
        let r = Release::new(&me, 0, &me, 1, &half_behind, -0.05, 0.0);
        assert_eq!(r.way, Way::Forward);
        // half a body ahead: backwards, whichever way it drove
        let r = Release::new(&me, 0, &me, 1, &Pose::new(0.025, -0.05, 0.0), 0.05, 0.0);
        assert_eq!(r.way, Way::Backward);
        // fully beside while driving forward: shear backwards
        let r = Release::new(&me, 0, &me, 1, &Pose::new(0.0, 0.05, 0.0), 0.05, 0.0);
        assert_eq!(r.way, Way::Backward);
        let b = body();
        let poses = [me, Pose::new(0.05, 0.0, 0.0)];
        assert!(!r.finished(&b, &poses, 0.01, 1.0));
        assert!(r.finished(&b, &poses, 0.01, RELEASE_TIMEOUT + 0.1));
        let apart = [me, Pose::new(0.07, 0.0, 0.0)];
        assert!(r.finished(&b, &apart, 0.01, 1.0));
    }

    #[test]
    fn a_release_that_did_not_separate_is_followed_by_a_harder_longer_one() {
        let me = Pose::new(0.0, 0.0, 0.0);
        let first = Release::new(&me, 0, &me, 1, &Pose::new(0.05, 0.0, 0.0), 0.05, 0.0);
        let speeds: Vec<f64> = (0..5)
            .map(|k| first.escalated(k).speed(0.05, 0.04, 0.2))
            .collect();
        assert_eq!(speeds[0], 0.05);
        assert!(speeds.windows(2).all(|w| w[1] >= w[0]), "{speeds:?}");
        assert!(speeds[2] > 0.1 && speeds[4] == 0.2, "capped: {speeds:?}");
        assert!(first.escalated(2).timeout() > first.timeout());
        assert!(first.escalated(20).timeout() <= MAX_DURATION * RELEASE_TIMEOUT);
    }
}
