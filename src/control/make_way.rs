//! Idle robots making way (our addition; the paper's robots are never in
//! each other's way in its experiments).
//!
//! A docking robot comes into its target pose along a corridor: the target's
//! axis, out to the pre-dock distance on its approach side. An idle robot
//! standing in that corridor blocks it for good: driving through pushes it
//! (and, face on, latches to it), and going round it is impossible when it
//! sits on the axis. So an idle lone robot that stands in an active
//! corridor drives straight out of it, forward or backward, whichever way
//! is shorter, and stops once clear.

use crate::geometry::{separation, Pose};

/// Samples along a corridor.
const STEPS: usize = 24;
/// Furthest an idle robot is sent looking for the way out, m.
const MAX_EXIT: f64 = 0.3;
/// Steps of the exit search.
const EXIT_STEPS: usize = 60;

/// The way a docking robot comes into `target`: body poses from the target
/// out to `length` (m) on `side` (−1 behind, +1 in front) of it.
#[derive(Debug, Clone)]
pub struct Corridor {
    poses: Vec<Pose>,
}

impl Corridor {
    /// The corridor into `target` from `side` over `length` m.
    pub fn new(target: &Pose, side: f64, length: f64) -> Self {
        let poses = (0..=STEPS)
            .map(|k| {
                target.compose(&Pose::new(
                    side * length * k as f64 / STEPS as f64,
                    0.0,
                    0.0,
                ))
            })
            .collect();
        Corridor { poses }
    }

    /// Whether a body of side `body_side` at `p` comes within `margin` (m)
    /// of a body anywhere along the corridor.
    pub fn blocked_by(&self, body_side: f64, p: &Pose, margin: f64) -> bool {
        self.poses
            .iter()
            .any(|q| q.distance(p) < 2.0 * body_side && separation(body_side, q, p) < margin)
    }
}

/// For an idle robot at `p` in one of `corridors`: the direction (+1
/// forward, −1 backward) of the shorter straight drive out of all of them,
/// and its length (m); `None` when it is in none, or no straight drive up to
/// 0.3 m gets it out.
pub fn way_out(
    body_side: f64,
    p: &Pose,
    corridors: &[Corridor],
    margin: f64,
) -> Option<(f64, f64)> {
    let blocked = |q: &Pose| corridors.iter().any(|c| c.blocked_by(body_side, q, margin));
    if !blocked(p) {
        return None;
    }
    for k in 1..=EXIT_STEPS {
        let d = MAX_EXIT * k as f64 / EXIT_STEPS as f64;
        for dir in [1.0, -1.0] {
            if !blocked(&p.compose(&Pose::new(dir * d, 0.0, 0.0))) {
                return Some((dir, d));
            }
        }
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_robot_on_the_axis_leaves_by_the_shorter_way() {
        // corridor behind a target at the origin, 0.1 m long
        let c = [Corridor::new(&Pose::new(0.0, 0.0, 0.0), -1.0, 0.1)];
        // across the corridor, facing +y, 2 cm left of the axis: forward out
        let p = Pose::new(-0.05, 0.02, std::f64::consts::FRAC_PI_2);
        let (dir, d) = way_out(0.05, &p, &c, 0.01).unwrap();
        assert_eq!(dir, 1.0);
        // its body clears the corridor by the margin once its centre is 6 cm off the axis
        assert!((d - 0.045).abs() < 1e-9, "{d}");
        // facing −y from the same spot: backward out
        let p = Pose::new(-0.05, 0.02, -std::f64::consts::FRAC_PI_2);
        assert_eq!(way_out(0.05, &p, &c, 0.01).unwrap().0, -1.0);
        // well clear: nothing to do
        assert!(way_out(0.05, &Pose::new(-0.05, 0.2, 0.0), &c, 0.01).is_none());
    }
}
