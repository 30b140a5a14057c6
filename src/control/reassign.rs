//! Early latches into another robot's slot (our addition to Alg. 2).
//!
//! Alg. 2 assigns robots to slots once, from the start poses. Knobs latch
//! wherever a robot's connection points meet another's face to face, so a
//! robot on its way to its own slot sometimes latches, flush, into a slot
//! of the structure that another robot was still to fill (in a brick mesh,
//! the middle slot of a column is passed on the way to its end slot). That
//! coupling is what the goal wants, only with the robots swapped: the two
//! robots trade slots (`Plan::swap_robots`) instead of releasing it —
//! unless the slots still empty can then no longer be filled in the plan's
//! order (`fill_order_reachable`): a unicycle enters a slot along its
//! axis, so a slot between two filled ones of its column is a hole for
//! good.

use crate::geometry::{segment_distance, separation, wrap_angle, Pose};
use crate::plan::Plan;
use std::f64::consts::SQRT_2;

/// The goal slot other than its own that `robot` stands in, as seen from
/// `placed` (a robot standing in its slot): the slot whose pose relative
/// to `placed`'s slot matches `robot`'s pose relative to `placed` within
/// `distance` (m) and `heading` (rad).
pub fn slot_taken(
    plan: &Plan,
    poses: &[Pose],
    robot: usize,
    placed: usize,
    distance: f64,
    heading: f64,
) -> Option<usize> {
    let own = plan.robot_slot[robot];
    let anchor_slot = plan.robot_slot[placed];
    let anchor = plan.slot_poses[anchor_slot];
    let have = poses[placed].relative(&poses[robot]);
    (0..plan.slot_poses.len())
        .filter(|&t| t != own && t != anchor_slot)
        .find(|&t| {
            let want = anchor.relative(&plan.slot_poses[t]);
            (have.x - want.x).hypot(have.y - want.y) < distance
                && wrap_angle(have.theta - want.theta).abs() < heading
        })
}

/// Whether slot `s` can be entered with the slots marked `filled` taken:
/// a body driven straight along the slot's axis, from in front or from
/// behind, from `reach` m out into the slot, passes no filled slot's body
/// (it may slide along their faces). Judged in the goal frame.
pub fn slot_reachable(plan: &Plan, filled: &[bool], s: usize, reach: f64) -> bool {
    let side = plan.body.side;
    let steps = (reach / (0.25 * side)).ceil().max(1.0) as usize;
    let slots = &plan.slot_poses;
    [-1.0, 1.0].iter().any(|dir| {
        // Bodies whose centres are more than a diagonal apart cannot
        // overlap: only the filled slots that near the sweep are tested.
        let end = slots[s].compose(&Pose::new(dir * reach, 0.0, 0.0));
        let (a, b) = (slots[s].position(), end.position());
        (0..slots.len())
            .filter(|&f| filled[f])
            .map(|f| &slots[f])
            .filter(|q| segment_distance(q.position(), a, b) <= side * SQRT_2)
            .all(|q| {
                (0..=steps).all(|k| {
                    let along = dir * reach * k as f64 / steps as f64;
                    let p = slots[s].compose(&Pose::new(along, 0.0, 0.0));
                    separation(side, &p, q) > -0.001
                })
            })
    })
}

/// Whether the slots still empty can be filled in the plan's order with
/// the slots marked `filled` taken: `remaining` lists the slot pairs of
/// the goal pairs not yet connected, in execution order; each pair's empty
/// slots (parent first) must be reachable when its turn comes.
pub fn fill_order_reachable(
    plan: &Plan,
    filled: &[bool],
    remaining: &[[usize; 2]],
    reach: f64,
) -> bool {
    let mut filled = filled.to_vec();
    for pair in remaining {
        for &s in pair {
            if !filled[s] {
                if !slot_reachable(plan, &filled, s, reach) {
                    return false;
                }
                filled[s] = true;
            }
        }
    }
    true
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::RobotBody;
    use crate::plan::{make_plan, Goal, GoalHeading};
    use crate::robot::RobotKind;

    /// The plan of `goal` for non-pilots starting at `start`, goal heading 0.
    fn plan_for(goal: &str, start: &[Pose]) -> Plan {
        let body = RobotBody::default();
        let goal = Goal::parse(goal, &body).unwrap();
        let kinds = vec![RobotKind::NonPilot; start.len()];
        make_plan(&goal, &kinds, start, &body, GoalHeading::Fixed(0.0)).unwrap()
    }

    /// line:3 laid out nose to tail along x, slot 0 at the front, and its
    /// start poses.
    fn line3() -> (Plan, [Pose; 3]) {
        let start = [
            Pose::new(0.0, 0.0, 0.0),
            Pose::new(-0.05, 0.0, 0.0),
            Pose::new(-0.10, 0.0, 0.0),
        ];
        (plan_for("line:3", &start), start)
    }

    /// line:3 laid out in order: a robot standing flush behind the tail of
    /// the root's slot neighbour is in the third slot, whoever holds it.
    #[test]
    fn a_robot_flush_in_another_slot_is_found_there() {
        let (plan, start) = line3();
        let (front, middle, back) = (plan.slot_robot[0], plan.slot_robot[1], plan.slot_robot[2]);
        // the front robot stands where the back slot is, seen from the middle
        let mut poses = start.to_vec();
        poses[front] = poses[middle].compose(&Pose::new(-0.0505, 0.0003, 0.01));
        poses[back] = Pose::new(0.3, 0.3, 1.0);
        let t = slot_taken(&plan, &poses, front, middle, 0.002, 0.04);
        assert_eq!(t, Some(plan.robot_slot[back]));
        // 3 mm off, or turned 5°: not in it
        poses[front] = poses[middle].compose(&Pose::new(-0.053, 0.0, 0.0));
        assert_eq!(slot_taken(&plan, &poses, front, middle, 0.002, 0.04), None);
        poses[front] = poses[middle].compose(&Pose::new(-0.05, 0.0, 0.09));
        assert_eq!(slot_taken(&plan, &poses, front, middle, 0.002, 0.04), None);
    }

    /// line:3: the middle slot can be entered while one of its ends is
    /// open, not once both ends are filled; filled in an order that fills
    /// both ends first, it becomes a hole.
    #[test]
    fn a_slot_between_two_filled_ones_is_a_hole() {
        let (plan, _) = line3();
        let reach = 0.1;
        assert!(slot_reachable(&plan, &[true, false, false], 1, reach));
        assert!(slot_reachable(&plan, &[false, false, true], 1, reach));
        assert!(!slot_reachable(&plan, &[true, false, true], 1, reach));
        assert!(
            slot_reachable(&plan, &[false, true, true], 0, reach),
            "an end slot from its open end"
        );
        let f = [false, false, true];
        assert!(fill_order_reachable(&plan, &f, &[[2, 1], [1, 0]], reach));
        assert!(
            !fill_order_reachable(&plan, &f, &[[0, 1]], reach),
            "0 first leaves 1 a hole"
        );
    }

    /// Testing only the filled slots near the sweep gives the answer of
    /// testing every filled slot, for every slot of a brick mesh under
    /// random fillings.
    #[test]
    fn far_slots_skipped_change_no_answer() {
        use rand::{Rng, SeedableRng};
        let start: Vec<Pose> = (0..8)
            .map(|k| Pose::new(0.1 * k as f64, 0.5, 0.0))
            .collect();
        let plan = plan_for("mesh:3,2,3", &start);
        let side = plan.body.side;
        let every = |filled: &[bool], s: usize, reach: f64| {
            let steps = (reach / (0.25 * side)).ceil().max(1.0) as usize;
            let slots = &plan.slot_poses;
            [-1.0, 1.0].iter().any(|dir| {
                (0..=steps).all(|k| {
                    let p = slots[s].compose(&Pose::new(
                        dir * reach * k as f64 / steps as f64,
                        0.0,
                        0.0,
                    ));
                    (0..slots.len())
                        .filter(|&f| filled[f])
                        .all(|f| separation(side, &p, &slots[f]) > -0.001)
                })
            })
        };
        let mut rng = rand_pcg::Pcg64::seed_from_u64(4);
        let mut holes = 0;
        for _ in 0..200 {
            let filled: Vec<bool> = (0..8).map(|_| rng.random_bool(0.5)).collect();
            for s in 0..8 {
                let reach = rng.random_range(0.05..0.3);
                let want = every(&filled, s, reach);
                assert_eq!(slot_reachable(&plan, &filled, s, reach), want);
                holes += usize::from(!want);
            }
        }
        assert!(holes > 50, "{holes}");
    }
}
