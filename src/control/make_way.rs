//! Idle robots making way (our addition; the paper's robots are never in
//! each other's way in its experiments).
//!
//! A docking robot comes into its target pose along a corridor: the target's
//! axis, out to the pre-dock distance on its approach side. An idle robot
//! standing in that corridor blocks it for good: driving through pushes it
//! (and, face on, latches to it), and going round it is impossible when it
//! sits on the axis. So an idle lone robot that stands in an active
//! corridor drives straight out of it, forward or backward, whichever way
//! is shorter, and stops once clear; but it does not push into a structure
//! it already touches while the other way is open:
//! it turns round and keeps to that way (`choose_way`).

use super::align::{End, Way};
use crate::geometry::{separation, Pose};

/// Samples along a corridor.
const STEPS: usize = 24;
/// Furthest an idle robot is sent looking for the way out, m.
const MAX_EXIT: f64 = 0.3;
/// Steps of the exit search.
const EXIT_STEPS: usize = 60;
/// Bodies this close (m) touch: driving into one pushes it.
pub const TOUCH: f64 = 0.002;

/// The way a docking robot comes into `target`: body poses from the target
/// out to `length` (m) on `side` (−1 behind, +1 in front) of it.
#[derive(Debug, Clone)]
pub struct Corridor {
    poses: Vec<Pose>,
}

impl Corridor {
    /// The corridor into `target` from its `end` over `length` m.
    pub fn new(target: &Pose, end: End, length: f64) -> Self {
        let poses = (0..=STEPS)
            .map(|k| {
                target.compose(&Pose::new(
                    end.sign() * length * k as f64 / STEPS as f64,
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

/// For an idle robot at `p` in one of `corridors`: the length (m) of the
/// shortest straight drive out of all of them, forward and backward
/// (`[forward, backward]`, `None` where no drive up to 0.3 m gets out);
/// `None` when it is in none.
pub fn ways_out(
    body_side: f64,
    p: &Pose,
    corridors: &[Corridor],
    margin: f64,
) -> Option<[Option<f64>; 2]> {
    let blocked = |q: &Pose| corridors.iter().any(|c| c.blocked_by(body_side, q, margin));
    if !blocked(p) {
        return None;
    }
    let exit = |way: Way| {
        (1..=EXIT_STEPS)
            .map(|k| MAX_EXIT * k as f64 / EXIT_STEPS as f64)
            .find(|&d| !blocked(&p.compose(&Pose::new(way.sign() * d, 0.0, 0.0))))
    };
    Some([exit(Way::Forward), exit(Way::Backward)])
}

/// The way and length (m) an idle robot leaves
/// its corridors by, given `exits` (`ways_out`): the shorter, unless it
/// pushes into a structure it already touches, which does not give
/// (`pushing`), while the other way is open and does not; a robot turned
/// round that way keeps to it (`kept`) while it is open, or it would come
/// straight back. A robot sent forward into a placed column head pressed
/// on it for the rest of the run, and the robot docking there waited for
/// it. The third value says whether the
/// way is a turned-round one to keep.
pub fn choose_way(
    exits: [Option<f64>; 2],
    kept: Option<Way>,
    pushing: impl Fn(Way) -> bool,
) -> Option<(Way, f64, bool)> {
    let open = |way: Way| {
        let exit = match way {
            Way::Forward => exits[0],
            Way::Backward => exits[1],
        };
        exit.map(|d| (way, d))
    };
    if let Some((way, d)) = kept.and_then(open) {
        return Some((way, d, true));
    }
    let (way, d) = match exits {
        [Some(f), Some(b)] if b < f => (Way::Backward, b),
        [Some(f), _] => (Way::Forward, f),
        [None, Some(b)] => (Way::Backward, b),
        [None, None] => return None,
    };
    match open(way.reverse()) {
        Some((o, od)) if pushing(way) && !pushing(way.reverse()) => Some((o, od, true)),
        _ => Some((way, d, false)),
    }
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_robot_on_the_axis_leaves_by_the_shorter_way() {
        // corridor behind a target at the origin, 0.1 m long
        let c = [Corridor::new(&Pose::new(0.0, 0.0, 0.0), End::Behind, 0.1)];
        let shorter = |p: &Pose| choose_way(ways_out(0.05, p, &c, 0.01).unwrap(), None, |_| false);
        // across the corridor, facing +y, 2 cm left of the axis: forward out
        let p = Pose::new(-0.05, 0.02, std::f64::consts::FRAC_PI_2);
        let (way, d, _) = shorter(&p).unwrap();
        assert_eq!(way, Way::Forward);
        // its body clears the corridor by the margin once its centre is 6 cm off the axis
        assert!((d - 0.045).abs() < 1e-9, "{d}");
        // facing −y from the same spot: backward out
        let p = Pose::new(-0.05, 0.02, -std::f64::consts::FRAC_PI_2);
        assert_eq!(shorter(&p).unwrap().0, Way::Backward);
        // well clear: nothing to do
        assert!(ways_out(0.05, &Pose::new(-0.05, 0.2, 0.0), &c, 0.01).is_none());
    }

    /// A robot leaves the other way when the shorter one pushes into a
    /// structure it touches, and keeps to that way.
    #[test]
    fn a_robot_turns_round_from_a_structure_it_pushes_into_and_keeps_to_it() {
        let exits = [Some(0.05), Some(0.02)];
        assert_eq!(
            choose_way(exits, None, |_| false),
            Some((Way::Backward, 0.02, false))
        );
        // backward pushes into a structure: forward, kept
        assert_eq!(
            choose_way(exits, None, |w| w == Way::Backward),
            Some((Way::Forward, 0.05, true))
        );
        assert_eq!(
            choose_way(exits, Some(Way::Forward), |_| false),
            Some((Way::Forward, 0.05, true))
        );
        // pushing both ways: the shorter
        assert_eq!(
            choose_way(exits, None, |_| true),
            Some((Way::Backward, 0.02, false))
        );
        // the other way is not open: pushes on
        assert_eq!(
            choose_way([Some(0.05), None], None, |w| w == Way::Forward),
            Some((Way::Forward, 0.05, false))
        );
        // the kept way closed: the shorter again
        assert_eq!(
            choose_way([None, Some(0.02)], Some(Way::Forward), |_| false),
            Some((Way::Backward, 0.02, false))
        );
        assert_eq!(
            choose_way([None, None], Some(Way::Forward), |_| false),
            None
        );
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
}
