//! Routes round other robots for a moving robot (our addition; the paper
//! has none).
//!
//! Eq. 2 steers straight at the aim, so a robot whose target lies behind
//! another robot drives into it. When the straight segment to where the approach is heading passes
//! too close to another robot, the controller asks for a route: A* on a grid
//! over the floor (cells of `cell` m, 8-connected) in which cells closer
//! than `clearance` to a robot's body cost many times their length (they are
//! not forbidden, so a robot that starts or must end close to another one
//! still gets a route out). The robot then steers at a point one look-ahead
//! along that route.

use super::align::Way;
use crate::geometry::{closest_on_segment, dist, segment_distance, Pose, Vec2};
use pathfinding::directed::astar::astar;

/// Settings of the router.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RouteSettings {
    /// Body side L, m.
    pub side: f64,
    /// Distance (m) a route keeps between the robot's centre and any other
    /// robot's body: half the body's diagonal plus a margin.
    pub clearance: f64,
    /// Grid cell, m.
    pub cell: f64,
}

impl RouteSettings {
    /// The controller's router for bodies of side `side` (m): cells of
    /// [`CELL`], a clearance of half the diagonal plus [`MARGIN`].
    pub fn for_body(side: f64) -> Self {
        RouteSettings {
            side,
            clearance: side * std::f64::consts::FRAC_1_SQRT_2 + MARGIN,
            cell: CELL,
        }
    }

    /// How far (m) from a body's centre a point can still be within the
    /// clearance of the body: the clearance plus half its diagonal.
    fn reach(&self) -> f64 {
        self.clearance + self.side * std::f64::consts::FRAC_1_SQRT_2
    }
}

/// Grid cell of the controller's router, m.
pub const CELL: f64 = 0.01;
/// Least clearance a route keeps beyond the bodies' corners, m.
pub const MARGIN: f64 = 0.005;

/// How much more a cell inside the clearance costs than a free one.
const CROWDED_COST: u32 = 40;
/// Free floor around the robots and the goal in which routes may run, m.
const BORDER: f64 = 0.15;

/// Distance from `p` to the body of a robot at `o` (0 inside it), m.
pub fn distance_to_body(side: f64, o: &Pose, p: Vec2) -> f64 {
    let q = o.inverse().transform_point(p);
    let h = side / 2.0;
    let dx = (q[0].abs() - h).max(0.0);
    let dy = (q[1].abs() - h).max(0.0);
    dx.hypot(dy)
}

/// Whether the straight segment from `a` to `b` keeps `clearance` from every
/// obstacle (sampled every half cell).
pub fn segment_clear(a: Vec2, b: Vec2, obstacles: &[Pose], s: &RouteSettings) -> bool {
    // A body is no nearer to a point than its centre less half its
    // diagonal, so bodies whose centre keeps that much more than the
    // clearance from the whole segment pass every sample: only the others
    // are sampled (the same answer, without a sine per sample and robot).
    let reach = s.reach();
    let steps = (dist(a, b) / (0.5 * s.cell)).ceil().max(1.0) as usize;
    obstacles
        .iter()
        .filter(|o| segment_distance([o.x, o.y], a, b) < reach)
        .all(|o| {
            (0..=steps).all(|k| {
                let t = k as f64 / steps as f64;
                let p = [a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])];
                distance_to_body(s.side, o, p) >= s.clearance
            })
        })
}

/// The centre of cell `c` of a grid of `cell` m cells from the centre
/// `origin`.
fn cell_centre(origin: Vec2, cell: f64, c: (i32, i32)) -> Vec2 {
    [
        origin[0] + f64::from(c.0) * cell,
        origin[1] + f64::from(c.1) * cell,
    ]
}

/// The cells (row-major, `nx` × `ny` from the centre `origin`) whose centre
/// is closer than the clearance to a body. Each body marks the cells near
/// it: a cell whose centre is further than the clearance plus half the
/// diagonal from a body's centre is clear of it, so only the square of
/// cells round it is tested: the grid of testing every cell against every
/// body, without a sine and cosine per cell and body (decision 034).
fn crowded_cells(
    origin: Vec2,
    nx: i32,
    ny: i32,
    obstacles: &[Pose],
    s: &RouteSettings,
) -> Vec<bool> {
    let mut crowded = vec![false; (nx * ny) as usize];
    let reach = s.reach();
    let cells_round = |c: f64, o: f64, n: i32| {
        let lo = ((c - reach - o) / s.cell).floor().max(0.0) as i32;
        let hi = ((c + reach - o) / s.cell).ceil().min(f64::from(n - 1)) as i32;
        lo..=hi
    };
    for o in obstacles {
        for y in cells_round(o.y, origin[1], ny) {
            for x in cells_round(o.x, origin[0], nx) {
                let k = (y * nx + x) as usize;
                let p = cell_centre(origin, s.cell, (x, y));
                if !crowded[k] && distance_to_body(s.side, o, p) < s.clearance {
                    crowded[k] = true;
                }
            }
        }
    }
    crowded
}

/// A route from `from` to `to` round `obstacles`, as points from `from` to
/// `to` (cell centres in between), or `None` if the grid holds no route.
pub fn route(from: Vec2, to: Vec2, obstacles: &[Pose], s: &RouteSettings) -> Option<Vec<Vec2>> {
    // Only robots near the straight way shape the route; one far off (a
    // robot dragged across the arena) would blow the grid up for nothing.
    let near: Vec<Pose> = obstacles
        .iter()
        .filter(|o| segment_distance([o.x, o.y], from, to) < BORDER + s.side)
        .copied()
        .collect();
    let obstacles = &near[..];
    let (mut lo, mut hi) = (
        [from[0].min(to[0]), from[1].min(to[1])],
        [from[0].max(to[0]), from[1].max(to[1])],
    );
    for o in obstacles {
        lo = [lo[0].min(o.x), lo[1].min(o.y)];
        hi = [hi[0].max(o.x), hi[1].max(o.y)];
    }
    let origin = [lo[0] - BORDER, lo[1] - BORDER];
    let nx = ((hi[0] - lo[0] + 2.0 * BORDER) / s.cell).ceil() as i32 + 1;
    let ny = ((hi[1] - lo[1] + 2.0 * BORDER) / s.cell).ceil() as i32 + 1;
    if nx <= 0 || ny <= 0 || nx as i64 * ny as i64 > 1_000_000 {
        return None;
    }
    let centre = |c: (i32, i32)| cell_centre(origin, s.cell, c);
    let crowded = crowded_cells(origin, nx, ny, obstacles, s);
    let cell_of = |p: Vec2| {
        (
            (((p[0] - origin[0]) / s.cell).round() as i32).clamp(0, nx - 1),
            (((p[1] - origin[1]) / s.cell).round() as i32).clamp(0, ny - 1),
        )
    };
    let (start, goal) = (cell_of(from), cell_of(to));
    // costs in tenths of a cell: 10 straight, 14 diagonal
    let step_cost = |c: (i32, i32), diagonal: bool| {
        let base = if diagonal { 14 } else { 10 };
        if crowded[(c.1 * nx + c.0) as usize] {
            base * CROWDED_COST
        } else {
            base
        }
    };
    let (cells, _) = astar(
        &start,
        |&(x, y)| {
            let mut next = Vec::with_capacity(8);
            for dx in -1..=1 {
                for dy in -1..=1 {
                    let c = (x + dx, y + dy);
                    if (dx, dy) == (0, 0) || c.0 < 0 || c.1 < 0 || c.0 >= nx || c.1 >= ny {
                        continue;
                    }
                    next.push((c, step_cost(c, dx != 0 && dy != 0)));
                }
            }
            next
        },
        |&(x, y)| {
            let (dx, dy) = ((x - goal.0).unsigned_abs(), (y - goal.1).unsigned_abs());
            10 * dx.max(dy) + 4 * dx.min(dy)
        },
        |c| *c == goal,
    )?;
    let mut points: Vec<Vec2> = Vec::with_capacity(cells.len() + 1);
    points.push(from);
    points.extend(cells.iter().skip(1).map(|&c| centre(c)));
    if let Some(last) = points.last_mut() {
        *last = to;
    }
    Some(points)
}

/// The point `lookahead` m along `route` from its start (its end if shorter).
pub fn point_along(route: &[Vec2], lookahead: f64) -> Vec2 {
    let mut left = lookahead;
    for w in route.windows(2) {
        let d = dist(w[0], w[1]);
        if d >= left && d > 0.0 {
            let t = left / d;
            return [
                w[0][0] + t * (w[1][0] - w[0][0]),
                w[0][1] + t * (w[1][1] - w[0][1]),
            ];
        }
        left -= d;
    }
    route.last().copied().unwrap_or([0.0, 0.0])
}

/// The point `lookahead` m along `route` beyond the point of it nearest to
/// `from`, or `None` if `from` is more than `stray` m off the route.
pub fn carrot_on(route: &[Vec2], from: Vec2, lookahead: f64, stray: f64) -> Option<Vec2> {
    let (k, foot) = route
        .windows(2)
        .enumerate()
        .map(|(k, w)| (k, closest_on_segment(from, w[0], w[1])))
        .min_by(|a, b| dist(from, a.1).total_cmp(&dist(from, b.1)))?;
    if dist(from, foot) > stray {
        return None;
    }
    let mut rest = Vec::with_capacity(route.len() - k);
    rest.push(foot);
    rest.extend_from_slice(&route[k + 1..]);
    Some(point_along(&rest, lookahead))
}

/// How far along its route a robot aims, m.
pub const LOOKAHEAD: f64 = 0.05;
/// A robot follows the route it was given for this long (s) before the
/// router is asked again ...
pub const HOLD: f64 = 1.0;
/// ... unless it strays this far (m) from the route.
pub const STRAY: f64 = 0.01;

/// A route round other robots a robot keeps to for a while. Planned afresh
/// every tick, two ways round an obstacle of nearly equal cost took turns
/// with every millimetre of mocap noise, and the robot drove forward and
/// back on the spot for good.
#[derive(Debug, Clone, PartialEq)]
pub struct KeptRoute {
    /// Points from where the robot stood when it was planned to its aim.
    pub path: Vec<Vec2>,
    /// The aim it was planned for.
    pub aim: Vec2,
    /// When it was planned, s.
    pub since: f64,
    /// The way the robot drives along it.
    pub way: Way,
}

impl KeptRoute {
    /// The point [`LOOKAHEAD`] along the route from its start.
    pub fn first_carrot(&self) -> Vec2 {
        point_along(&self.path, LOOKAHEAD)
    }

    /// The point [`LOOKAHEAD`] along the route beyond the point of it
    /// nearest to `from`, for a robot now heading for `aim` at `now_s`,
    /// while the route still serves: planned less than [`HOLD`] ago for an
    /// aim less than `aim_move` m from `aim`, with the robot within
    /// [`STRAY`] of it. `None` asks for a new route.
    ///
    /// An aim that moved less than `aim_move` takes the route's end with
    /// it: re-planned for every centimetre, a pre-dock point that jittered
    /// by one step of its clearance search switched the route between the
    /// two ways round an assembly every tick, and the robot rocked on the
    /// spot between them for good.
    pub fn carrot(&mut self, now_s: f64, from: Vec2, aim: Vec2, aim_move: f64) -> Option<Vec2> {
        if now_s - self.since >= HOLD || dist(self.aim, aim) >= aim_move {
            return None;
        }
        if let Some(end) = self.path.last_mut() {
            *end = aim;
        }
        carrot_on(&self.path, from, LOOKAHEAD, STRAY)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn settings() -> RouteSettings {
        RouteSettings {
            side: 0.05,
            clearance: 0.041,
            cell: 0.01,
        }
    }

    #[test]
    fn body_distance() {
        let o = Pose::new(1.0, 0.0, std::f64::consts::FRAC_PI_2);
        assert_eq!(distance_to_body(0.05, &o, [1.0, 0.0]), 0.0);
        assert!((distance_to_body(0.05, &o, [1.1, 0.0]) - 0.075).abs() < 1e-12);
        let corner = distance_to_body(0.05, &o, [1.125, 0.125]);
        assert!((corner - 0.1 * std::f64::consts::SQRT_2).abs() < 1e-12);
    }

    /// Marking cells body by body gives the grid of testing every cell
    /// against every body, robots overlapping the grid's edges included.
    #[test]
    fn crowded_cells_are_every_cell_near_a_body() {
        use rand::{Rng, SeedableRng};
        let s = settings();
        let mut rng = rand_pcg::Pcg64::seed_from_u64(3);
        let origin = [-0.1, -0.2];
        let (nx, ny) = (60, 45);
        let bodies: Vec<Pose> = (0..40)
            .map(|_| {
                Pose::new(
                    rng.random_range(-0.2..0.6),
                    rng.random_range(-0.3..0.35),
                    rng.random_range(-3.2..3.2),
                )
            })
            .collect();
        let every: Vec<bool> = (0..nx * ny)
            .map(|k| {
                let p = [
                    origin[0] + f64::from(k % nx) * s.cell,
                    origin[1] + f64::from(k / nx) * s.cell,
                ];
                bodies
                    .iter()
                    .any(|o| distance_to_body(s.side, o, p) < s.clearance)
            })
            .collect();
        let marked = crowded_cells(origin, nx, ny, &bodies, &s);
        assert!(every.iter().filter(|c| **c).count() > 100);
        assert_eq!(marked, every);
    }

    /// The route round a robot standing between start and goal keeps the
    /// clearance everywhere but at its ends, and is not much longer than
    /// the way round.
    #[test]
    fn routes_round_a_robot_in_the_way() {
        let s = settings();
        let obstacles = [Pose::new(0.0, 0.0, 0.3)];
        let (a, b) = ([-0.15, 0.0], [0.15, 0.0]);
        assert!(!segment_clear(a, b, &obstacles, &s));
        let r = route(a, b, &obstacles, &s).expect("a route");
        assert_eq!(r[0], a);
        assert_eq!(*r.last().unwrap(), b);
        for p in &r {
            assert!(
                distance_to_body(s.side, &obstacles[0], *p) >= s.clearance - 1e-9,
                "{p:?}"
            );
        }
        let length: f64 = r.windows(2).map(|w| dist(w[0], w[1])).sum();
        assert!(length < 0.45, "{length}");
        let carrot = point_along(&r, 0.05);
        assert!((dist(a, carrot) - 0.05).abs() < 0.011);
    }

    /// A robot far off the way (dragged across the arena) changes nothing:
    /// it neither bends the route nor grows the grid.
    #[test]
    fn a_robot_far_off_the_way_is_ignored() {
        let s = settings();
        let (a, b) = ([-0.15, 0.0], [0.15, 0.0]);
        let near = [Pose::new(0.0, 0.0, 0.3)];
        let with_far = [near[0], Pose::new(4.0, 3.0, 0.0)];
        assert_eq!(route(a, b, &near, &s), route(a, b, &with_far, &s));
        assert!((segment_distance([0.0, 0.1], a, b) - 0.1).abs() < 1e-12);
        assert!((segment_distance([0.25, 0.0], a, b) - 0.1).abs() < 1e-12);
    }

    /// Skipping the bodies too far from the segment to matter gives the
    /// answer of sampling every body.
    #[test]
    fn far_bodies_skipped_change_no_answer() {
        use rand::{Rng, SeedableRng};
        let s = settings();
        let mut rng = rand_pcg::Pcg64::seed_from_u64(8);
        let mut blocked = 0;
        for _ in 0..300 {
            let mut point = || [rng.random_range(-0.3..0.3), rng.random_range(-0.3..0.3)];
            let (a, b) = (point(), point());
            let obstacles: Vec<Pose> = (0..6)
                .map(|_| {
                    let p = point();
                    Pose::new(p[0], p[1], 0.7 * p[0] / 0.3 * std::f64::consts::PI)
                })
                .collect();
            let steps = (dist(a, b) / (0.5 * s.cell)).ceil().max(1.0) as usize;
            let every = (0..=steps).all(|k| {
                let t = k as f64 / steps as f64;
                let p = [a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])];
                obstacles
                    .iter()
                    .all(|o| distance_to_body(s.side, o, p) >= s.clearance)
            });
            assert_eq!(segment_clear(a, b, &obstacles, &s), every);
            blocked += usize::from(!every);
        }
        assert!(blocked > 30 && blocked < 270, "{blocked}");
    }

    /// Round a robot standing between start and aim, an aim that jitters
    /// back and forth by 1.2 cm (less than a body side) keeps the route
    /// and its way round, and the route ends at the latest aim; an aim
    /// that moves a body side, or a route held for `HOLD`, asks for a new
    /// one.
    #[test]
    fn a_kept_route_follows_an_aim_that_jitters() {
        let s = settings();
        let obstacles = [Pose::new(0.0, 0.0, 0.0)];
        let (from, aim) = ([-0.15, 0.0], [0.15, 0.0]);
        let path = route(from, aim, &obstacles, &s).expect("a route");
        let mut kept = KeptRoute {
            path,
            aim,
            since: 0.0,
            way: Way::Forward,
        };
        // a robot on the route, before the obstacle
        let on = *kept
            .path
            .iter()
            .min_by(|a, b| (a[0] + 0.05).abs().total_cmp(&(b[0] + 0.05).abs()))
            .unwrap();
        let first = kept.carrot(0.0, on, aim, s.side).expect("kept");
        assert!(first[1].abs() > 0.03, "the route bends round: {first:?}");
        for k in 1..50 {
            let jittered = [aim[0] + 0.012 * (k % 2) as f64, aim[1]];
            let c = kept
                .carrot(0.01 * k as f64, on, jittered, s.side)
                .expect("kept");
            assert!(dist(c, first) < 1e-9, "tick {k}: {c:?} for {first:?}");
            assert_eq!(*kept.path.last().unwrap(), jittered);
        }
        assert_eq!(kept.clone().carrot(0.5, from, [0.15, 0.06], s.side), None);
        assert_eq!(kept.carrot(HOLD, from, aim, s.side), None);
    }

    #[test]
    fn a_free_segment_is_clear() {
        let s = settings();
        let obstacles = [Pose::new(0.0, 0.3, 0.0)];
        assert!(segment_clear([-0.15, 0.0], [0.15, 0.0], &obstacles, &s));
    }

    /// A kept route is followed from the robot's nearest point on it, and
    /// given up once the robot is off it.
    #[test]
    fn the_carrot_runs_ahead_of_the_nearest_point_of_the_route() {
        let path = [[0.0, 0.0], [0.1, 0.0], [0.1, 0.1]];
        let c = carrot_on(&path, [0.05, 0.004], 0.03, 0.01).unwrap();
        assert!(dist(c, [0.08, 0.0]) < 1e-12, "{c:?}");
        let round_the_corner = carrot_on(&path, [0.09, 0.0], 0.03, 0.01).unwrap();
        assert!(
            dist(round_the_corner, [0.1, 0.02]) < 1e-12,
            "{round_the_corner:?}"
        );
        assert_eq!(carrot_on(&path, [0.05, 0.02], 0.03, 0.01), None, "strayed");
        assert_eq!(
            carrot_on(&path[..1], [0.0, 0.0], 0.03, 0.01),
            None,
            "no segment"
        );
    }
}
