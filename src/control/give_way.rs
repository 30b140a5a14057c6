//! Moving robots giving way to each other (our addition; the paper has no
//! collision handling).
//!
//! Routes (`control::route`) go round robots where they stand, not where
//! they are going, so two robots driving at once can meet head on. In the
//! physics world those are the hard collisions: one robot at its cruising
//! speed closes slower than a hard contact, two close faster. So every
//! tick, each lone moving robot's path is predicted under its command
//! (constant twist) for a short horizon, and where two paths would bring
//! the bodies within a margin of each other, the robot further from its
//! target waits (stands still) and the other goes by.

use crate::geometry::{separation, Pose};

/// A robot that moves this tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Mover {
    /// Its pose.
    pub pose: Pose,
    /// Its command (v, ω), m/s and rad/s.
    pub twist: [f64; 2],
    /// How far it still has to go, m: the nearer its target, the higher
    /// its right of way.
    pub to_go: f64,
}

/// Settings of the check.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GiveWaySettings {
    /// Body side L, m.
    pub side: f64,
    /// How far ahead paths are predicted, s.
    pub horizon: f64,
    /// Closest two predicted bodies may come, m.
    pub margin: f64,
}

/// Steps of the path prediction over the horizon.
const STEPS: usize = 10;

/// Whether `a` and `b`, each driving on its command, come within the margin
/// of each other over the horizon, closer than they are now.
pub fn paths_meet(a: &Mover, b: &Mover, s: &GiveWaySettings) -> bool {
    let now = separation(s.side, &a.pose, &b.pose);
    let dt = s.horizon / STEPS as f64;
    let (mut pa, mut pb) = (a.pose, b.pose);
    for _ in 0..STEPS {
        pa = pa.unicycle_step(a.twist, dt);
        pb = pb.unicycle_step(b.twist, dt);
        let d = separation(s.side, &pa, &pb);
        if d < s.margin && d < now - 1e-5 {
            return true;
        }
    }
    false
}

/// Which of `movers` wait this tick (indices into `movers`). In order of
/// right of way (least `to_go` first, then index), a mover goes unless its
/// path meets the path of one that goes before it.
pub fn who_waits(movers: &[Mover], s: &GiveWaySettings) -> Vec<usize> {
    let mut order: Vec<usize> = (0..movers.len()).collect();
    order.sort_by(|&a, &b| movers[a].to_go.total_cmp(&movers[b].to_go).then(a.cmp(&b)));
    let mut going: Vec<usize> = Vec::new();
    let mut waiting = Vec::new();
    for m in order {
        if going.iter().any(|&g| paths_meet(&movers[m], &movers[g], s)) {
            waiting.push(m);
        } else {
            going.push(m);
        }
    }
    waiting.sort_unstable();
    waiting
}

#[cfg(test)]
mod tests {
    use super::*;

    fn settings() -> GiveWaySettings {
        GiveWaySettings {
            side: 0.05,
            horizon: 0.6,
            margin: 0.01,
        }
    }

    fn mover(x: f64, y: f64, theta: f64, v: f64, to_go: f64) -> Mover {
        Mover {
            pose: Pose::new(x, y, theta),
            twist: [v, 0.0],
            to_go,
        }
    }

    /// Two robots driving head on: the one further from its target waits.
    #[test]
    fn of_two_robots_head_on_the_one_further_to_go_waits() {
        let a = mover(0.0, 0.0, 0.0, 0.06, 0.3);
        let b = mover(0.12, 0.0, std::f64::consts::PI, 0.06, 0.1);
        assert!(paths_meet(&a, &b, &settings()));
        assert_eq!(who_waits(&[a, b], &settings()), vec![0]);
        let b_far = Mover { to_go: 0.5, ..b };
        assert_eq!(who_waits(&[a, b_far], &settings()), vec![1]);
    }

    /// Paths that never come close, or robots driving apart, meet nobody.
    #[test]
    fn robots_on_separate_or_parting_ways_both_go() {
        // side by side on parallel lanes 10 cm apart
        let a = mover(0.0, 0.0, 0.0, 0.06, 0.3);
        let b = mover(0.0, 0.1, 0.0, 0.06, 0.1);
        assert!(who_waits(&[a, b], &settings()).is_empty());
        // close, but driving apart
        let c = mover(0.055, 0.0, 0.0, 0.06, 0.1);
        let d = mover(0.0, 0.0, std::f64::consts::PI, 0.06, 0.3);
        assert!(who_waits(&[c, d], &settings()).is_empty());
    }

    /// A robot crossing another's lane waits for it even when only one of
    /// them would be in the way of the other once they get there.
    #[test]
    fn a_robot_crossing_a_lane_waits_for_the_one_in_it() {
        // a drives along +x, b drives up +y into a's lane 7 cm ahead
        let a = mover(0.0, 0.0, 0.0, 0.07, 0.1);
        let b = mover(0.08, -0.09, std::f64::consts::FRAC_PI_2, 0.07, 0.2);
        assert_eq!(who_waits(&[a, b], &settings()), vec![1]);
        // a third robot far away is not held up
        let c = mover(1.0, 1.0, 0.0, 0.07, 0.4);
        assert_eq!(who_waits(&[a, b, c], &settings()), vec![1]);
    }
}
