//! Paper Alg. 1, `FindExistPairs`: the complete distance graph over robot
//! positions, its minimum spanning tree, and for each tree edge the pair of
//! connection points (one on each robot) at minimum distance.

use crate::geometry::{dist, Pose, RobotBody, Vec2};

/// One connection pair found by Alg. 1.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ExistPair {
    /// The two robots (indices into the pose list), in spanning-tree order:
    /// `robots[0]` was already in the tree when `robots[1]` joined it.
    pub robots: [usize; 2],
    /// Connection point indices (see [`RobotBody::connection_points`]).
    pub points: [usize; 2],
    /// Distance between the two connection points, m.
    pub distance: f64,
}

/// Minimum spanning tree of the complete graph whose edge weights are the
/// distances between `points` (dense Prim, O(N²), which beats a general graph
/// library on a complete graph). Edges come out in the order Prim adds them,
/// as `(vertex already in the tree, new vertex)`. Ties go to the lower index,
/// so the result is deterministic.
pub fn minimum_spanning_tree(points: &[Vec2]) -> Vec<(usize, usize)> {
    let n = points.len();
    if n < 2 {
        return Vec::new();
    }
    let mut in_tree = vec![false; n];
    let mut best = vec![f64::INFINITY; n];
    let mut parent = vec![0usize; n];
    let mut edges = Vec::with_capacity(n - 1);
    in_tree[0] = true;
    for j in 1..n {
        best[j] = dist(points[0], points[j]);
    }
    for _ in 1..n {
        let mut next = usize::MAX;
        let mut next_d = f64::INFINITY;
        for j in 0..n {
            if !in_tree[j] && (next == usize::MAX || best[j] < next_d) {
                next = j;
                next_d = best[j];
            }
        }
        in_tree[next] = true;
        edges.push((parent[next], next));
        for j in 0..n {
            if !in_tree[j] {
                let d = dist(points[next], points[j]);
                if d < best[j] {
                    best[j] = d;
                    parent[j] = next;
                }
            }
        }
    }
    edges
}

/// The pair of connection points, one on each body, at minimum distance
/// (Alg. 1 line 5). Ties go to the lowest (point of `a`, point of `b`) index.
pub fn min_distance_pair(body: &RobotBody, a: &Pose, b: &Pose) -> ([usize; 2], f64) {
    let pts = body.connection_points();
    let wa = a.transform_points(pts);
    let wb = b.transform_points(pts);
    let mut best = ([0, 0], f64::INFINITY);
    for (ka, pa) in wa.iter().enumerate() {
        for (kb, pb) in wb.iter().enumerate() {
            // A pair clearly further than the best cannot win: skip its
            // (slow) `hypot`, leaving every decision as `hypot` makes it.
            let (dx, dy) = (pa[0] - pb[0], pa[1] - pb[1]);
            if dx * dx + dy * dy > best.1 * best.1 * (1.0 + 1e-9) {
                continue;
            }
            let d = dist(*pa, *pb);
            if d < best.1 - 1e-12 {
                best = ([ka, kb], d);
            }
        }
    }
    best
}

/// Paper Alg. 1: connection pairs along the minimum spanning tree of `poses`.
pub fn find_exist_pairs(body: &RobotBody, poses: &[Pose]) -> Vec<ExistPair> {
    let positions: Vec<Vec2> = poses.iter().map(Pose::position).collect();
    minimum_spanning_tree(&positions)
        .into_iter()
        .map(|(i, j)| {
            let (points, distance) = min_distance_pair(body, &poses[i], &poses[j]);
            ExistPair {
                robots: [i, j],
                points,
                distance,
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_pcg::Pcg64;

    fn tree_weight(points: &[Vec2], edges: &[(usize, usize)]) -> f64 {
        edges.iter().map(|&(a, b)| dist(points[a], points[b])).sum()
    }

    /// Whether `edges` connect all `n` vertices (union–find).
    fn spans(n: usize, edges: &[(usize, usize)]) -> bool {
        let mut sets = crate::stats::DisjointSets::new(n);
        for &(a, b) in edges {
            sets.union(a, b);
        }
        let r0 = sets.find(0);
        (0..n).all(|x| sets.find(x) == r0)
    }

    #[test]
    fn mst_weight_matches_brute_force() {
        let mut rng = Pcg64::seed_from_u64(7);
        for n in 2..=6 {
            for _ in 0..20 {
                let pts: Vec<Vec2> = (0..n)
                    .map(|_| [rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0)])
                    .collect();
                let mst = minimum_spanning_tree(&pts);
                assert_eq!(mst.len(), n - 1);
                assert!(spans(n, &mst));
                // brute force: every subset of n−1 edges of the complete graph that spans
                let all: Vec<(usize, usize)> = (0..n)
                    .flat_map(|a| (a + 1..n).map(move |b| (a, b)))
                    .collect();
                let mut best = f64::INFINITY;
                for mask in 0u32..(1 << all.len()) {
                    if mask.count_ones() as usize != n - 1 {
                        continue;
                    }
                    let edges: Vec<_> = (0..all.len())
                        .filter(|k| mask & (1 << k) != 0)
                        .map(|k| all[k])
                        .collect();
                    if spans(n, &edges) {
                        best = best.min(tree_weight(&pts, &edges));
                    }
                }
                assert!((tree_weight(&pts, &mst) - best).abs() < 1e-12);
            }
        }
    }

    #[test]
    fn min_distance_pair_finds_touching_points() {
        let body = RobotBody::default();
        let a = Pose::new(0.0, 0.0, 0.0);
        let b = Pose::new(-body.side, 0.0, 0.0);
        let (pts, d) = min_distance_pair(&body, &a, &b);
        assert!(d < 1e-12);
        // a rear point meets b's front point
        let pa = body.connection_point(pts[0]);
        let pb = body.connection_point(pts[1]);
        assert!((pa[0] + body.side / 2.0).abs() < 1e-12);
        assert!((pb[0] - body.side / 2.0).abs() < 1e-12);
        assert!((pa[1] - pb[1]).abs() < 1e-12);
    }
}
