//! Collision avoidance as rows of the maintenance QP: one control barrier
//! function per pair of robots that are not meant to touch (Ames et al.,
//! "Control Barrier Functions: Theory and Applications", 2019; the
//! Robotarium's barrier certificates for unicycles, Wang, Ames and
//! Egerstedt, 2017).
//!
//! For two square bodies i and j the safety function is their gap less a
//! margin, `h = separation(i, j) − margin` (the separating-axis gap, m).
//! The rule is `ḣ ≥ −max(γ·h, c)`: far apart they may close at up to γ·h,
//! so they slow as the gap shrinks, and near contact at up to `c`, the
//! larger of `contact_speed` and the two robots' start-up speeds. A floor
//! below the start-up speed would stop a robot dead beside any other (its
//! wheels do not turn below it), and an idle robot in a docking robot's
//! way could then never be pushed aside or driven round; at `c` contact is
//! soft (the simulator counts contact above 0.08 m/s as a hard collision).
//! ḣ is linear in the two robots' commands,
//! `ḣ = ∂h/∂v_i·v_i + ∂h/∂ω_i·ω_i + ∂h/∂v_j·v_j + ∂h/∂ω_j·ω_j`,
//! the derivatives taken by forward differences of the gap along each
//! robot's heading and about its centre. A row is therefore
//! `−∇h·u ≤ max(γ·h, c)`, met by `u = 0` whatever the poses: the rows never
//! make the QP infeasible and need no slack.
//!
//! The QP shares a row's slowing between its two robots, so an idle
//! robot backs away from one closing on it. A robot held still (the
//! braked root, an uncoupled pilot) is an obstacle instead: its side of
//! the row is zero and only the other robot slows. Robots of one assembly
//! move as one, held by the pair rows: the caller gives them one group
//! label, and pairs inside a group get no row. A robot docking to another
//! gets a row like any other: the floor `c` lets it touch, and its insert
//! is far slower than `c`. The variants measured against these choices are
//! in `docs/decisions/014-avoidance-as-barrier-rows.md`.

use crate::geometry::{PlacedSquare, Pose};
use crate::robot::FeasibilityRegion;
use serde::{Deserialize, Serialize};

/// Gains of the barrier rows (`[control.barrier]`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BarrierParams {
    /// Whether the QP gets barrier rows at all.
    pub enabled: bool,
    /// γ of `ḣ ≥ −γ·h`, 1/s: the closing speed allowed per metre of gap.
    pub gamma: f64,
    /// The gap (m) at which γ·h reaches zero.
    pub margin: f64,
    /// The closing speed (m/s) always allowed, however near: at least
    /// each robot's start-up speed.
    pub contact_speed: f64,
}

impl Default for BarrierParams {
    fn default() -> Self {
        BarrierParams {
            enabled: true,
            gamma: 4.0,
            margin: 0.002,
            contact_speed: 0.075,
        }
    }
}

impl BarrierParams {
    /// Checks the gains; the error names the key.
    pub fn validate(&self) -> Result<(), String> {
        use crate::control::params::{check_non_negative, check_positive};
        check_positive("control.barrier", &[("gamma", self.gamma)])?;
        check_non_negative(
            "control.barrier",
            &[
                ("margin", self.margin),
                ("contact_speed", self.contact_speed),
            ],
        )
    }
}

/// One barrier row of the QP: `coef[0]·u_i + coef[1]·u_j ≤ bound` for
/// `robots = [i, j]`, each `coef` over (v, ω).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BarrierRow {
    /// The two robots.
    pub robots: [usize; 2],
    /// −∂h/∂(v, ω) of each robot.
    pub coef: [[f64; 2]; 2],
    /// max(γ·h, c), m/s.
    pub bound: f64,
}

impl BarrierRow {
    /// How far `u` (one command per robot) exceeds the row (≤ 0 when met).
    pub fn excess(&self, u: &[[f64; 2]]) -> f64 {
        let [i, j] = self.robots;
        let dot = |c: [f64; 2], x: [f64; 2]| c[0] * x[0] + c[1] * x[1];
        dot(self.coef[0], u[i]) + dot(self.coef[1], u[j]) - self.bound
    }
}

/// Step of the forward differences: 10 µm along the heading, 10 µrad about
/// the centre.
const STEP: f64 = 1e-5;

/// A robot's body where it stands, and where a step `STEP` of v and of ω
/// would put it: what the forward differences of the gap compare.
struct Stepped {
    now: PlacedSquare,
    ahead: PlacedSquare,
    turned: PlacedSquare,
}

impl Stepped {
    fn new(side: f64, a: &Pose) -> Self {
        let (s, c) = a.theta.sin_cos();
        let moved = |dx: f64, dth: f64| Pose::new(a.x + dx * c, a.y + dx * s, a.theta + dth);
        Stepped {
            now: PlacedSquare::new(side, a),
            ahead: PlacedSquare::new(side, &moved(STEP, 0.0)),
            turned: PlacedSquare::new(side, &moved(0.0, STEP)),
        }
    }

    /// ∂h/∂(v, ω) of this robot for the gap `gap` to the body `b`.
    fn gap_gradient(&self, b: &PlacedSquare, gap: f64) -> [f64; 2] {
        [
            (self.ahead.separation(b) - gap) / STEP,
            (self.turned.separation(b) - gap) / STEP,
        ]
    }
}

/// The robots of a barrier scene: body side, poses, and per robot its
/// feasibility region (bounding how fast it can close), its start-up speed
/// (m/s) and its exemption group label.
#[derive(Debug, Clone, Copy)]
pub struct BarrierScene<'a> {
    /// Body side L, m.
    pub side: f64,
    /// One pose per robot.
    pub poses: &'a [Pose],
    /// One feasibility region per robot.
    pub regions: &'a [FeasibilityRegion],
    /// One start-up speed per robot, m/s.
    pub start_speed: &'a [f64],
    /// One exemption label per robot: robots with the same label get no row.
    pub group: &'a [usize],
    /// Per robot, whether it is held still (braked): an obstacle the other
    /// robot of a row keeps clear of, never moved to make room.
    pub still: &'a [bool],
}

/// The barrier rows of `scene`: every pair of robots in different groups
/// whose row could bind within the regions' limits.
pub fn barrier_rows(scene: &BarrierScene, prm: &BarrierParams) -> Vec<BarrierRow> {
    let BarrierScene {
        side,
        poses,
        regions,
        start_speed,
        group,
        still,
    } = *scene;
    let n = poses.len();
    let half_diagonal = side * std::f64::consts::FRAC_1_SQRT_2;
    // The fastest a robot's body can close on anything: its top speed
    // (vertex B of its region, or the speed cap) plus its corners' speed
    // about the centre at its fastest turn.
    let reach: Vec<f64> = regions
        .iter()
        .map(|r| r.v_max.min(r.b_v) + r.omega_max.min(r.a[1].abs()) * half_diagonal)
        .collect();
    // Built on first use: most robots are in no candidate pair.
    let mut bodies: Vec<Option<Stepped>> = Vec::new();
    bodies.resize_with(n, || None);
    let mut rows = Vec::new();
    for i in 0..n {
        for j in i + 1..n {
            if group[i] == group[j] || (still[i] && still[j]) {
                continue;
            }
            // The gap is at least the centre distance less two half
            // diagonals; a row that cannot bind is left out.
            let closing = reach[i] + reach[j];
            if !poses[i].within(
                &poses[j],
                2.0 * half_diagonal + prm.margin + closing / prm.gamma,
            ) {
                continue;
            }
            for k in [i, j] {
                if bodies[k].is_none() {
                    bodies[k] = Some(Stepped::new(side, &poses[k]));
                }
            }
            let (Some(bi), Some(bj)) = (&bodies[i], &bodies[j]) else {
                continue;
            };
            let gap = bi.now.separation(&bj.now);
            let h = gap - prm.margin;
            let floor = prm.contact_speed.max(start_speed[i]).max(start_speed[j]);
            let bound = (prm.gamma * h).max(floor);
            if bound > closing {
                continue;
            }
            let gradient = |r: usize, a: &Stepped, b: &Stepped| {
                if still[r] {
                    [0.0, 0.0]
                } else {
                    a.gap_gradient(&b.now, gap)
                }
            };
            let gi = gradient(i, bi, bj);
            let gj = gradient(j, bj, bi);
            rows.push(BarrierRow {
                robots: [i, j],
                coef: [[-gi[0], -gi[1]], [-gj[0], -gj[1]]],
                bound,
            });
        }
    }
    rows
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::robot::RobotKind;

    const SIDE: f64 = 0.05;

    fn rows(poses: &[Pose], group: &[usize], start: f64) -> Vec<BarrierRow> {
        let regions = vec![FeasibilityRegion::for_kind(RobotKind::NonPilot); poses.len()];
        let start_speed = vec![start; poses.len()];
        let still = vec![false; poses.len()];
        let scene = BarrierScene {
            side: SIDE,
            poses,
            regions: &regions,
            start_speed: &start_speed,
            group,
            still: &still,
        };
        barrier_rows(&scene, &BarrierParams::default())
    }

    /// Two robots nose to nose 4 cm apart: driving at each other closes the
    /// gap at the sum of their speeds, the row allows γ·(gap − margin), and
    /// backing away is always allowed.
    #[test]
    fn a_row_limits_the_closing_speed_to_gamma_times_the_gap() {
        let poses = [
            Pose::new(0.0, 0.0, 0.0),
            Pose::new(0.09, 0.0, std::f64::consts::PI),
        ];
        let prm = BarrierParams::default();
        let rows = rows(&poses, &[0, 1], 0.0);
        assert_eq!(rows.len(), 1);
        let row = rows[0];
        assert!((row.bound - prm.gamma * (0.04 - prm.margin)).abs() < 1e-9);
        // each robot's forward drive closes the gap one for one
        assert!((row.coef[0][0] - 1.0).abs() < 1e-6, "{row:?}");
        assert!((row.coef[1][0] - 1.0).abs() < 1e-6, "{row:?}");
        let fast = [[0.1, 0.0], [0.1, 0.0]];
        let slow = [[0.07, 0.0], [0.07, 0.0]];
        let away = [[-0.2, 0.0], [-0.2, 0.0]];
        assert!(row.excess(&fast) > 0.0);
        assert!(row.excess(&slow) <= 0.0);
        assert!(row.excess(&away) <= 0.0);
    }

    /// Robots of one group, or far apart, get no row; touching robots of
    /// different groups may close at the contact speed, or at the faster
    /// one's start-up speed, and no faster.
    #[test]
    fn near_contact_the_closing_speed_is_the_floor() {
        let touching = [Pose::new(0.0, 0.0, 0.0), Pose::new(0.05, 0.0, 0.0)];
        assert!(rows(&touching, &[3, 3], 0.0).is_empty());
        let floor = BarrierParams::default().contact_speed;
        let r = rows(&touching, &[0, 1], 0.0);
        assert_eq!(r.len(), 1);
        assert_eq!(r[0].bound, floor);
        // driving the rear robot into the front one closes; driving both
        // forward together does not
        assert!(r[0].excess(&[[floor + 0.01, 0.0], [0.0, 0.0]]) > 0.0);
        assert!((r[0].excess(&[[0.15, 0.0], [0.15, 0.0]]) + floor).abs() < 1e-6);
        let r = rows(&touching, &[0, 1], 0.09);
        assert_eq!(r[0].bound, 0.09);
        let far = [Pose::new(0.0, 0.0, 0.0), Pose::new(1.0, 0.0, 0.0)];
        assert!(rows(&far, &[0, 1], 0.0).is_empty());
    }

    /// Passing beside a robot along its face neither closes nor opens the
    /// gap: the row does not slow a robot driving past.
    #[test]
    fn driving_past_beside_is_not_limited() {
        let poses = [Pose::new(0.0, 0.0, 0.0), Pose::new(0.0, 0.053, 0.0)];
        let r = rows(&poses, &[0, 1], 0.0);
        assert_eq!(r.len(), 1);
        assert!(r[0].coef[0][0].abs() < 1e-6, "{:?}", r[0]);
        assert!(r[0].excess(&[[0.2, 0.0], [0.0, 0.0]]) <= 0.0);
    }

    /// A robot that holds still is an obstacle: its side of the row is zero,
    /// so only the other robot slows; two robots holding still get no row.
    #[test]
    fn a_robot_holding_still_is_never_moved_to_make_room() {
        let poses = [
            Pose::new(0.0, 0.0, 0.0),
            Pose::new(0.07, 0.0, std::f64::consts::PI),
        ];
        let regions = [FeasibilityRegion::for_kind(RobotKind::NonPilot); 2];
        let scene = |still: &[bool; 2]| {
            let s = BarrierScene {
                side: SIDE,
                poses: &poses,
                regions: &regions,
                start_speed: &[0.0; 2],
                group: &[0, 1],
                still,
            };
            barrier_rows(&s, &BarrierParams::default())
        };
        let r = scene(&[true, false]);
        assert_eq!(r.len(), 1);
        assert_eq!(r[0].coef[0], [0.0, 0.0]);
        assert!((r[0].coef[1][0] - 1.0).abs() < 1e-6, "{:?}", r[0]);
        assert!(scene(&[true, true]).is_empty());
    }
}
