//! Where a second pilot sits in the tree (issue #24; our addition to
//! Alg. 1).
//!
//! A pilot other than the root can couple only by driving to its slot by
//! itself, and only along its own axis: the last straight stretch of
//! `control::pilot_path` (a pilot cannot come in sideways, nor hold still
//! while robots dock to it before it is in place). So its slot must be a
//! leaf of the tree, joined nose to tail. Where Alg. 1 (or the column-head
//! exchange) made it anything else, its edges are taken out, the rest of
//! the tree is joined again by the shortest goal adjacencies that avoid it
//! (Kruskal over the touching slot pairs), and it is hung on the slot in
//! front of or behind it. A tree edge joins two touching slots, so the
//! result is still a spanning tree of touching slots; it may be longer than
//! the minimum.

use super::heads::TreeEdge;
use super::pairs::min_distance_pair;
use crate::geometry::{Pose, RobotBody};
use crate::stats::DisjointSets;

/// Whether slots `a` and `b` touch nose to tail: one body apart along
/// `a`'s axis.
fn nose_to_tail(body: &RobotBody, a: &Pose, b: &Pose, tol: f64) -> bool {
    let r = a.relative(b);
    (r.x.abs() - body.side).abs() <= tol && r.y.abs() <= tol
}

/// The edge between touching slots `a` and `b`.
fn edge(slot_poses: &[Pose], body: &RobotBody, a: usize, b: usize) -> TreeEdge {
    let (points, _) = min_distance_pair(body, &slot_poses[a], &slot_poses[b]);
    ([a, b], points, slot_poses[a].distance(&slot_poses[b]))
}

/// Makes each slot of `pilots` a leaf of `edges` joined nose to tail, where
/// it has a nose-to-tail neighbour and the other slots stay joined without
/// it; otherwise leaves the tree as it is. `touch` is the longest centre
/// distance (m) of two touching slots.
pub fn pilots_as_leaves(
    slot_poses: &[Pose],
    body: &RobotBody,
    edges: &mut Vec<TreeEdge>,
    pilots: &[usize],
    touch: f64,
    tol: f64,
) {
    let n = slot_poses.len();
    for &p in pilots {
        let incident: Vec<&TreeEdge> = edges.iter().filter(|e| e.0.contains(&p)).collect();
        let other = |e: &TreeEdge| e.0[0] + e.0[1] - p;
        if incident.len() == 1
            && nose_to_tail(body, &slot_poses[p], &slot_poses[other(incident[0])], tol)
        {
            continue;
        }
        let Some(hang) =
            (0..n).find(|&q| q != p && nose_to_tail(body, &slot_poses[p], &slot_poses[q], tol))
        else {
            continue;
        };
        // The tree without `p`, joined again by the shortest touching pairs.
        let mut kept: Vec<TreeEdge> = edges
            .iter()
            .filter(|e| !e.0.contains(&p))
            .cloned()
            .collect();
        let mut sets = DisjointSets::new(n);
        for e in &kept {
            sets.union(e.0[0], e.0[1]);
        }
        let mut adjacent: Vec<TreeEdge> = (0..n)
            .flat_map(|a| (a + 1..n).map(move |b| (a, b)))
            .filter(|&(a, b)| {
                a != p && b != p && slot_poses[a].distance(&slot_poses[b]) <= touch + tol
            })
            .map(|(a, b)| edge(slot_poses, body, a, b))
            .collect();
        adjacent.sort_by(|x, y| x.2.total_cmp(&y.2));
        for e in adjacent {
            if sets.find(e.0[0]) != sets.find(e.0[1]) {
                sets.union(e.0[0], e.0[1]);
                kept.push(e);
            }
        }
        if kept.len() + 1 != edges.len() {
            continue; // the other slots do not stay joined without `p`
        }
        kept.push(edge(slot_poses, body, hang, p));
        kept.sort_by(|x, y| x.2.total_cmp(&y.2));
        *edges = kept;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::plan::Goal;

    fn tree_of(goal: &str) -> (Vec<Pose>, RobotBody, Vec<TreeEdge>) {
        let body = RobotBody::default();
        let slots = Goal::parse(goal, &body).unwrap().poses();
        let edges = crate::plan::pairs::find_exist_pairs(&body, &slots)
            .iter()
            .map(|p| {
                let d = slots[p.robots[0]].distance(&slots[p.robots[1]]);
                (p.robots, p.points, d)
            })
            .collect();
        (slots, body, edges)
    }

    fn degree(edges: &[TreeEdge], s: usize) -> usize {
        edges.iter().filter(|e| e.0.contains(&s)).count()
    }

    /// In a staggered mesh every slot ends up a leaf joined nose to tail
    /// when asked, the tree still spans every slot with touching pairs, and
    /// a slot already a nose-to-tail leaf is left as it was.
    #[test]
    fn a_pilot_slot_becomes_a_nose_to_tail_leaf() {
        for goal in ["mesh:2,2", "mesh:3,3", "mesh:3,3,3"] {
            let (slots, body, tree) = tree_of(goal);
            let touch = 1.25f64.sqrt() * body.side;
            for p in 0..slots.len() {
                let mut edges = tree.clone();
                pilots_as_leaves(&slots, &body, &mut edges, &[p], touch, 1e-9);
                assert_eq!(edges.len(), slots.len() - 1, "{goal} {p}");
                let mut sets = DisjointSets::new(slots.len());
                for e in &edges {
                    assert!(slots[e.0[0]].distance(&slots[e.0[1]]) <= touch + 1e-9);
                    sets.union(e.0[0], e.0[1]);
                }
                assert!(
                    (0..slots.len()).all(|s| sets.find(s) == sets.find(0)),
                    "{goal} {p}"
                );
                assert_eq!(degree(&edges, p), 1, "{goal} slot {p}: {edges:?}");
                let e = edges.iter().find(|e| e.0.contains(&p)).unwrap();
                let q = e.0[0] + e.0[1] - p;
                assert!(
                    nose_to_tail(&body, &slots[p], &slots[q], 1e-9),
                    "{goal} {p}"
                );
            }
        }
        // line:4: an end slot is a leaf already, and without a middle one
        // the line falls apart: nothing changes.
        let (slots, body, tree) = tree_of("line:4");
        for p in 0..4 {
            let mut edges = tree.clone();
            pilots_as_leaves(&slots, &body, &mut edges, &[p], body.side, 1e-9);
            assert_eq!(edges, tree, "slot {p}");
        }
    }
}
