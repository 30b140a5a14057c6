//! Connection pair maintenance (paper Sec. III-B, Eq. 5–8), solved with
//! Clarabel every tick.
//!
//! Variables `x = [v₁, ω₁, …, v_N, ω_N, s₁, …, s_M]`: one (v, ω) per robot and
//! one slack per maintained connection pair. Objective
//! `Σ w_v(v−v̂)² + w_ω(ω−ω̂)² + Σ (ρ₂ s² + ρ₁ s)` (Eq. 7 with weights and
//! slack penalties). Constraints (Eq. 8), all `Ax ≤ b`:
//! - per robot, the half of its feasibility region chosen by the sign of v̂
//!   (7 rows; a locked robot has its speed cap at 0, which forces u = 0);
//! - per maintained pair, Eq. 6 on the linearised contact positions of Eq. 5
//!   after Δt: `|c_i − c_j| ≤ ε + s` on x and y (4 rows), and `s ≥ 0`.
//!
//! The slack makes the problem feasible by construction (u = 0, large s);
//! a pair whose slack is not zero is reported as violated. A solver failure
//! gives the safe command (every robot still) and a status, never a panic.
//!
//! The problem separates: robots with no maintained pair are projected
//! onto their region exactly, and robots joined by maintained pairs form
//! blocks that share no variable or row, each solved on its own
//! ([`QpFormulation::Blocks`]). A block is not solved when its robots'
//! targets, each projected onto its own region, already keep every pair
//! within ε: they minimise the objective under the region rows alone and
//! meet the pair rows with zero slack, so they are the optimum
//! (`TargetsFeasible`). The CSC matrices are
//! built column by column, and each block's solver is reused through
//! `update_q/update_A/update_b` while its structure is unchanged.

use crate::geometry::{Pose, Vec2};
use crate::robot::{FeasibilityRegion, REGION_ROWS};
use crate::stats::DisjointSets;
use clarabel::algebra::CscMatrix;
use clarabel::solver::{DefaultSettings, DefaultSolver, IPSolver, NonnegativeConeT, SolverStatus};
use serde::Serialize;
use std::collections::HashMap;

/// The velocity part of the objective is measured in (cm/s)², not (m/s)²:
/// errors of a few mm/s then weigh about 1 against the solver's absolute
/// tolerances, instead of disappearing below them.
pub const OBJECTIVE_SCALE: f64 = 1e4;

/// A clock the caller may lend the QP to time its solve with: seconds
/// since any fixed epoch. The core reads no clock of its own; the time is
/// reported only, and no decision depends on it.
pub type Stopwatch = fn() -> f64;

/// One robot's data for the QP.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct QpRobot {
    /// Current pose.
    pub pose: Pose,
    /// Feasibility region.
    pub region: FeasibilityRegion,
    /// Target input û = (v̂, ω̂).
    pub target: [f64; 2],
    /// Hold the robot still (u = 0): pilots not yet coupled, robots that just
    /// completed a pair.
    pub locked: bool,
}

/// One maintained connection pair: a point on each of two robots that must
/// stay together.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MaintainedPair {
    /// The two robots.
    pub robots: [usize; 2],
    /// The connection point on each robot, in that robot's frame, m.
    pub offsets: [Vec2; 2],
}

/// Weights and limits of the QP.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct QpSettings {
    /// ε of Eq. 6, m.
    pub epsilon: f64,
    /// Weight on (v − v̂)².
    pub weight_v: f64,
    /// Weight on (ω − ω̂)².
    pub weight_omega: f64,
    /// Quadratic slack penalty.
    pub slack_quadratic: f64,
    /// Linear slack penalty.
    pub slack_linear: f64,
    /// Solver iteration cap.
    pub max_iter: u32,
}

/// Outcome class of one QP solve.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum QpStatus {
    /// Solved to the requested accuracy.
    Solved,
    /// Solved to reduced accuracy; the solution is used.
    AlmostSolved,
    /// No maintained pairs: every command is the exact projection of its
    /// target onto the robot's region; no solver ran.
    #[default]
    Trivial,
    /// In every block, the targets projected onto their regions kept every
    /// pair within ε: the projections are the optimum; no solver ran.
    TargetsFeasible,
    /// Inputs contained NaN or infinity; nothing was solved.
    InvalidInput,
    /// Clarabel rejected the problem data.
    SetupFailed,
    /// Clarabel reported (near) infeasibility — should not happen thanks to
    /// the slacks.
    Infeasible,
    /// Iteration limit reached.
    MaxIterations,
    /// Numerical trouble or lack of progress.
    NumericalError,
}

impl QpStatus {
    /// Whether the solution is used (otherwise the safe fallback is).
    pub fn is_usable(self) -> bool {
        matches!(
            self,
            QpStatus::Solved
                | QpStatus::AlmostSolved
                | QpStatus::Trivial
                | QpStatus::TargetsFeasible
        )
    }
}

/// Result of one QP solve.
#[derive(Debug, Clone, PartialEq)]
pub struct QpOutcome {
    /// The command (v, ω) per robot; all zero on a fallback.
    pub u: Vec<[f64; 2]>,
    /// Solver status.
    pub status: QpStatus,
    /// Whether the safe fallback (all still) replaced the solution.
    pub fallback: bool,
    /// Interior-point iterations, summed over the blocks that were solved.
    pub iterations: u32,
    /// Time the solves took this tick (summed over blocks), s: by the
    /// caller's [`Stopwatch`] around each solver call when one is lent
    /// (`set_stopwatch`), else by Clarabel's own timers. No time limit is
    /// set, so results never depend on it. Set-up after a rebuild is not
    /// included.
    pub solve_time_s: f64,
    /// Per maintained pair, the predicted contact error after Δt under `u`
    /// (max over x and y, m).
    pub pair_error: Vec<f64>,
    /// Per maintained pair, whether Eq. 6 holds (slack zero).
    pub pair_satisfied: Vec<bool>,
    /// Whether every block that went to the solver reused its solver from
    /// an earlier tick (false when none went to it).
    pub reused: bool,
}

/// Eq. 5: the linear map u ↦ Δt⁻¹·(c(u) − c₀) and the current contact
/// position c₀ of the point `d` on a robot at `pose`.
pub fn contact_linearisation(pose: &Pose, d: Vec2) -> ([[f64; 2]; 2], Vec2) {
    let (s, c) = pose.theta.sin_cos();
    let m = [[c, -d[0] * s - d[1] * c], [s, d[0] * c - d[1] * s]];
    let c0 = [pose.x + d[0] * c - d[1] * s, pose.y + d[0] * s + d[1] * c];
    (m, c0)
}

/// How the QP is put to Clarabel.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum QpFormulation {
    /// One problem per block of robots joined by maintained pairs (the
    /// objective and the constraints separate along them, so the optimum is
    /// the same), and no solver for a block whose projected targets already
    /// keep every pair: they are then the optimum.
    #[default]
    Blocks,
    /// One problem for every robot with a maintained pair, always solved:
    /// the formulation before blocks, kept as the benches' baseline.
    Single,
}

/// One block's cached Clarabel solver, reused while the block's structure
/// (its robots, pairs and weights) is unchanged.
struct CachedSolver {
    solver: DefaultSolver<f64>,
    used: bool,
}

/// The maintenance QP with a reusable Clarabel solver per block.
#[derive(Default)]
pub struct MaintenanceQp {
    solvers: HashMap<Vec<usize>, CachedSolver>,
    formulation: QpFormulation,
    // Scratch buffers, kept to avoid allocation per tick.
    colptr: Vec<usize>,
    rowval: Vec<usize>,
    nzval: Vec<f64>,
    q: Vec<f64>,
    b: Vec<f64>,
    stopwatch: Option<Stopwatch>,
}

impl std::fmt::Debug for MaintenanceQp {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("MaintenanceQp")
            .field("formulation", &self.formulation)
            .field("cached_solvers", &self.solvers.len())
            .finish()
    }
}

fn clarabel_settings(max_iter: u32) -> DefaultSettings<f64> {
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

/// A block's robots (indices into the caller's robots) and its pairs
/// (indices into the caller's pairs), both ascending.
struct Block {
    robots: Vec<usize>,
    pairs: Vec<usize>,
}

/// What one block's solve gave.
struct BlockSolution {
    u: Vec<[f64; 2]>,
    status: QpStatus,
    iterations: u32,
    solve_time_s: f64,
    reused: bool,
}

/// A block's solve that gave nothing usable.
struct BlockFailure {
    status: QpStatus,
    iterations: u32,
    solve_time_s: f64,
}

/// The sign of v̂ that picks a robot's region half (Eq. 8).
fn region_sign(r: &QpRobot) -> f64 {
    if r.target[0] < 0.0 {
        -1.0
    } else {
        1.0
    }
}

/// A robot's speed cap: 0 when locked.
fn speed_cap(r: &QpRobot) -> f64 {
    if r.locked {
        0.0
    } else {
        r.region.v_max
    }
}

impl MaintenanceQp {
    /// A QP with no solver built yet, in the default formulation.
    pub fn new() -> Self {
        Self::default()
    }

    /// A QP in `formulation` (`Single` is the benches' baseline).
    pub fn with_formulation(formulation: QpFormulation) -> Self {
        Self {
            formulation,
            ..Self::default()
        }
    }

    /// Switches to `formulation` and forgets the cached solvers.
    pub fn set_formulation(&mut self, formulation: QpFormulation) {
        self.formulation = formulation;
        self.reset();
    }

    /// Times every solve with `stopwatch` (the station's clock) instead of
    /// Clarabel's own timers, which count time outside the solve.
    pub fn set_stopwatch(&mut self, stopwatch: Option<Stopwatch>) {
        self.stopwatch = stopwatch;
    }

    /// Forgets the cached solvers (the next solve rebuilds them).
    pub fn reset(&mut self) {
        self.solvers.clear();
    }

    /// The robots with maintained pairs, in blocks that share no pair
    /// (`Blocks`), or all in one (`Single`).
    fn blocks(&self, n: usize, pairs: &[MaintainedPair]) -> Vec<Block> {
        let mut sets = DisjointSets::new(n);
        let mut member = vec![false; n];
        for p in pairs {
            sets.union(p.robots[0], p.robots[1]);
            member[p.robots[0]] = true;
            member[p.robots[1]] = true;
        }
        let label: Vec<usize> = match self.formulation {
            QpFormulation::Blocks => sets.labels(),
            QpFormulation::Single => vec![0; n],
        };
        let mut slot = vec![usize::MAX; n];
        let mut blocks: Vec<Block> = Vec::new();
        for r in (0..n).filter(|&r| member[r]) {
            if slot[label[r]] == usize::MAX {
                slot[label[r]] = blocks.len();
                blocks.push(Block {
                    robots: Vec::new(),
                    pairs: Vec::new(),
                });
            }
            blocks[slot[label[r]]].robots.push(r);
        }
        for (k, p) in pairs.iter().enumerate() {
            blocks[slot[label[p.robots[0]]]].pairs.push(k);
        }
        blocks
    }

    /// Solves Eq. 7–8 for these robots and pairs over the step `dt` (s).
    pub fn solve(
        &mut self,
        robots: &[QpRobot],
        pairs: &[MaintainedPair],
        dt: f64,
        settings: &QpSettings,
    ) -> QpOutcome {
        let n = robots.len();
        let m = pairs.len();
        let fallback = |status: QpStatus| QpOutcome {
            u: vec![[0.0; 2]; n],
            status,
            fallback: status != QpStatus::Trivial,
            iterations: 0,
            solve_time_s: 0.0,
            pair_error: pairs
                .iter()
                .map(|p| predicted_error(robots, p, &vec![[0.0; 2]; n], dt))
                .collect(),
            pair_satisfied: vec![false; m],
            reused: false,
        };
        if n == 0 {
            return fallback(QpStatus::Trivial);
        }
        let finite = robots.iter().all(|r| {
            r.target.iter().all(|x| x.is_finite())
                && r.pose.x.is_finite()
                && r.pose.y.is_finite()
                && r.pose.theta.is_finite()
        }) && dt.is_finite()
            && dt > 0.0
            && pairs
                .iter()
                .all(|p| p.robots[0] < n && p.robots[1] < n && p.robots[0] != p.robots[1]);
        if !finite {
            return fallback(QpStatus::InvalidInput);
        }

        // Robots that maintain no pair decouple from the rest: their optimum
        // is the exact projection of their target onto their region. A
        // block's solve overwrites its robots' projections.
        let mut u: Vec<[f64; 2]> = robots
            .iter()
            .map(|r| {
                r.region.project(
                    region_sign(r),
                    speed_cap(r),
                    r.target,
                    settings.weight_v,
                    settings.weight_omega,
                )
            })
            .collect();
        if pairs.is_empty() {
            return QpOutcome {
                u,
                status: QpStatus::Trivial,
                fallback: false,
                iterations: 0,
                solve_time_s: 0.0,
                pair_error: Vec::new(),
                pair_satisfied: Vec::new(),
                reused: false,
            };
        }

        let mut status = QpStatus::TargetsFeasible;
        let mut iterations = 0;
        let mut solve_time_s = 0.0;
        let mut reused = true;
        for c in self.solvers.values_mut() {
            c.used = false;
        }
        let mut local = vec![usize::MAX; n]; // block-local index per robot
        for block in self.blocks(n, pairs) {
            // Each robot driving its own optimum (its projection, in `u`)
            // keeps every pair within ε: with zero slacks that is the
            // block's optimum, since it minimises the objective under the
            // region rows alone and meets the pair rows too.
            if self.formulation == QpFormulation::Blocks
                && block
                    .pairs
                    .iter()
                    .all(|&k| predicted_error(robots, &pairs[k], &u, dt) <= settings.epsilon)
            {
                continue;
            }
            for (i, &r) in block.robots.iter().enumerate() {
                local[r] = i;
            }
            let sub_robots: Vec<QpRobot> = block.robots.iter().map(|&r| robots[r]).collect();
            let sub_pairs: Vec<MaintainedPair> = block
                .pairs
                .iter()
                .map(|&k| MaintainedPair {
                    robots: [local[pairs[k].robots[0]], local[pairs[k].robots[1]]],
                    offsets: pairs[k].offsets,
                })
                .collect();
            let key: Vec<usize> = block
                .robots
                .iter()
                .copied()
                .chain([usize::MAX])
                .chain(block.pairs.iter().flat_map(|&k| pairs[k].robots))
                .chain([
                    settings.weight_v.to_bits() as usize,
                    settings.weight_omega.to_bits() as usize,
                    settings.slack_quadratic.to_bits() as usize,
                    settings.max_iter as usize,
                ])
                .collect();
            match self.solve_block(key, &sub_robots, &sub_pairs, dt, settings) {
                Ok(sol) => {
                    for (&r, x) in block.robots.iter().zip(&sol.u) {
                        u[r] = *x;
                    }
                    status = match (status, sol.status) {
                        (QpStatus::AlmostSolved, _) | (_, QpStatus::AlmostSolved) => {
                            QpStatus::AlmostSolved
                        }
                        _ => QpStatus::Solved,
                    };
                    iterations += sol.iterations;
                    solve_time_s += sol.solve_time_s;
                    reused &= sol.reused;
                }
                Err(f) => {
                    // One block's failure stops every robot: the safe
                    // command does not depend on which block failed.
                    let mut out = fallback(f.status);
                    out.iterations = iterations + f.iterations;
                    out.solve_time_s = solve_time_s + f.solve_time_s;
                    return out;
                }
            }
        }
        self.solvers.retain(|_, c| c.used);
        if status == QpStatus::TargetsFeasible {
            reused = false;
        }
        let pair_error: Vec<f64> = pairs
            .iter()
            .map(|p| predicted_error(robots, p, &u, dt))
            .collect();
        // A pair is satisfied when the solution keeps it within ε (up to the
        // solver's feasibility tolerance, scaled to metres).
        let tol = 1e-6;
        let pair_satisfied = pair_error
            .iter()
            .map(|e| *e <= settings.epsilon + tol)
            .collect();
        QpOutcome {
            u,
            status,
            fallback: false,
            iterations,
            solve_time_s,
            pair_error,
            pair_satisfied,
            reused,
        }
    }

    /// One block through Clarabel, its solver reused when `key` (the
    /// block's structure) is cached.
    fn solve_block(
        &mut self,
        key: Vec<usize>,
        robots: &[QpRobot],
        pairs: &[MaintainedPair],
        dt: f64,
        settings: &QpSettings,
    ) -> Result<BlockSolution, BlockFailure> {
        let n = robots.len();
        let m = pairs.len();
        self.build(robots, pairs, dt, settings);
        let nvar = 2 * n + m;
        let nrow = REGION_ROWS * n + 5 * m;
        let mut reused = false;
        if let Some(c) = self.solvers.get_mut(&key) {
            let ok = c.solver.update_q(&self.q).is_ok()
                && c.solver.update_A(&self.nzval).is_ok()
                && c.solver.update_b(&self.b).is_ok();
            if ok {
                reused = true;
                c.used = true;
            } else {
                self.solvers.remove(&key);
            }
        }
        if !reused {
            let mut pdiag = Vec::with_capacity(nvar);
            for _ in 0..n {
                pdiag.push(2.0 * OBJECTIVE_SCALE * settings.weight_v);
                pdiag.push(2.0 * OBJECTIVE_SCALE * settings.weight_omega);
            }
            pdiag.extend(std::iter::repeat_n(2.0 * settings.slack_quadratic, m));
            let p = CscMatrix::new(nvar, nvar, (0..=nvar).collect(), (0..nvar).collect(), pdiag);
            let a = CscMatrix::new(
                nrow,
                nvar,
                self.colptr.clone(),
                self.rowval.clone(),
                self.nzval.clone(),
            );
            let cones = [NonnegativeConeT(nrow)];
            match DefaultSolver::new(
                &p,
                &self.q,
                &a,
                &self.b,
                &cones,
                clarabel_settings(settings.max_iter),
            ) {
                Ok(mut s) => {
                    // Count solve time only: Clarabel adds its set-up to it.
                    if let Some(t) = s.timers.as_mut() {
                        t.reset_timer("setup");
                    }
                    self.solvers.insert(
                        key.clone(),
                        CachedSolver {
                            solver: s,
                            used: true,
                        },
                    );
                }
                Err(_) => {
                    self.solvers.remove(&key);
                    return Err(BlockFailure {
                        status: QpStatus::SetupFailed,
                        iterations: 0,
                        solve_time_s: 0.0,
                    });
                }
            }
        }
        let solver = &mut self
            .solvers
            .get_mut(&key)
            .expect("a block's solver is cached above")
            .solver;
        let started = self.stopwatch.map(|now| now());
        solver.solve();
        let timed = self.stopwatch.zip(started).map(|(now, t0)| now() - t0);
        let sol = &solver.solution;
        let status = match sol.status {
            SolverStatus::Solved => QpStatus::Solved,
            SolverStatus::AlmostSolved => QpStatus::AlmostSolved,
            SolverStatus::PrimalInfeasible
            | SolverStatus::DualInfeasible
            | SolverStatus::AlmostPrimalInfeasible
            | SolverStatus::AlmostDualInfeasible => QpStatus::Infeasible,
            SolverStatus::MaxIterations | SolverStatus::MaxTime => QpStatus::MaxIterations,
            _ => QpStatus::NumericalError,
        };
        let iterations = sol.iterations;
        let solve_time_s = timed.unwrap_or(sol.solve_time);
        if !status.is_usable() || sol.x.iter().any(|x| !x.is_finite()) {
            return Err(BlockFailure {
                status: if status.is_usable() {
                    QpStatus::NumericalError
                } else {
                    status
                },
                iterations,
                solve_time_s,
            });
        }
        // Values within the solver's tolerance of zero are zero: a robot
        // asked to stand still gets exactly (0, 0).
        let clean = |x: f64, tol: f64| if x.abs() < tol { 0.0 } else { x };
        let u = (0..n)
            .map(|i| [clean(sol.x[2 * i], 1e-7), clean(sol.x[2 * i + 1], 1e-6)])
            .collect();
        Ok(BlockSolution {
            u,
            status,
            iterations,
            solve_time_s,
            reused,
        })
    }

    /// Fills colptr/rowval/nzval (A in CSC), q and b.
    fn build(&mut self, robots: &[QpRobot], pairs: &[MaintainedPair], dt: f64, st: &QpSettings) {
        let n = robots.len();
        let m = pairs.len();
        let pair_row0 = REGION_ROWS * n;
        let slack_row0 = pair_row0 + 4 * m;
        // Which pairs touch each robot, in pair order (rows ascend with it).
        let mut touching: Vec<Vec<(usize, usize)>> = vec![Vec::new(); n];
        for (k, p) in pairs.iter().enumerate() {
            touching[p.robots[0]].push((k, 0));
            touching[p.robots[1]].push((k, 1));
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::robot::RobotKind;
    use rand::{Rng, SeedableRng};
    use rand_pcg::Pcg64;

    fn settings() -> QpSettings {
        QpSettings {
            epsilon: 0.004,
            weight_v: 1.0,
            weight_omega: 0.01,
            slack_quadratic: 1e8,
            slack_linear: 1e5,
            max_iter: 50,
        }
    }

    /// Eq. 5 against the exact g_wc = g_wo·g_oc for a small Δt.
    #[test]
    fn linearisation_matches_exact_transform_for_small_dt() {
        let mut rng = Pcg64::seed_from_u64(5);
        for _ in 0..200 {
            let pose = Pose::new(
                rng.random_range(-1.0..1.0),
                rng.random_range(-1.0..1.0),
                rng.random_range(-3.1..3.1),
            );
            let d = [
                rng.random_range(-0.025..0.025),
                rng.random_range(-0.025..0.025),
            ];
            let u = [rng.random_range(-0.2..0.2), rng.random_range(-1.5..1.5)];
            for dt in [1e-2, 1e-3] {
                // paper's g_wo after Δt: translation along the old heading, rotation by ωΔt
                let th = pose.theta + u[1] * dt;
                let exact = [
                    pose.x + u[0] * dt * pose.theta.cos() + d[0] * th.cos() - d[1] * th.sin(),
                    pose.y + u[0] * dt * pose.theta.sin() + d[0] * th.sin() + d[1] * th.cos(),
                ];
                let (m, c0) = contact_linearisation(&pose, d);
                let lin = [
                    c0[0] + dt * (m[0][0] * u[0] + m[0][1] * u[1]),
                    c0[1] + dt * (m[1][0] * u[0] + m[1][1] * u[1]),
                ];
                let err = (exact[0] - lin[0]).hypot(exact[1] - lin[1]);
                // second order in ωΔt: |d|·(ωΔt)²/2
                let bound = 0.036 * (u[1] * dt).powi(2) / 2.0 + 1e-15;
                assert!(err <= bound * 1.01, "dt={dt} err={err} bound={bound}");
            }
        }
    }

    fn random_case(rng: &mut Pcg64, n: usize) -> (Vec<QpRobot>, Vec<MaintainedPair>) {
        let robots: Vec<QpRobot> = (0..n)
            .map(|k| {
                let kind = if k % 3 == 0 {
                    RobotKind::Pilot
                } else {
                    RobotKind::NonPilot
                };
                QpRobot {
                    pose: Pose::new(
                        -0.05 * k as f64,
                        rng.random_range(-0.001..0.001),
                        rng.random_range(-0.02..0.02),
                    ),
                    region: FeasibilityRegion::for_kind(kind),
                    target: [rng.random_range(-0.2..0.2), rng.random_range(-2.0..2.0)],
                    locked: rng.random_bool(0.1),
                }
            })
            .collect();
        let pairs = (1..n)
            .map(|k| MaintainedPair {
                robots: [k - 1, k],
                offsets: [[-0.025, 0.0], [0.025, 0.0]],
            })
            .collect();
        (robots, pairs)
    }

    /// Every constraint the QP reports as satisfied holds for its solution,
    /// and every robot's command lies in its region half.
    #[test]
    fn solution_satisfies_what_it_reports() {
        let mut rng = Pcg64::seed_from_u64(9);
        let mut qp = MaintenanceQp::new();
        let st = settings();
        let mut solved = 0;
        for case in 0..60 {
            let n = 2 + case % 7;
            let (robots, pairs) = random_case(&mut rng, n);
            let out = qp.solve(&robots, &pairs, 0.01, &st);
            assert!(out.status.is_usable(), "{:?}", out.status);
            solved += 1;
            for (r, u) in robots.iter().zip(&out.u) {
                let sign = if r.target[0] < 0.0 { -1.0 } else { 1.0 };
                let cap = if r.locked { 0.0 } else { r.region.v_max };
                assert!(
                    r.region.contains(sign, cap, u[0], u[1], 1e-5),
                    "{r:?} {u:?}"
                );
            }
            for (k, p) in pairs.iter().enumerate() {
                let e = predicted_error(&robots, p, &out.u, 0.01);
                assert!((e - out.pair_error[k]).abs() < 1e-12);
                if out.pair_satisfied[k] {
                    assert!(e <= st.epsilon + 1e-6, "pair {k}: {e}");
                }
            }
            // pairs that start within ε can always be kept (u = 0 keeps them)
            assert!(out.pair_satisfied.iter().all(|s| *s));
        }
        assert_eq!(solved, 60);
    }

    /// A pair already drifted far past ε cannot be closed within one tick:
    /// the QP still answers, with the pair flagged, not a panic.
    #[test]
    fn infeasible_pair_yields_safe_command_and_status() {
        let region = FeasibilityRegion::for_kind(RobotKind::NonPilot);
        let robots = vec![
            QpRobot {
                pose: Pose::new(0.0, 0.0, 0.0),
                region,
                target: [0.1, 0.0],
                locked: false,
            },
            QpRobot {
                pose: Pose::new(-0.09, 0.0, 0.0),
                region,
                target: [-0.1, 0.0],
                locked: false,
            },
        ];
        let pairs = vec![MaintainedPair {
            robots: [0, 1],
            offsets: [[-0.025, 0.0], [0.025, 0.0]],
        }];
        let mut qp = MaintenanceQp::new();
        let out = qp.solve(&robots, &pairs, 0.01, &settings());
        assert!(out.status.is_usable());
        assert!(!out.pair_satisfied[0]);
        // the robots are not driven further apart
        assert!(out.u[0][0] <= 1e-6 && out.u[1][0] >= -1e-6, "{:?}", out.u);
        for (r, u) in robots.iter().zip(&out.u) {
            assert!(r.region.contains(
                if r.target[0] < 0.0 { -1.0 } else { 1.0 },
                1.0,
                u[0],
                u[1],
                1e-5
            ));
        }
        // garbage in: a status, all still
        let mut bad = robots.clone();
        bad[0].target[0] = f64::NAN;
        let out = qp.solve(&bad, &pairs, 0.01, &settings());
        assert_eq!(out.status, QpStatus::InvalidInput);
        assert!(out.fallback && out.u.iter().all(|u| *u == [0.0, 0.0]));
        let out = qp.solve(
            &robots,
            &[MaintainedPair {
                robots: [0, 5],
                offsets: [[0.0; 2]; 2],
            }],
            0.01,
            &settings(),
        );
        assert_eq!(out.status, QpStatus::InvalidInput);
    }

    #[test]
    fn reuse_gives_the_same_answer_as_a_fresh_build() {
        let mut rng = Pcg64::seed_from_u64(21);
        let (robots, pairs) = random_case(&mut rng, 6);
        let (robots2, _) = random_case(&mut rng, 6);
        let single = || MaintenanceQp::with_formulation(QpFormulation::Single);
        let mut a = single();
        a.solve(&robots, &pairs, 0.01, &settings());
        let reused = a.solve(&robots2, &pairs, 0.01, &settings());
        assert!(reused.reused);
        let fresh = single().solve(&robots2, &pairs, 0.01, &settings());
        for (x, y) in reused.u.iter().zip(&fresh.u) {
            assert!(
                (x[0] - y[0]).abs() < 1e-5 && (x[1] - y[1]).abs() < 1e-4,
                "{x:?} {y:?}"
            );
        }
    }

    /// A lent stopwatch times the solve (here a fake one that advances 1 s
    /// a reading), and the commands are those of an untimed solve.
    #[test]
    fn a_lent_stopwatch_times_the_solve_and_changes_nothing_else() {
        use std::sync::atomic::{AtomicU64, Ordering};
        static READINGS: AtomicU64 = AtomicU64::new(0);
        fn fake() -> f64 {
            READINGS.fetch_add(1, Ordering::Relaxed) as f64
        }
        let mut rng = Pcg64::seed_from_u64(33);
        let (robots, pairs) = random_case(&mut rng, 4);
        let single = || MaintenanceQp::with_formulation(QpFormulation::Single);
        let mut timed = single();
        timed.set_stopwatch(Some(fake));
        let a = timed.solve(&robots, &pairs, 0.01, &settings());
        let b = single().solve(&robots, &pairs, 0.01, &settings());
        assert_eq!(a.solve_time_s, 1.0);
        assert_eq!(READINGS.load(Ordering::Relaxed), 2);
        assert_eq!(a.u, b.u);
    }

    /// Chains of robots far apart: one block each.
    fn chains(rng: &mut Pcg64, lengths: &[usize]) -> (Vec<QpRobot>, Vec<MaintainedPair>) {
        let mut robots = Vec::new();
        let mut pairs = Vec::new();
        for (c, &len) in lengths.iter().enumerate() {
            let (mut chain, chain_pairs) = random_case(rng, len);
            let base = robots.len();
            for r in &mut chain {
                r.pose.y += 0.5 * c as f64;
            }
            robots.extend(chain);
            pairs.extend(chain_pairs.into_iter().map(|p| MaintainedPair {
                robots: [p.robots[0] + base, p.robots[1] + base],
                offsets: p.offsets,
            }));
        }
        (robots, pairs)
    }

    /// Blocks solved apart give the optimum of the one problem (the
    /// baseline) within the solver's tolerance, and keep one solver per
    /// block.
    #[test]
    fn blocks_give_the_single_problems_optimum() {
        let mut rng = Pcg64::seed_from_u64(41);
        let st = settings();
        let mut blocks = MaintenanceQp::new();
        let mut single = MaintenanceQp::with_formulation(QpFormulation::Single);
        let mut seen = std::collections::BTreeMap::new();
        for case in 0..30 {
            let lengths = [2 + case % 3, 3, 1, 2 + case % 4];
            let (robots, pairs) = chains(&mut rng, &lengths);
            // over the longer step most blocks pull a pair apart
            let dt = if case % 2 == 0 { 0.01 } else { 0.05 };
            let a = blocks.solve(&robots, &pairs, dt, &st);
            let b = single.solve(&robots, &pairs, dt, &st);
            assert!(a.status.is_usable() && b.status.is_usable());
            *seen.entry(format!("{:?}", a.status)).or_insert(0) += 1;
            assert_eq!(a.pair_satisfied, b.pair_satisfied);
            // Within the solver's tolerance, which is below one PWM step
            // of the paper's calibration (0.65 mm/s, 0.0135 rad/s).
            for (x, y) in a.u.iter().zip(&b.u) {
                assert!(
                    (x[0] - y[0]).abs() < 5e-4 && (x[1] - y[1]).abs() < 1e-2,
                    "case {case}: {x:?} {y:?}"
                );
            }
            // the lone robot has no pair and no block
            assert!(blocks.solvers.len() <= 3 && single.solvers.len() == 1);
        }
        // both ways through a block: solved, and kept by the projections
        assert!(
            seen.contains_key("Solved") && seen.contains_key("TargetsFeasible"),
            "{seen:?}"
        );
        // a structure no longer seen drops its solver
        let (mut robots, pairs) = chains(&mut rng, &[2]);
        robots[0].target = [0.1, 0.0];
        robots[1].target = [-0.1, 0.0];
        robots[0].locked = false;
        robots[1].locked = false;
        let out = blocks.solve(&robots, &pairs, 0.05, &st);
        assert_eq!(out.status, QpStatus::Solved);
        assert_eq!(blocks.solvers.len(), 1);
    }

    /// Targets that already meet every row are the answer, exactly, with
    /// no solver run; a target that would pull a pair apart is solved.
    #[test]
    fn feasible_targets_are_the_optimum_without_a_solve() {
        let region = FeasibilityRegion::for_kind(RobotKind::NonPilot);
        let robot = |x: f64, target: [f64; 2]| QpRobot {
            pose: Pose::new(x, 0.0, 0.0),
            region,
            target,
            locked: false,
        };
        let pairs = [MaintainedPair {
            robots: [0, 1],
            offsets: [[-0.025, 0.0], [0.025, 0.0]],
        }];
        let mut qp = MaintenanceQp::new();
        // both drive forward together: a rigid motion
        let together = [robot(0.0, [0.05, 0.0]), robot(-0.05, [0.05, 0.0])];
        let out = qp.solve(&together, &pairs, 0.01, &settings());
        assert_eq!(out.status, QpStatus::TargetsFeasible);
        assert_eq!(out.u, vec![[0.05, 0.0], [0.05, 0.0]]);
        assert_eq!(out.iterations, 0);
        assert!(out.pair_satisfied[0] && !out.fallback);
        // the front one reverses hard: the pair would open past ε
        let apart = [robot(0.0, [0.1, 0.0]), robot(-0.05, [-0.1, 0.0])];
        let out = qp.solve(&apart, &pairs, 0.05, &settings());
        assert_eq!(out.status, QpStatus::Solved);
        assert!(out.iterations > 0 && out.pair_satisfied[0]);
        let baseline = MaintenanceQp::with_formulation(QpFormulation::Single).solve(
            &together,
            &pairs,
            0.01,
            &settings(),
        );
        assert_eq!(baseline.status, QpStatus::Solved);
        for (x, y) in baseline.u.iter().zip([[0.05, 0.0]; 2]) {
            assert!((x[0] - y[0]).abs() < 1e-5 && (x[1] - y[1]).abs() < 1e-4);
        }
    }
}
