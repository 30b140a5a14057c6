//! SE(2) poses, angle wrapping and the square PuzzleBot body with its eight
//! connection points (paper Sec. II, Fig. 2a; REFERENCE §1).
//!
//! Everything here is in SI units: metres and radians.

use serde::{Deserialize, Serialize};
use std::f64::consts::{FRAC_PI_2, PI};

/// A planar pose `(x, y, θ)` in metres and radians: an element of SE(2).
///
/// Serialised as the array `[x, y, theta]`.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(from = "[f64; 3]", into = "[f64; 3]")]
pub struct Pose {
    /// Position along the world x axis, m.
    pub x: f64,
    /// Position along the world y axis, m.
    pub y: f64,
    /// Heading, rad (0 = +x, counter-clockwise positive).
    pub theta: f64,
}

impl From<[f64; 3]> for Pose {
    fn from(a: [f64; 3]) -> Self {
        Pose::new(a[0], a[1], a[2])
    }
}

impl From<Pose> for [f64; 3] {
    fn from(p: Pose) -> Self {
        [p.x, p.y, p.theta]
    }
}

/// A point or vector in the plane, metres.
pub type Vec2 = [f64; 2];

impl Pose {
    /// A pose from its components (m, m, rad).
    pub const fn new(x: f64, y: f64, theta: f64) -> Self {
        Pose { x, y, theta }
    }

    /// The identity transform.
    pub const IDENTITY: Pose = Pose::new(0.0, 0.0, 0.0);

    /// Position as a vector.
    pub fn position(&self) -> Vec2 {
        [self.x, self.y]
    }

    /// Group product `self ⊕ other`: `other` expressed in `self`'s frame, mapped to the world.
    pub fn compose(&self, other: &Pose) -> Pose {
        let (s, c) = self.theta.sin_cos();
        Pose::new(
            self.x + c * other.x - s * other.y,
            self.y + s * other.x + c * other.y,
            wrap_angle(self.theta + other.theta),
        )
    }

    /// Group inverse.
    pub fn inverse(&self) -> Pose {
        let (s, c) = self.theta.sin_cos();
        Pose::new(
            -(c * self.x + s * self.y),
            s * self.x - c * self.y,
            wrap_angle(-self.theta),
        )
    }

    /// `self⁻¹ ⊕ other`: the pose of `other` seen from `self`'s frame.
    pub fn relative(&self, other: &Pose) -> Pose {
        self.inverse().compose(other)
    }

    /// Maps a point given in this pose's frame to the world frame.
    pub fn transform_point(&self, p: Vec2) -> Vec2 {
        let [q] = self.transform_points([p]);
        q
    }

    /// Maps points given in this pose's frame to the world frame (one
    /// sine and cosine for all of them).
    pub fn transform_points<const N: usize>(&self, pts: [Vec2; N]) -> [Vec2; N] {
        self.place(self.theta.sin_cos(), pts)
    }

    /// [`transform_points`](Self::transform_points) with the heading's
    /// `(sin, cos)` given.
    fn place<const N: usize>(&self, (s, c): (f64, f64), pts: [Vec2; N]) -> [Vec2; N] {
        pts.map(|p| [self.x + c * p[0] - s * p[1], self.y + s * p[0] + c * p[1]])
    }

    /// One explicit Euler step of the unicycle (paper Eq. 1) under
    /// `u = (v, ω)` for `dt` seconds.
    pub fn unicycle_step(&self, u: [f64; 2], dt: f64) -> Pose {
        Pose::new(
            self.x + u[0] * dt * self.theta.cos(),
            self.y + u[0] * dt * self.theta.sin(),
            wrap_angle(self.theta + u[1] * dt),
        )
    }

    /// Euclidean distance between the two positions.
    pub fn distance(&self, other: &Pose) -> f64 {
        dist(self.position(), other.position())
    }

    /// Whether the two positions are at most `r` (m, ≥ 0) apart: as
    /// `distance(other) <= r`, without the square root.
    pub fn within(&self, other: &Pose, r: f64) -> bool {
        let (dx, dy) = (self.x - other.x, self.y - other.y);
        dx * dx + dy * dy <= r * r
    }
}

/// Euclidean distance between two points.
pub fn dist(a: Vec2, b: Vec2) -> f64 {
    (a[0] - b[0]).hypot(a[1] - b[1])
}

/// The point of the segment `a`–`b` nearest `p`.
pub fn closest_on_segment(p: Vec2, a: Vec2, b: Vec2) -> Vec2 {
    let ab = [b[0] - a[0], b[1] - a[1]];
    let len2 = ab[0] * ab[0] + ab[1] * ab[1];
    let t = if len2 > 0.0 {
        (((p[0] - a[0]) * ab[0] + (p[1] - a[1]) * ab[1]) / len2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    [a[0] + t * ab[0], a[1] + t * ab[1]]
}

/// Distance from `p` to the segment `a`–`b`, m.
pub fn segment_distance(p: Vec2, a: Vec2, b: Vec2) -> f64 {
    dist(p, closest_on_segment(p, a, b))
}

/// Wraps an angle into (−π, π].
pub fn wrap_angle(a: f64) -> f64 {
    let mut r = a.rem_euclid(2.0 * PI);
    if r > PI {
        r -= 2.0 * PI;
    }
    r
}

/// Wraps an angle into (−π/2, π/2] by adding a multiple of π (paper Eq. 2:
/// a robot may reach a direction by backing up instead of turning round).
pub fn wrap_half(a: f64) -> f64 {
    let mut r = a.rem_euclid(PI);
    if r > FRAC_PI_2 {
        r -= PI;
    }
    r
}

/// Wraps an angle into (−π/4, π/4] by adding a multiple of π/2: the heading
/// difference between two square bodies that matters for coupling.
pub fn wrap_quarter(a: f64) -> f64 {
    let q = FRAC_PI_2;
    let mut r = a.rem_euclid(q);
    if r > q / 2.0 {
        r -= q;
    }
    r
}

/// Default body side L, m (REFERENCE §1: 50 mm in the lab code).
pub const DEFAULT_BODY_SIDE: f64 = 0.05;

/// The square PuzzleBot body of side `L` (paper Fig. 2a).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RobotBody {
    /// Side length L, m.
    pub side: f64,
}

impl Default for RobotBody {
    fn default() -> Self {
        RobotBody {
            side: DEFAULT_BODY_SIDE,
        }
    }
}

/// Number of connection points on one body.
pub const CONNECTION_POINTS: usize = 8;

impl RobotBody {
    /// A body of side `side` metres.
    pub fn new(side: f64) -> Self {
        RobotBody { side }
    }

    /// The eight connection points in the robot frame O (x forward, y left):
    /// index 0 front-left corner, then clockwise-from-front order
    /// 1 front mid-point, 2 front-right corner, 3 right mid-point,
    /// 4 rear-right corner, 5 rear mid-point, 6 rear-left corner, 7 left mid-point.
    pub fn connection_points(&self) -> [Vec2; CONNECTION_POINTS] {
        let h = self.side / 2.0;
        [
            [h, h],
            [h, 0.0],
            [h, -h],
            [0.0, -h],
            [-h, -h],
            [-h, 0.0],
            [-h, h],
            [0.0, h],
        ]
    }

    /// Connection point `k` (0..8) in the robot frame.
    pub fn connection_point(&self, k: usize) -> Vec2 {
        self.connection_points()[k % CONNECTION_POINTS]
    }

    /// Whether two bodies at these poses overlap by more than `tol` metres
    /// (separating-axis test on the two squares).
    pub fn overlaps(&self, a: &Pose, b: &Pose, tol: f64) -> bool {
        penetration_depth(self.side, a, b) > tol
    }
}

/// Penetration depth of two squares of side `side` (0 when apart or touching):
/// the smallest overlap over the four separating axes.
pub fn penetration_depth(side: f64, a: &Pose, b: &Pose) -> f64 {
    penetration(side, a, b).map_or(0.0, |(d, _)| d)
}

/// A square body of side `side` placed at a pose: its corners and face
/// normals, computed once for the separating-axis tests of many pairs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlacedSquare {
    centre: Vec2,
    /// The unit face normals: the heading and its left.
    axes: [Vec2; 2],
    corners: [Vec2; 4],
}

impl PlacedSquare {
    /// The body of side `side` at `p`.
    pub fn new(side: f64, p: &Pose) -> Self {
        let h = side / 2.0;
        let (s, c) = p.theta.sin_cos();
        PlacedSquare {
            centre: p.position(),
            axes: [[c, s], [-s, c]],
            corners: p.place((s, c), [[h, h], [h, -h], [-h, -h], [-h, h]]),
        }
    }

    /// Signed separation from `other`, m: as [`separation`].
    pub fn separation(&self, other: &PlacedSquare) -> f64 {
        square_gaps(self, other)
            .iter()
            .map(|(gap, _)| *gap)
            .fold(f64::NEG_INFINITY, f64::max)
    }
}

/// The four separating axes of two placed squares (the face normals of
/// `a`, then of `b`), each with the gap of the two bodies' projections
/// along it (negative when the projections overlap) and the unit axis
/// pointing from `a` towards `b`.
fn square_gaps(a: &PlacedSquare, b: &PlacedSquare) -> [(f64, Vec2); 4] {
    let mut out = [(0.0, [0.0, 0.0]); 4];
    let axes = [a.axes[0], a.axes[1], b.axes[0], b.axes[1]];
    for (slot, axis) in out.iter_mut().zip(axes) {
        let proj = |pts: &[Vec2; 4]| {
            let mut lo = f64::INFINITY;
            let mut hi = f64::NEG_INFINITY;
            for q in pts {
                let d = q[0] * axis[0] + q[1] * axis[1];
                lo = lo.min(d);
                hi = hi.max(d);
            }
            (lo, hi)
        };
        let (alo, ahi) = proj(&a.corners);
        let (blo, bhi) = proj(&b.corners);
        let toward = (b.centre[0] - a.centre[0]) * axis[0] + (b.centre[1] - a.centre[1]) * axis[1];
        let dir = if toward >= 0.0 {
            axis
        } else {
            [-axis[0], -axis[1]]
        };
        *slot = (alo.max(blo) - ahi.min(bhi), dir);
    }
    out
}

/// [`square_gaps`] of two squares of side `side` at `a` and `b`.
fn sat_gaps(side: f64, a: &Pose, b: &Pose) -> [(f64, Vec2); 4] {
    square_gaps(&PlacedSquare::new(side, a), &PlacedSquare::new(side, b))
}

/// Overlap of two squares of side `side` by the separating-axis test: the
/// depth and the unit axis along which pushing `b` (and `a` the other way)
/// separates them fastest, pointing from `a` to `b`. `None` when apart.
pub fn penetration(side: f64, a: &Pose, b: &Pose) -> Option<(f64, Vec2)> {
    let mut best: Option<(f64, Vec2)> = None;
    for (gap, dir) in sat_gaps(side, a, b) {
        if gap >= 0.0 {
            return None;
        }
        if best.is_none_or(|(d, _)| -gap < d) {
            best = Some((-gap, dir));
        }
    }
    best
}

/// Signed separation of two squares of side `side`, m: the largest gap along
/// a separating axis when apart (a lower bound on their distance, exact for
/// parallel faces), minus the penetration depth when overlapping.
pub fn separation(side: f64, a: &Pose, b: &Pose) -> f64 {
    PlacedSquare::new(side, a).separation(&PlacedSquare::new(side, b))
}

/// Which side of a body, across its heading, something is on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Side {
    /// +y of the body's frame.
    Left,
    /// −y of the body's frame.
    Right,
}

impl Side {
    /// +1 left, −1 right: the sign of y in the body's frame.
    pub fn sign(self) -> f64 {
        match self {
            Side::Left => 1.0,
            Side::Right => -1.0,
        }
    }
}

/// Where a body of side `side` at `q` stands beside one at `b`, side on:
/// aligned (mod 90°), one body side across and overlapping along `b`'s
/// axis; `None` when it does not stand beside it.
pub fn side_on(side: f64, b: &Pose, q: &Pose) -> Option<Side> {
    let rel = b.relative(q);
    let beside = (rel.y.abs() - side).abs() < 0.2 * side
        && rel.x.abs() < 0.9 * side
        && wrap_quarter(rel.theta).abs() < 0.2;
    beside.then_some(if rel.y > 0.0 { Side::Left } else { Side::Right })
}

/// Whether any of `others` stands side on (`side_on`) on `b`'s left and
/// whether any stands so on its right.
pub fn sides_on<'a>(
    side: f64,
    b: &Pose,
    others: impl IntoIterator<Item = &'a Pose>,
) -> (bool, bool) {
    let (mut left, mut right) = (false, false);
    for q in others {
        match side_on(side, b, q) {
            Some(Side::Left) => left = true,
            Some(Side::Right) => right = true,
            None => {}
        }
    }
    (left, right)
}

/// If two aligned (mod 90°) square bodies touch face to face over at least
/// half a side, the unit normal of the touching face pointing from `a` to
/// `b` (world frame). The knobs sit on the faces, so corner-to-corner
/// contact cannot engage them.
pub fn face_normal(side: f64, a: &Pose, b: &Pose, tol: f64) -> Option<Vec2> {
    let rel = a.relative(b);
    let (dx, dy) = (rel.x.abs(), rel.y.abs());
    let half = side / 2.0 + tol;
    let local = if (dx - side).abs() <= tol && dy <= half {
        [rel.x.signum(), 0.0]
    } else if (dy - side).abs() <= tol && dx <= half {
        [0.0, rel.y.signum()]
    } else {
        return None;
    };
    let (s, c) = a.theta.sin_cos();
    Some([c * local[0] - s * local[1], s * local[0] + c * local[1]])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn compose_inverse_is_identity() {
        let p = Pose::new(0.3, -1.2, 2.5);
        let q = p.compose(&p.inverse());
        assert!(q.x.abs() < 1e-12 && q.y.abs() < 1e-12 && q.theta.abs() < 1e-12);
        let r = Pose::new(-0.1, 0.4, -0.7);
        let back = p.compose(&p.relative(&r));
        assert!((back.x - r.x).abs() < 1e-12 && (back.y - r.y).abs() < 1e-12);
        assert!(wrap_angle(back.theta - r.theta).abs() < 1e-12);
    }

    #[test]
    fn wrapping_ranges() {
        for k in -40..40 {
            let a = k as f64 * 0.37;
            let w = wrap_angle(a);
            assert!(w > -PI && w <= PI);
            assert!(wrap_angle(w - a).abs() < 1e-9);
            let h = wrap_half(a);
            assert!(h > -FRAC_PI_2 && h <= FRAC_PI_2);
            assert!(wrap_half(h - a).abs() < 1e-9);
            let q = wrap_quarter(a);
            assert!(q > -PI / 4.0 - 1e-12 && q <= PI / 4.0);
        }
        assert_eq!(wrap_half(FRAC_PI_2), FRAC_PI_2);
        assert!((wrap_half(-FRAC_PI_2) - FRAC_PI_2).abs() < 1e-12);
    }

    #[test]
    fn line_neighbours_touch_without_overlap() {
        let body = RobotBody::default();
        let a = Pose::new(0.0, 0.0, 0.3);
        let b = a.compose(&Pose::new(-body.side, 0.0, 0.0));
        assert!(!body.overlaps(&a, &b, 1e-9));
        let c = a.compose(&Pose::new(-body.side * 0.9, 0.0, 0.0));
        assert!(body.overlaps(&a, &c, 1e-9));
        assert!((penetration_depth(body.side, &a, &c) - 0.1 * body.side).abs() < 1e-9);
        assert!((separation(body.side, &a, &c) + 0.1 * body.side).abs() < 1e-9);
        let d = a.compose(&Pose::new(-body.side - 0.007, 0.01, 0.0));
        assert!((separation(body.side, &a, &d) - 0.007).abs() < 1e-9);
        assert!(separation(body.side, &a, &b).abs() < 1e-9);
    }
}
