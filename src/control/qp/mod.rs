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
//! - per barrier row (`control::barrier`), `−∇h·u ≤ max(γ·h, c)` between
//!   two robots of different assemblies (1 row, met by u = 0).
//!
//! The slack makes the problem feasible by construction (u = 0, large s);
//! a pair whose slack is not zero is reported as violated. A solver failure
//! gives the safe command (every robot still) and a status, never a panic.
//!
//! The problem separates: robots with no maintained pair or barrier row
//! are projected onto their region exactly, and robots joined by
//! maintained pairs or barrier rows form blocks that share no variable or
//! row, each solved on its own
//! ([`QpFormulation::Blocks`]). A block is not solved when its robots'
//! targets, each projected onto its own region, already keep every pair
//! within ε and meet every barrier row: they minimise the objective under
//! the region rows alone and meet the other rows with zero slack, so they
//! are the optimum
//! (`TargetsFeasible`). The CSC matrices are
//! built column by column, and each block's solver is reused through
//! `update_q/update_A/update_b` while its structure is unchanged.

mod problem;

use problem::{clarabel_settings, region_sign, speed_cap};
pub use problem::{contact_linearisation, predicted_error};

use super::barrier::BarrierRow;
use crate::geometry::{Pose, Vec2};
use crate::robot::{FeasibilityRegion, REGION_ROWS};
use crate::stats::DisjointSets;
use clarabel::algebra::CscMatrix;
use clarabel::solver::{DefaultSolver, IPSolver, NonnegativeConeT, SolverStatus};
use serde::Serialize;
use std::collections::HashMap;

/// The velocity part of the objective is measured in (cm/s)², not (m/s)²:
/// errors of a few mm/s then weigh about 1 against the solver's absolute
/// tolerances, instead of disappearing below them.
pub const OBJECTIVE_SCALE: f64 = 1e4;

/// How far (m/s of closing speed) a command may exceed a barrier row and
/// still count as meeting it: the solver's feasibility tolerance.
const BARRIER_TOL: f64 = 1e-6;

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

/// The safe outcome (every robot still) with `status`: counted as a
/// fallback unless nothing was to be solved.
fn fallback(robots: &[QpRobot], pairs: &[MaintainedPair], dt: f64, status: QpStatus) -> QpOutcome {
    let still = vec![[0.0; 2]; robots.len()];
    QpOutcome {
        status,
        fallback: status != QpStatus::Trivial,
        iterations: 0,
        solve_time_s: 0.0,
        pair_error: pairs
            .iter()
            .map(|p| predicted_error(robots, p, &still, dt))
            .collect(),
        pair_satisfied: vec![false; pairs.len()],
        reused: false,
        u: still,
    }
}

/// Whether every pose, target, row and index is usable and Δt positive.
fn inputs_valid(
    robots: &[QpRobot],
    pairs: &[MaintainedPair],
    barriers: &[BarrierRow],
    dt: f64,
) -> bool {
    let n = robots.len();
    robots.iter().all(|r| {
        r.target.iter().all(|x| x.is_finite())
            && r.pose.x.is_finite()
            && r.pose.y.is_finite()
            && r.pose.theta.is_finite()
    }) && dt.is_finite()
        && dt > 0.0
        && pairs
            .iter()
            .map(|p| p.robots)
            .chain(barriers.iter().map(|b| b.robots))
            .all(|[i, j]| i < n && j < n && i != j)
        && barriers
            .iter()
            .all(|b| b.bound.is_finite() && b.coef.iter().flatten().all(|c| c.is_finite()))
}

/// Each robot's target projected onto its region: the optimum of a robot
/// in no maintained pair and no barrier row.
fn projections(robots: &[QpRobot], settings: &QpSettings) -> Vec<[f64; 2]> {
    robots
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
        .collect()
}

/// A block's robots (indices into the caller's robots), its pairs and its
/// barrier rows (indices into the caller's), all ascending.
struct Block {
    robots: Vec<usize>,
    pairs: Vec<usize>,
    barriers: Vec<usize>,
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

    /// The robots with maintained pairs or barrier rows, in blocks that
    /// share no row (`Blocks`), or all in one (`Single`).
    fn blocks(&self, n: usize, pairs: &[MaintainedPair], barriers: &[BarrierRow]) -> Vec<Block> {
        let mut sets = DisjointSets::new(n);
        let mut member = vec![false; n];
        for robots in pairs
            .iter()
            .map(|p| p.robots)
            .chain(barriers.iter().map(|b| b.robots))
        {
            sets.union(robots[0], robots[1]);
            member[robots[0]] = true;
            member[robots[1]] = true;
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
                    barriers: Vec::new(),
                });
            }
            blocks[slot[label[r]]].robots.push(r);
        }
        for (k, p) in pairs.iter().enumerate() {
            blocks[slot[label[p.robots[0]]]].pairs.push(k);
        }
        for (k, b) in barriers.iter().enumerate() {
            blocks[slot[label[b.robots[0]]]].barriers.push(k);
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
        self.solve_with_barriers(robots, pairs, &[], dt, settings)
    }

    /// Solves Eq. 7–8 with the barrier rows `barriers` as well. Rows are
    /// added lazily: first those the robots' projected targets break, then,
    /// solve by solve, those the last solution breaks. A solution of the
    /// rows so far that meets every other row is the optimum of them all,
    /// and most rows of a crowd never bind.
    pub fn solve_with_barriers(
        &mut self,
        robots: &[QpRobot],
        pairs: &[MaintainedPair],
        barriers: &[BarrierRow],
        dt: f64,
        settings: &QpSettings,
    ) -> QpOutcome {
        if robots.is_empty() {
            return fallback(robots, pairs, dt, QpStatus::Trivial);
        }
        if !inputs_valid(robots, pairs, barriers, dt) {
            return fallback(robots, pairs, dt, QpStatus::InvalidInput);
        }
        let projected = projections(robots, settings);
        let mut active: Vec<bool> = barriers
            .iter()
            .map(|b| b.excess(&projected) > BARRIER_TOL)
            .collect();
        let (mut iterations, mut solve_time_s) = (0, 0.0);
        loop {
            let rows: Vec<BarrierRow> = barriers
                .iter()
                .zip(&active)
                .filter(|(_, a)| **a)
                .map(|(b, _)| *b)
                .collect();
            let mut out = self.solve_rows(robots, pairs, &rows, &projected, dt, settings);
            out.iterations += iterations;
            out.solve_time_s += solve_time_s;
            let mut added = false;
            for (b, a) in barriers.iter().zip(active.iter_mut()) {
                if !*a && b.excess(&out.u) > BARRIER_TOL {
                    *a = true;
                    added = true;
                }
            }
            if out.fallback || !added {
                return out;
            }
            iterations = out.iterations;
            solve_time_s = out.solve_time_s;
        }
    }

    /// Solves Eq. 7–8 with every row of `barriers`, on inputs
    /// [`inputs_valid`] passed, from each robot's `projected` target.
    fn solve_rows(
        &mut self,
        robots: &[QpRobot],
        pairs: &[MaintainedPair],
        barriers: &[BarrierRow],
        projected: &[[f64; 2]],
        dt: f64,
        settings: &QpSettings,
    ) -> QpOutcome {
        let n = robots.len();
        // Robots that maintain no pair decouple from the rest: their optimum
        // is the exact projection of their target onto their region. A
        // block's solve overwrites its robots' projections.
        let mut u = projected.to_vec();
        if pairs.is_empty() && barriers.iter().all(|b| b.excess(&u) <= BARRIER_TOL) {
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
        for block in self.blocks(n, pairs, barriers) {
            // Each robot driving its own optimum (its projection, in `u`)
            // keeps every pair within ε and meets every barrier row: with
            // zero slacks that is the block's optimum, since it minimises
            // the objective under the region rows alone and meets the
            // other rows too.
            if self.formulation == QpFormulation::Blocks
                && block
                    .pairs
                    .iter()
                    .all(|&k| predicted_error(robots, &pairs[k], &u, dt) <= settings.epsilon)
                && block
                    .barriers
                    .iter()
                    .all(|&k| barriers[k].excess(&u) <= BARRIER_TOL)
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
            let sub_barriers: Vec<BarrierRow> = block
                .barriers
                .iter()
                .map(|&k| BarrierRow {
                    robots: barriers[k].robots.map(|r| local[r]),
                    ..barriers[k]
                })
                .collect();
            let key: Vec<usize> = block
                .robots
                .iter()
                .copied()
                .chain([usize::MAX])
                .chain(block.pairs.iter().flat_map(|&k| pairs[k].robots))
                .chain([usize::MAX])
                .chain(block.barriers.iter().flat_map(|&k| barriers[k].robots))
                .chain([
                    settings.weight_v.to_bits() as usize,
                    settings.weight_omega.to_bits() as usize,
                    settings.slack_quadratic.to_bits() as usize,
                    settings.max_iter as usize,
                ])
                .collect();
            match self.solve_block(key, &sub_robots, &sub_pairs, &sub_barriers, dt, settings) {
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
                    let mut out = fallback(robots, pairs, dt, f.status);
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
        barriers: &[BarrierRow],
        dt: f64,
        settings: &QpSettings,
    ) -> Result<BlockSolution, BlockFailure> {
        let n = robots.len();
        let m = pairs.len();
        self.build(robots, pairs, barriers, dt, settings);
        let nvar = 2 * n + m;
        let nrow = REGION_ROWS * n + 5 * m + barriers.len();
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
}

#[cfg(test)]
mod tests;
