//! Which slot heads a column (our addition to Alg. 1).
//!
//! In a mesh the spanning tree joins the columns by cross pairs, and many
//! cross pairs are equally long: every slot of a column shifted by half a
//! body touches two slots of the next column, except the one at its end.
//! Alg. 1 takes whichever its tie-break finds first. The column's head (the
//! child of the cross pair) places itself beside the structure driving
//! along its axis, pressing its knobs in sideways; a head in the middle
//! slides past a neighbour whose connection points it meets face to face
//! on the way, whichever end it comes from, and its knobs latch there, half
//! a body off its goal. A head at the
//! column's end has one neighbour and a free way in from the open end. So
//! among the equally long tree edges that could join the same two parts of
//! the tree, the one whose head has the fewest side neighbours is taken;
//! the tree stays a minimum spanning tree.

use super::pairs::min_distance_pair;
use super::GoalPair;
use crate::geometry::{side_on, Pose, RobotBody};

/// A tree edge: its two slots, their connection points and its length (m).
pub type TreeEdge = ([usize; 2], [usize; 2], f64);

/// The slots reachable from `start` over `edges` without edge `skip`.
fn part(n: usize, edges: &[TreeEdge], skip: usize, start: usize) -> Vec<bool> {
    let mut seen = vec![false; n];
    seen[start] = true;
    let mut stack = vec![start];
    while let Some(s) = stack.pop() {
        for (k, e) in edges.iter().enumerate() {
            if k == skip || !e.0.contains(&s) {
                continue;
            }
            let other = if e.0[0] == s { e.0[1] } else { e.0[0] };
            if !seen[other] {
                seen[other] = true;
                stack.push(other);
            }
        }
    }
    seen
}

/// Replaces every cross edge of the tree `edges` (longer than `shortest` by
/// more than `tol`) by the equally long edge between the same two parts of
/// the tree (the root's side and the other) whose slot on the far side from
/// `root_slot` has the fewest side neighbours on the root's side; ties keep
/// the edge Alg. 1 chose.
pub fn prefer_end_heads(
    slot_poses: &[Pose],
    body: &RobotBody,
    edges: &mut [TreeEdge],
    root_slot: usize,
    shortest: f64,
    tol: f64,
) {
    let n = slot_poses.len();
    for k in 0..edges.len() {
        let length = edges[k].2;
        if length <= shortest + tol {
            continue;
        }
        let root_side = part(n, edges, k, root_slot);
        let neighbours = |head: usize| {
            (0..n)
                .filter(|&q| {
                    root_side[q] && side_on(body.side, &slot_poses[head], &slot_poses[q]).is_some()
                })
                .count()
        };
        let [a, b] = edges[k].0;
        let head = if root_side[a] { b } else { a };
        let mut best = (neighbours(head), None);
        for far in (0..n).filter(|&s| !root_side[s]) {
            let count = neighbours(far);
            if count >= best.0 {
                continue;
            }
            let near = (0..n).find(|&s| {
                root_side[s] && (slot_poses[s].distance(&slot_poses[far]) - length).abs() <= tol
            });
            if let Some(near) = near {
                best = (count, Some((near, far)));
            }
        }
        if let Some((near, far)) = best.1 {
            let (points, _) = min_distance_pair(body, &slot_poses[near], &slot_poses[far]);
            edges[k] = ([near, far], points, length);
        }
    }
}

/// Whether pair `to` is reached from pair `from` over `depends_on`.
pub(super) fn depends(pairs: &[GoalPair], from: usize, to: usize) -> bool {
    let mut seen = vec![false; pairs.len()];
    let mut stack = vec![from];
    while let Some(k) = stack.pop() {
        if k == to {
            return true;
        }
        if !std::mem::replace(&mut seen[k], true) {
            stack.extend(&pairs[k].depends_on);
        }
    }
    false
}

/// A head the exchange could not move to its column's end (a second
/// pilot's leaf, `leaves`, forces it) stands beside two slots of its
/// parent's column, one ahead and one behind. Coming in along its axis
/// past a neighbour already in place, it meets that neighbour's connection
/// points face to face half a body off its goal and latches there; past an
/// empty slot it meets nothing. So where the head's column is a pilot of
/// `pilot_slots` alone, the head comes in while that second neighbour's
/// slot is still empty: the pair that docks it waits for the head's column
/// pair, unless that would make a cycle. (For heads of longer columns this
/// lost formations: decision 015.)
pub fn flanked_heads_first(
    pairs: &mut [GoalPair],
    slot_poses: &[Pose],
    body: &RobotBody,
    shortest: f64,
    tol: f64,
    pilot_slots: &[usize],
) {
    for k in 0..pairs.len() {
        if pairs[k].goal_distance <= shortest + tol {
            continue;
        }
        let [parent, head] = pairs[k].slots;
        let at_head = |q: usize| side_on(body.side, &slot_poses[head], &slot_poses[q]);
        let Some(side) = at_head(parent) else {
            continue;
        };
        let placing: Vec<usize> = (0..pairs.len())
            .filter(|&j| pairs[j].slots[0] == head)
            .collect();
        if placing.is_empty()
            || !placing
                .iter()
                .all(|&j| pilot_slots.contains(&pairs[j].slots[1]))
        {
            continue;
        }
        for q in (0..slot_poses.len()).filter(|&q| q != parent && q != head) {
            if at_head(q) != Some(side) {
                continue;
            }
            let Some(docks_q) = pairs.iter().position(|p| p.slots[1] == q) else {
                continue;
            };
            for &j in &placing {
                if !pairs[docks_q].depends_on.contains(&j) && !depends(pairs, j, docks_q) {
                    pairs[docks_q].depends_on.push(j);
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::plan::Goal;

    /// Slot positions of mesh:2,2: (0, 0), (−L, 0) | (L/2, L), (−L/2, L)
    /// or its mirror; with the root at the column that is further forward,
    /// Alg. 1 may join the other column at its middle-facing slot; the
    /// exchange moves the cross pair to the slot at the column's end.
    #[test]
    fn a_column_is_headed_by_its_end_slot() {
        let body = RobotBody::default();
        let l = body.side;
        let slots = vec![
            Pose::new(0.0, 0.0, 0.0),
            Pose::new(-l, 0.0, 0.0),
            Pose::new(-0.5 * l, -l, 0.0),
            Pose::new(-1.5 * l, -l, 0.0),
        ];
        let cross = (1.25f64).sqrt() * l;
        let pts = |a: usize, b: usize| min_distance_pair(&body, &slots[a], &slots[b]).0;
        let mut edges = vec![
            ([0, 1], pts(0, 1), l),
            ([2, 3], pts(2, 3), l),
            ([0, 2], pts(0, 2), cross),
        ];
        prefer_end_heads(&slots, &body, &mut edges, 0, l, 1e-9);
        assert_eq!(edges[2].0, [1, 3], "slot 3 has one neighbour, slot 2 two");
        assert_eq!(edges[2].1, pts(1, 3));
        assert_eq!(edges[..2], [([0, 1], pts(0, 1), l), ([2, 3], pts(2, 3), l)]);
        // rooted at the other column's rear, the root column is headed by
        // its front slot, beside slot 2 only
        let mut from_3 = edges.clone();
        prefer_end_heads(&slots, &body, &mut from_3, 3, l, 1e-9);
        assert_eq!(from_3[2].0, [2, 0]);
    }

    /// Goals whose every cross edge is already headed by an end slot (a
    /// line has none) come out as they went in.
    #[test]
    fn lines_and_end_headed_trees_are_left_alone() {
        let body = RobotBody::default();
        let goal = Goal::parse("line:4", &body).unwrap();
        let slots = goal.poses();
        let l = body.side;
        let mut edges: Vec<TreeEdge> = (0..3)
            .map(|k| {
                (
                    [k, k + 1],
                    min_distance_pair(&body, &slots[k], &slots[k + 1]).0,
                    l,
                )
            })
            .collect();
        let before = edges.clone();
        prefer_end_heads(&slots, &body, &mut edges, 0, l, 1e-9);
        assert_eq!(edges, before);
    }
}
