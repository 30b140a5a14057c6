//! Small statistics shared by the station, the benches and the reports.

/// The `q` quantile (0…1) of `sorted` (ascending), by nearest rank
/// (index `round((n − 1)·q)`); `None` when empty.
pub fn percentile(sorted: &[f64], q: f64) -> Option<f64> {
    let last = sorted.len().checked_sub(1)?;
    let k = (last as f64 * q.clamp(0.0, 1.0)).round() as usize;
    Some(sorted[k.min(last)])
}

/// The median and 99th percentile of `v` (any order), as every tick-time
/// and latency summary reports them; zeros when `v` is empty.
pub fn p50_p99(v: Vec<f64>) -> [f64; 2] {
    let v = sorted(v);
    [0.5, 0.99].map(|q| percentile(&v, q).unwrap_or(0.0))
}

/// `v` sorted ascending (total order: NaN last).
pub fn sorted(mut v: Vec<f64>) -> Vec<f64> {
    v.sort_by(|a, b| a.total_cmp(b));
    v
}

/// Disjoint sets over `0..n` (union–find with path compression): the
/// assemblies of latched robots, the planner's components.
#[derive(Debug, Clone)]
pub struct DisjointSets {
    parent: Vec<usize>,
}

impl DisjointSets {
    /// `n` singletons.
    pub fn new(n: usize) -> Self {
        Self {
            parent: (0..n).collect(),
        }
    }

    /// The representative of `x`'s set.
    pub fn find(&mut self, x: usize) -> usize {
        let mut r = x;
        while self.parent[r] != r {
            r = self.parent[r];
        }
        let mut y = x;
        while self.parent[y] != r {
            let next = self.parent[y];
            self.parent[y] = r;
            y = next;
        }
        r
    }

    /// Joins the sets of `a` and `b`; the joined set's representative is
    /// `b`'s.
    pub fn union(&mut self, a: usize, b: usize) {
        let (ra, rb) = (self.find(a), self.find(b));
        self.parent[ra] = rb;
    }

    /// Per element, its set's representative.
    pub fn labels(&mut self) -> Vec<usize> {
        (0..self.parent.len()).map(|x| self.find(x)).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn percentile_by_nearest_rank() {
        let v = sorted(vec![3.0, 1.0, 2.0, 5.0, 4.0]);
        assert_eq!(percentile(&v, 0.0), Some(1.0));
        assert_eq!(percentile(&v, 0.5), Some(3.0));
        assert_eq!(percentile(&v, 0.99), Some(5.0));
        assert_eq!(percentile(&[], 0.5), None);
        assert_eq!(p50_p99(vec![3.0, 1.0, 2.0]), [2.0, 3.0]);
        assert_eq!(p50_p99(Vec::new()), [0.0, 0.0]);
    }

    #[test]
    fn disjoint_sets_join_transitively() {
        let mut s = DisjointSets::new(5);
        s.union(0, 1);
        s.union(3, 4);
        s.union(1, 4);
        let l = s.labels();
        assert!(l[0] == l[1] && l[1] == l[3] && l[3] == l[4]);
        assert_ne!(l[2], l[0]);
        assert_eq!(l[0], s.find(4));
    }
}
