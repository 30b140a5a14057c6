//! Slowing near others: a robot or an assembly whose body is within
//! `slow_distance` of another robot and closing on it drives no faster than
//! `slow_speed` (our addition; the paper's robots are never near each
//! other at speed). `closing_on` is the test.

use crate::geometry::{separation, Pose};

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
