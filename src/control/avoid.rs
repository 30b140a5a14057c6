//! Clearance for moving robots: a local, dynamic-window guard on the (v, ω)
//! of every robot Alg. 3 moves (our addition; the paper has none).
//!
//! The paper's Eq. 2 steers each moving robot straight at its target, through
//! whatever stands in the way. In the physics world that is the main cause of
//! failed formations: a mover pushes idle robots (or the root, which carries
//! every target with it) and, touching them face to face with headings nearly
//! aligned, latches to the wrong robot. The guard predicts the robot's path
//! under its command for a short horizon (constant twist) and, if the body
//! would come closer than a margin to another robot, replaces the command by
//! the best clear one from a small grid inside the feasibility region (a
//! dynamic-window search; Fox, Burgard & Thrun 1997): the one ending nearest
//! the point the approach is aiming at. Robots the target pose itself
//! touches are no obstacle while the robot inserts into that pose.

use crate::geometry::{separation, Pose};
use crate::robot::FeasibilityRegion;

/// Settings of the guard.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AvoidSettings {
    /// Body side L, m.
    pub side: f64,
    /// How far ahead the path is predicted, s.
    pub horizon: f64,
    /// Clearance kept to other robots, m.
    pub margin: f64,
    /// Slowest speed the robot really drives, m/s.
    pub min_speed: f64,
}

/// Whether an assembly whose members stand at `members`, all driving at
/// `v` m/s along `heading` (rad), closes on one of `obstacles` that some
/// member's body is already within `within` m of. Over the short look-ahead
/// used here (0.1 s) the turn is left out: each member is moved straight.
pub fn closing_on(
    side: f64,
    members: &[Pose],
    heading: f64,
    v: f64,
    obstacles: &[Pose],
    within: f64,
) -> bool {
    const LOOK_AHEAD_S: f64 = 0.1;
    let (s, c) = heading.sin_cos();
    let step = v * LOOK_AHEAD_S;
    members.iter().any(|p| {
        let ahead = Pose::new(p.x + step * c, p.y + step * s, p.theta);
        obstacles.iter().any(|o| {
            let now = separation(side, p, o);
            now < within && separation(side, &ahead, o) < now
        })
    })
}

/// Steps of the path prediction over the horizon.
const STEPS: usize = 8;

/// Whether driving with twist `u` from `pose` for the horizon keeps the body
/// at least `margin` from every obstacle, or at least never closer to one
/// than it is now (so a robot already inside the margin may back out).
pub fn path_clear(pose: &Pose, u: [f64; 2], obstacles: &[Pose], s: &AvoidSettings) -> bool {
    let now: Vec<f64> = obstacles
        .iter()
        .map(|o| separation(s.side, pose, o))
        .collect();
    let dt = s.horizon / STEPS as f64;
    let mut p = *pose;
    for _ in 0..STEPS {
        p = p.unicycle_step(u, dt);
        for (o, &d0) in obstacles.iter().zip(&now) {
            let d = separation(s.side, &p, o);
            if d < s.margin && d < d0 - 1e-5 {
                return false;
            }
        }
    }
    true
}

/// The command to send: `u0` if its path is clear, otherwise the clear
/// candidate that ends nearest `aim` (ties broken towards turning the way
/// `turn_pref` says, +1 left, −1 right, which the caller keeps between
/// ticks so the robot keeps going round the same side), or a stop.
pub fn guard(
    pose: &Pose,
    u0: [f64; 2],
    aim: [f64; 2],
    obstacles: &[Pose],
    region: &FeasibilityRegion,
    s: &AvoidSettings,
    turn_pref: &mut f64,
) -> [f64; 2] {
    if (u0[0] == 0.0 && u0[1] == 0.0) || path_clear(pose, u0, obstacles, s) {
        return u0;
    }
    let slow = (1.2 * s.min_speed).min(region.v_max);
    let fast = u0[0]
        .abs()
        .clamp(slow, region.v_max.min(2.0 * slow.max(0.04)));
    let mut best: Option<(f64, [f64; 2])> = None;
    for speed in [slow, fast] {
        let w_max = (region.slope_start() * speed)
            .min(region.slope_end() * (region.b_v - speed).max(0.0))
            .min(region.omega_max);
        for dir in [1.0, -1.0] {
            for k in -4..=4 {
                let w = w_max * k as f64 / 4.0;
                let u = [dir * speed, w];
                if !path_clear(pose, u, obstacles, s) {
                    continue;
                }
                let end = pose.unicycle_step(u, s.horizon);
                let mut cost = (end.x - aim[0]).hypot(end.y - aim[1]);
                // keep going round the same side; prefer driving forward
                if w * *turn_pref < 0.0 {
                    cost += 0.2 * s.margin;
                }
                if dir < 0.0 {
                    cost += 0.2 * s.margin;
                }
                if best.is_none_or(|(c, _)| cost < c) {
                    best = Some((cost, u));
                }
            }
        }
    }
    match best {
        Some((_, u)) => {
            if u[1] != 0.0 {
                *turn_pref = u[1].signum();
            }
            u
        }
        None => [0.0, 0.0],
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::robot::RobotKind;

    fn settings() -> AvoidSettings {
        AvoidSettings {
            side: 0.05,
            horizon: 0.6,
            margin: 0.006,
            min_speed: 0.043,
        }
    }

    /// Near a robot and driving at it closes on it; driving away, or the
    /// same drive from further off, does not.
    #[test]
    fn closing_on_needs_both_nearness_and_approach() {
        let me = [Pose::new(0.0, 0.0, 0.0)];
        let ahead = [Pose::new(0.07, 0.0, 0.0)]; // 2 cm clear of my nose
        assert!(closing_on(0.05, &me, 0.0, 0.1, &ahead, 0.03));
        assert!(!closing_on(0.05, &me, 0.0, -0.1, &ahead, 0.03));
        assert!(!closing_on(0.05, &me, 0.0, 0.1, &ahead, 0.01));
        // a member of an assembly counts as much as its leader
        let row = [Pose::new(-0.2, 0.0, 0.0), Pose::new(0.0, 0.0, 0.0)];
        assert!(closing_on(0.05, &row, 0.0, 0.1, &ahead, 0.03));
        // driving past beside it does not close on it
        let beside = [Pose::new(0.0, 0.06, 0.0)];
        assert!(!closing_on(0.05, &me, 0.0, 0.1, &beside, 0.03));
    }

    #[test]
    fn a_clear_command_passes_unchanged() {
        let u = [0.05, 0.3];
        let mut pref = 1.0;
        let region = FeasibilityRegion::for_kind(RobotKind::NonPilot);
        let far = [Pose::new(1.0, 1.0, 0.0)];
        let out = guard(
            &Pose::new(0.0, 0.0, 0.0),
            u,
            [0.3, 0.0],
            &far,
            &region,
            &settings(),
            &mut pref,
        );
        assert_eq!(out, u);
    }

    /// A robot driving at an obstacle straight ahead goes round it and never
    /// touches it, and still gets past it to its aim.
    #[test]
    fn drives_round_an_obstacle_in_the_way() {
        let region = FeasibilityRegion::for_kind(RobotKind::NonPilot);
        let s = settings();
        let obstacle = [Pose::new(0.12, 0.0, 0.4)];
        let aim = [0.3, 0.0];
        let mut p = Pose::new(0.0, 0.0, 0.0);
        let mut pref = 1.0;
        let mut closest = f64::INFINITY;
        for _ in 0..2000 {
            let u0 = [0.06, 2.0 * (aim[1] - p.y) - 1.0 * p.theta];
            let u0 = region.fit_curvature(u0, region.v_max);
            let u = guard(&p, u0, aim, &obstacle, &region, &s, &mut pref);
            p = p.unicycle_step(u, 0.01);
            closest = closest.min(separation(s.side, &p, &obstacle[0]));
            if p.x > 0.25 {
                break;
            }
        }
        assert!(closest > 0.0, "touched the obstacle: {closest}");
        assert!(p.x > 0.25, "never got past: {p:?}");
    }
}
