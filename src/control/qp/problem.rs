//! The Eq. 5–8 problem put to Clarabel: the contact linearisation of
//! Eq. 5, the region half-planes of Eq. 8, the pair rows of Eq. 6 and the
//! objective of Eq. 7, as CSC columns; and the solver's settings.

use super::{MaintainedPair, MaintenanceQp, QpRobot, QpSettings, OBJECTIVE_SCALE};
use crate::control::barrier::BarrierRow;
use crate::geometry::{Pose, Vec2};
use crate::robot::REGION_ROWS;
use clarabel::solver::DefaultSettings;

/// Eq. 5: the linear map u ↦ Δt⁻¹·(c(u) − c₀) and the current contact
/// position c₀ of the point `d` on a robot at `pose`.
pub fn contact_linearisation(pose: &Pose, d: Vec2) -> ([[f64; 2]; 2], Vec2) {
    let (s, c) = pose.theta.sin_cos();
    let m = [[c, -d[0] * s - d[1] * c], [s, d[0] * c - d[1] * s]];
    let c0 = [pose.x + d[0] * c - d[1] * s, pose.y + d[0] * s + d[1] * c];
    (m, c0)
}

/// Clarabel's settings for every block (`max_iter` from the configuration).
pub(super) fn clarabel_settings(max_iter: u32) -> DefaultSettings<f64> {
    DefaultSettings {
        max_iter,
        verbose: false,
        direct_solve_method: "qdldl".to_string(),
        iterative_refinement_enable: false,
        // The objective is in (cm/s)²: a gap of 1e-4 is (0.1 mm/s)².
        tol_gap_abs: 1e-4,
        tol_gap_rel: 1e-5,
        tol_feas: 1e-5,
        tol_ktratio: 1e-5,
        presolve_enable: false,
        input_sparse_dropzeros: false,
        equilibrate_enable: true,
        ..DefaultSettings::default()
    }
}

/// The sign of v̂ that picks a robot's region half (Eq. 8).
pub(super) fn region_sign(r: &QpRobot) -> f64 {
    if r.target[0] < 0.0 {
        -1.0
    } else {
        1.0
    }
}

/// A robot's speed cap: 0 when locked.
pub(super) fn speed_cap(r: &QpRobot) -> f64 {
    if r.locked {
        0.0
    } else {
        r.region.v_max
    }
}

impl MaintenanceQp {
    /// Fills colptr/rowval/nzval (A in CSC), q and b.
    pub(super) fn build(
        &mut self,
        robots: &[QpRobot],
        pairs: &[MaintainedPair],
        barriers: &[BarrierRow],
        dt: f64,
        st: &QpSettings,
    ) {
        let n = robots.len();
        let m = pairs.len();
        let pair_row0 = REGION_ROWS * n;
        let slack_row0 = pair_row0 + 4 * m;
        let barrier_row0 = slack_row0 + m;
        // Which pairs and barrier rows touch each robot, in their order
        // (rows ascend with it).
        let mut touching: Vec<Vec<(usize, usize)>> = vec![Vec::new(); n];
        for (k, p) in pairs.iter().enumerate() {
            touching[p.robots[0]].push((k, 0));
            touching[p.robots[1]].push((k, 1));
        }
        let mut guarded: Vec<Vec<(usize, usize)>> = vec![Vec::new(); n];
        for (k, b) in barriers.iter().enumerate() {
            guarded[b.robots[0]].push((k, 0));
            guarded[b.robots[1]].push((k, 1));
        }
        let lin: Vec<[([[f64; 2]; 2], Vec2); 2]> = pairs
            .iter()
            .map(|p| {
                [
                    contact_linearisation(&robots[p.robots[0]].pose, p.offsets[0]),
                    contact_linearisation(&robots[p.robots[1]].pose, p.offsets[1]),
                ]
            })
            .collect();
        self.colptr.clear();
        self.rowval.clear();
        self.nzval.clear();
        self.q.clear();
        self.b.clear();
        self.colptr.push(0);
        for (i, r) in robots.iter().enumerate() {
            let hp = r.region.half_planes(region_sign(r), speed_cap(r));
            for var in 0..2 {
                for (row, h) in hp.iter().enumerate() {
                    let coef = if var == 0 { h.c_v } else { h.c_omega };
                    // rows 0..4 carry v (row 4 is the speed cap), rows 0..3 and 5..6 carry ω
                    let structural = if var == 0 { row <= 4 } else { row != 4 };
                    if structural {
                        self.rowval.push(REGION_ROWS * i + row);
                        self.nzval.push(coef);
                    }
                }
                for &(k, side) in &touching[i] {
                    let (mat, _) = lin[k][side];
                    let sgn = if side == 0 { dt } else { -dt };
                    for axis in 0..2 {
                        let a = sgn * mat[axis][var];
                        self.rowval.push(pair_row0 + 4 * k + 2 * axis);
                        self.nzval.push(a);
                        self.rowval.push(pair_row0 + 4 * k + 2 * axis + 1);
                        self.nzval.push(-a);
                    }
                }
                for &(k, side) in &guarded[i] {
                    self.rowval.push(barrier_row0 + k);
                    self.nzval.push(barriers[k].coef[side][var]);
                }
                self.colptr.push(self.rowval.len());
            }
            self.q
                .push(-2.0 * OBJECTIVE_SCALE * st.weight_v * r.target[0]);
            self.q
                .push(-2.0 * OBJECTIVE_SCALE * st.weight_omega * r.target[1]);
        }
        for k in 0..m {
            for r in 0..4 {
                self.rowval.push(pair_row0 + 4 * k + r);
                self.nzval.push(-1.0);
            }
            self.rowval.push(slack_row0 + k);
            self.nzval.push(-1.0);
            self.colptr.push(self.rowval.len());
            self.q.push(st.slack_linear);
        }
        for r in robots {
            self.b.extend(
                r.region
                    .half_planes(region_sign(r), speed_cap(r))
                    .iter()
                    .map(|h| h.rhs),
            );
        }
        for l in &lin {
            let e0 = [l[0].1[0] - l[1].1[0], l[0].1[1] - l[1].1[1]];
            for e in e0 {
                self.b.push(st.epsilon - e);
                self.b.push(st.epsilon + e);
            }
        }
        self.b.extend(std::iter::repeat_n(0.0, m));
        self.b.extend(barriers.iter().map(|b| b.bound));
    }
}

/// Predicted contact error (max over x and y) after `dt` under `u` (Eq. 5).
pub fn predicted_error(robots: &[QpRobot], p: &MaintainedPair, u: &[[f64; 2]], dt: f64) -> f64 {
    let [i, j] = p.robots;
    if i >= robots.len() || j >= robots.len() {
        return f64::INFINITY;
    }
    let (mi, ci) = contact_linearisation(&robots[i].pose, p.offsets[0]);
    let (mj, cj) = contact_linearisation(&robots[j].pose, p.offsets[1]);
    let mut worst: f64 = 0.0;
    for axis in 0..2 {
        let a = ci[axis] + dt * (mi[axis][0] * u[i][0] + mi[axis][1] * u[i][1]);
        let b = cj[axis] + dt * (mj[axis][0] * u[j][0] + mj[axis][1] * u[j][1]);
        worst = worst.max((a - b).abs());
    }
    worst
}
