//! Connection-pair based configuration control (paper Alg. 3).
//!
//! Per tick, with the poses of this frame and the time as a value:
//! 1. re-identify the connection points of the connected pairs C_conn
//!    (Alg. 3 lines 3–4) and drop pairs that popped apart;
//! 2. complete executing pairs whose points are within `connect_distance`
//!    and whose relative heading matches the goal (lines 13–17): their robots
//!    stop this tick and become non-busy;
//! 3. start pending pairs in sorted order whose assemblies are not busy and
//!    whose shorter ("convex first") pairs are connected (lines 5–8);
//! 4. one role per robot (`control::role`, `roles.rs`), then each role's
//!    target input: the moving side of each executing pair by Eq. 2
//!    (line 9), the members of an assembly by its leader's twist (line
//!    10), blended with the connection bias (line 11);
//! 5. the maintenance QP (line 12) inside each robot's feasibility region.
//!
//! Where the paper is silent or its literal reading fails, we chose (see
//! `docs/architecture.md`):
//! - **Who moves.** Each goal pair is oriented away from a root robot (a
//!   pilot if there is one). The parent side waits; the child side (a robot
//!   or its whole assembly) moves in. The root never moves, which also
//!   satisfies the pilot rule for a pilot root.
//! - **Busy assemblies.** A pair starts only if no robot of either assembly
//!   is busy, so an assembly follows one target at a time; an assembly that
//!   only stands as a parent (in place, nothing of it moving) is docked to
//!   at several sides at once.
//! - **Column heads.** A rigid assembly of differential-drive robots with
//!   parallel axles can only translate along its heading, so a column that
//!   joins another side by side grows in place: its head drives to its
//!   slot beside the root's assembly (turned by `staging_tilt`), and the
//!   column docks to it robot by robot.
//! - **Nose-to-tail parents wait.** Only the head of a column is
//!   pre-positioned; a parent that joins nose to tail waits to be docked,
//!   or it would close the way into the empty slots between it and the
//!   root (lines grow from the root outwards).
//! - **Clear ways.** Far-field movers are routed round robots in their
//!   straight way (`control::route`), idle robots leave docking corridors
//!   (`control::make_way`), and unplanned couplings seen in the poses are
//!   pulled apart (`control::release`).
//! - **Connection bias** pulls each connected robot towards the pose its
//!   partner's goal offset asks for (the paper's `J⁺(p_j − p_i)` measured
//!   against the goal's relative pose, which a rigid pair can follow).

use super::align::{jacobian_pinv, pure_pursuit, Approach, End, Way};
use super::assembly::{member_commands, Member};
use super::barrier::{barrier_rows, BarrierScene};
use super::coupling::{self, PairWindow};
use super::give_way::{who_waits, GiveWaySettings, Mover};
use super::make_way::{choose_way, closing_on, ways_out, Corridor, TOUCH};
use super::params::ControlParams;
use super::qp::{MaintainedPair, MaintenanceQp, QpOutcome, QpRobot, QpSettings, QpStatus};
use super::reassign;
use super::release::{as_in_goal, engaged, Release};
use super::role::Role;
use super::route::{route, segment_clear, KeptRoute, RouteSettings, MARGIN as ROUTE_MARGIN};
use crate::geometry::{dist, separation, wrap_angle, Pose, RobotBody, Side, CONNECTION_POINTS};
use crate::plan::{pairs::min_distance_pair, GoalPair, Plan};
use crate::robot::{pair_key, RobotKind, RobotSpec};
use serde::Serialize;
use thiserror::Error;

use pilots::PilotMove;
pub use pilots::{PilotStage, Placement};

mod clear_ways;
mod pilots;
mod roles;
mod slots;
mod tick;
mod ways_in;

/// Errors of the control layer (bad input to a tick).
#[derive(Debug, Error, Clone, PartialEq)]
pub enum ControlError {
    /// The frame does not carry one pose per robot.
    #[error("expected {expected} robot poses, got {got}")]
    WrongPoseCount {
        /// Robots in the plan.
        expected: usize,
        /// Poses given.
        got: usize,
    },
    /// A pose holds NaN or infinity.
    #[error("the pose of robot {0} is not finite")]
    NonFinitePose(usize),
    /// The plan and the roster disagree.
    #[error("the plan is for {plan} robots but {roster} are configured")]
    PlanMismatch {
        /// Robots in the plan.
        plan: usize,
        /// Robots configured.
        roster: usize,
    },
    /// The parameters are unusable.
    #[error("bad control parameters: {0}")]
    BadParams(String),
    /// Planning failed.
    #[error(transparent)]
    Plan(#[from] crate::plan::PlanError),
}

/// Where a goal pair is in Alg. 3.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum PairPhase {
    /// Not started.
    Pending,
    /// In C_exec: being aligned.
    Executing,
    /// In C_conn: coupled and maintained.
    Connected,
}

/// State of one goal pair, for logging and display.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PairReport {
    /// `[parent, child]` robot indices.
    pub robots: [usize; 2],
    /// Phase.
    pub phase: PairPhase,
    /// Distance between the pair's connection points, m.
    pub contact_error: f64,
    /// Relative heading error against the goal, rad.
    pub heading_error: f64,
    /// Docking phase of the moving side while executing.
    pub approach: Option<super::align::ApproachPhase>,
    /// Docking retries so far.
    pub retries: u32,
    /// While a lone pilot docks by itself (`control::pilot_path`): where
    /// it is.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub pilot: Option<PilotStage>,
    /// While executing: the pose its moving robot drives to this tick — the
    /// child's slot beside its parent, or, while the parent is being
    /// placed, the parent's staging pose (world frame, m/rad).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub target: Option<Pose>,
}

/// What one tick did (the default: a tick of no controller, e.g. of the
/// calibration sweep).
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct TickReport {
    /// Δt used for the QP, s.
    pub dt: f64,
    /// Per goal pair (in execution order).
    pub pairs: Vec<PairReport>,
    /// Busy flags per robot.
    pub busy: Vec<bool>,
    /// Pairs completed this tick.
    pub completed: Vec<usize>,
    /// Pairs started this tick.
    pub started: Vec<usize>,
    /// Connected pairs found broken this tick (executed again).
    pub broken: Vec<usize>,
    /// Unplanned couplings `[driven robot, other robot]` a release started
    /// on this tick (`control::release`).
    pub released: Vec<[usize; 2]>,
    /// `[robot, robot]` that traded goal slots this tick, the first having
    /// latched flush into the second's (`control::reassign`).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub reassigned: Vec<[usize; 2]>,
    /// QP status.
    pub qp_status: QpStatus,
    /// Whether the safe fallback replaced the QP solution.
    pub qp_fallback: bool,
    /// QP iterations.
    pub qp_iterations: u32,
    /// QP solve time reported by the solver, s.
    pub qp_solve_time_s: f64,
    /// Maintained connection-point pairs this tick.
    pub maintained: usize,
    /// Maintained pairs the QP could not keep within ε.
    pub maintained_violations: usize,
    /// Every goal pair is connected.
    pub formed: bool,
    /// Each robot's role this tick (`control::role`), after the filters
    /// that keep the ways clear; empty on ticks that only keep pairs
    /// together (missions' `drive` and `hold`).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub roles: Vec<Role>,
}

/// Output of one tick.
#[derive(Debug, Clone, PartialEq)]
pub struct TickOutput {
    /// Command (v, ω) per robot, m/s and rad/s.
    pub commands: Vec<[f64; 2]>,
    /// What happened.
    pub report: TickReport,
}

/// The Alg. 3 controller for one plan.
#[derive(Debug)]
pub struct ConfigurationController {
    params: ControlParams,
    robots: Vec<RobotSpec>,
    plan: Plan,
    phase: Vec<PairPhase>,
    busy: Vec<bool>,
    placed: Vec<bool>,
    qp: MaintenanceQp,
    /// Per goal pair: the child's docking approach.
    approach: Vec<Approach>,
    /// Per goal pair: the parent's approach to its staging pose.
    pre_approach: Vec<Approach>,
    /// Per goal pair: its recent relative poses (`control::coupling`).
    windows: Vec<PairWindow>,
    last_now: Option<f64>,
    /// Per robot leading an assembly: its release from an unplanned
    /// coupling, while it lasts.
    release: Vec<Option<Release>>,
    /// Per robot making way: the way it turned round to, kept until
    /// it is out of the corridors (`make_way::choose_way`).
    make_way_dir: Vec<Option<Way>>,
    /// Per robot that pulled out of an unplanned coupling: the robot it let
    /// go of, until they are a body apart (making way keeps off it).
    let_go: Vec<Option<usize>>,
    /// Robot pairs that sit as engaged knobs hold them, unplanned, and
    /// since when (s).
    touching: std::collections::BTreeMap<[usize; 2], f64>,
    /// Robot pairs whose releases timed out without separating them, and
    /// how many did: the next release of the pair escalates.
    release_tries: std::collections::BTreeMap<[usize; 2], u32>,
    /// `[robot, robot whose slot it sits in]` (`control::reassign`), and
    /// since when (s).
    fits: std::collections::BTreeMap<[usize; 2], f64>,
    /// Per robot: the route it is following round other robots, if any.
    routes: Vec<Option<KeptRoute>>,
    /// The floor a pilot's own path must stay on (`safety.arena`).
    arena: Option<[[f64; 2]; 2]>,
    /// Per goal pair: its lone pilot's own move, while it docks by itself.
    pilot_moves: Vec<PilotMove>,
    /// Total QP fallbacks since the start.
    pub fallbacks: u64,
    /// Total pop-outs (connected pairs found broken) since the start.
    pub pop_outs: u64,
    /// Total releases from unplanned couplings since the start.
    pub releases: u64,
}

/// Fastest a detouring robot drives, m/s.
const ROUTE_SPEED: f64 = 0.08;
/// An approach changes sides only for a corridor cheaper by more than this
/// (`approach_end`'s cost: steps along a face); with mocap noise, two
/// nearly equal sides took turns every tick, and so did the robot's route.
const SIDE_MARGIN: f64 = 2.0;
/// Cost (as `approach_end` counts steps along a face) added to an end for
/// each approach from it that ended in an unplanned coupling: the same way
/// in, tried again, ended the same way (a column head backed in along the
/// root's column, latched to the root half a body off, was released and
/// came back the same way for good).
/// It outweighs a corridor run through by one idle robot (about 150: ten a
/// step), which makes way: at 10, a head slid along the root's column and
/// latched half a body off twenty times over rather than come in past an
/// idle robot from the other side.
const FAILED_SIDE: f64 = 200.0;
/// The most an approach's side clearance grows to, after unplanned
/// couplings, as a multiple of `neighbour_clearance` (`Approach::aim_scale`):
/// knobs that reach further than the configured clearance latched half a
/// body off along the neighbour's face at 1×; beyond 2× the line leaves
/// the insert's corridor.
const MAX_AIM_SCALE: f64 = 2.0;
/// Over how many body sides before its slot a docking robot's side
/// clearance (`neighbour_clearance`) closes onto the slot's axis. The slot
/// is flush with the side neighbour's face, so a robot held off it to the
/// end stopped at its slot a clearance across, beyond its knobs' reach,
/// and retried. The latch the clearance guards against is half a body off
/// along the face, so the last half body before the slot no longer needs
/// it.
const AIM_TAPER_BODIES: f64 = 0.5;
/// Bodies before its slot over which a column head's off-face aim closes
/// onto the axis: short of the half body where its knobs meet the
/// partner's face centre to face centre, so that it is held off there and
/// still ends flush in its slot.
const HEAD_AIM_TAPER_BODIES: f64 = 0.25;
/// Clearance (m) a pre-dock pose keeps to other robots (`clear_predock`).
const PREDOCK_CLEARANCE: f64 = 0.005;

/// A head placed by itself that has come this many placing tolerances
/// (`place_distance`, `place_heading`) off its place places itself again.
const DISPLACED: f64 = 3.0;

/// Where a moving robot is going this tick (its route's carrot, and what
/// the filters after the approach read).
#[derive(Debug, Clone, Copy)]
struct Destination {
    /// Its target pose.
    pose: Pose,
    /// The point its command steers towards.
    aim: [f64; 2],
    /// Whether it is in the far field of its approach (free to be routed).
    far: bool,
}

impl Destination {
    fn of(pose: Pose, a: &Approach) -> Self {
        Destination {
            pose,
            aim: a.aim,
            far: a.far_field(),
        }
    }
}

/// Pair events of one tick, for its report.
#[derive(Debug, Default)]
struct Steps {
    completed: Vec<usize>,
    started: Vec<usize>,
    broken: Vec<usize>,
    released: Vec<[usize; 2]>,
    reassigned: Vec<[usize; 2]>,
    /// The connection bias is added to the targets (missions), not blended.
    bias_added: bool,
    /// Lone pilots driving by themselves this tick (exempt from the pilot
    /// rule's brake).
    driven_pilots: Vec<usize>,
    roles: Vec<Role>,
}

/// Per robot of `n`: a label shared by the robots of one assembly, the
/// union of the goal pairs `phase` holds connected.
fn assemblies(n: usize, pairs: &[GoalPair], phase: &[PairPhase]) -> Vec<usize> {
    let mut sets = crate::stats::DisjointSets::new(n);
    for (p, _) in pairs
        .iter()
        .zip(phase)
        .filter(|(_, ph)| **ph == PairPhase::Connected)
    {
        sets.union(p.robots[0], p.robots[1]);
    }
    sets.labels()
}

/// Per assembly label of `assemblies`: how many robots it holds.
fn assembly_sizes(comp: &[usize]) -> Vec<usize> {
    let mut size = vec![0usize; comp.len()];
    for &c in comp {
        size[c] += 1;
    }
    size
}

impl ConfigurationController {
    /// A controller for `plan`, with `robots[k]` the robot the plan calls k.
    /// Pairs already coupled in `poses` start as connected.
    pub fn new(
        plan: Plan,
        robots: Vec<RobotSpec>,
        params: ControlParams,
        poses: &[Pose],
    ) -> Result<Self, ControlError> {
        params.validate().map_err(ControlError::BadParams)?;
        if plan.robot_slot.len() != robots.len() {
            return Err(ControlError::PlanMismatch {
                plan: plan.robot_slot.len(),
                roster: robots.len(),
            });
        }
        let n = robots.len();
        let pair_count = plan.pairs.len();
        let mut c = ConfigurationController {
            phase: vec![PairPhase::Pending; pair_count],
            busy: vec![false; n],
            placed: vec![false; n],
            params,
            robots,
            plan,
            qp: MaintenanceQp::new(),
            approach: vec![Approach::new(End::Behind); pair_count],
            pre_approach: vec![Approach::new(End::Behind); pair_count],
            windows: vec![PairWindow::default(); pair_count],
            last_now: None,
            release: vec![None; n],
            make_way_dir: vec![None; n],
            let_go: vec![None; n],
            touching: Default::default(),
            release_tries: Default::default(),
            fits: Default::default(),
            routes: vec![None; n],
            arena: None,
            pilot_moves: vec![PilotMove::START; pair_count],
            fallbacks: 0,
            pop_outs: 0,
            releases: 0,
        };
        c.check_poses(poses)?;
        for k in 0..c.plan.pairs.len() {
            if c.flush(Self::pair_errors(&c.plan.pairs[k], poses)) {
                c.phase[k] = PairPhase::Connected;
            }
        }
        Ok(c)
    }

    /// Plans `goal` for these robots at these poses (Alg. 1–2, body side from
    /// `body`) and starts Alg. 3 on it.
    pub fn for_goal(
        goal: &crate::plan::Goal,
        robots: Vec<RobotSpec>,
        poses: &[Pose],
        body: &RobotBody,
        heading: crate::plan::GoalHeading,
        params: ControlParams,
    ) -> Result<Self, ControlError> {
        let kinds: Vec<RobotKind> = robots.iter().map(|r| r.kind).collect();
        let plan = crate::plan::make_plan(goal, &kinds, poses, body, heading)?;
        Self::new(plan, robots, params, poses)
    }

    /// Sets the floor (`[[x_min, y_min], [x_max, y_max]]`, m) a pilot's own
    /// path must stay on; `None`: anywhere.
    pub fn set_arena(&mut self, arena: Option<[[f64; 2]; 2]>) {
        self.arena = arena;
    }

    /// The plan being executed.
    pub fn plan(&self) -> &Plan {
        &self.plan
    }

    /// The parameters in use.
    pub fn params(&self) -> &ControlParams {
        &self.params
    }

    /// Changes the gains (a mission stage with its own); pairs keep their
    /// phases.
    pub fn set_params(&mut self, params: ControlParams) -> Result<(), ControlError> {
        params.validate().map_err(ControlError::BadParams)?;
        self.params = params;
        Ok(())
    }

    /// Times the maintenance QP's solves with `stopwatch` (see
    /// `MaintenanceQp::set_stopwatch`).
    pub fn set_stopwatch(&mut self, stopwatch: Option<super::qp::Stopwatch>) {
        self.qp.set_stopwatch(stopwatch);
    }

    /// Puts the maintenance QP to Clarabel in `formulation` (the default
    /// is `Blocks`; `Single` is the benches' baseline). Forgets the cached
    /// solvers.
    pub fn set_qp_formulation(&mut self, formulation: super::qp::QpFormulation) {
        self.qp.set_formulation(formulation);
    }

    /// Every robot's start-up PWM (M_min), as learned online
    /// (`drive::startup`); the slowest speeds the controller asks for follow
    /// it.
    pub fn set_start_up_pwm(&mut self, m_min: &[i32]) {
        for (r, &m) in self.robots.iter_mut().zip(m_min) {
            r.calibration.m_min = m;
        }
    }

    /// Phase of every goal pair.
    pub fn phases(&self) -> &[PairPhase] {
        &self.phase
    }

    /// Robot pairs that are coupled or docking (connected or executing goal
    /// pairs): a robot that must stop stops these partners too.
    pub fn links(&self) -> Vec<[usize; 2]> {
        self.plan
            .pairs
            .iter()
            .zip(&self.phase)
            .filter(|(_, ph)| **ph != PairPhase::Pending)
            .map(|(p, _)| p.robots)
            .collect()
    }

    /// Goal pairs connected, and in all.
    pub fn connected(&self) -> (usize, usize) {
        let done = self
            .phase
            .iter()
            .filter(|p| **p == PairPhase::Connected)
            .count();
        (done, self.phase.len())
    }

    /// Pilots other than the root, not yet coupled to the root's assembly,
    /// that cannot dock by themselves (only a pilot that ends the goal's
    /// tree nose to tail drives to its slot: `pilots`). The pilot rule keeps
    /// the others still until they are coupled with a non-pilot, and an
    /// assembly built round one can only translate, so the goal forms only
    /// if they already stand where the goal puts them
    /// (`docs/architecture.md`, "Two pilots").
    pub fn stranded_pilots(&self) -> Vec<usize> {
        let comp = assemblies(self.robots.len(), &self.plan.pairs, &self.phase);
        let root = comp[self.plan.root];
        let docks_itself = |r: usize| {
            let pairs = &self.plan.pairs;
            pairs
                .iter()
                .any(|p| p.robots[1] == r && self.pilot_docks(p, true))
                && pairs.iter().all(|p| p.robots[0] != r)
        };
        (0..comp.len())
            .filter(|&r| {
                self.robots[r].kind == RobotKind::Pilot && comp[r] != root && !docks_itself(r)
            })
            .collect()
    }

    /// Whether every goal pair is connected.
    pub fn formed(&self) -> bool {
        self.phase.iter().all(|p| *p == PairPhase::Connected)
    }

    fn check_poses(&self, poses: &[Pose]) -> Result<(), ControlError> {
        if poses.len() != self.robots.len() {
            return Err(ControlError::WrongPoseCount {
                expected: self.robots.len(),
                got: poses.len(),
            });
        }
        if let Some(k) = poses
            .iter()
            .position(|p| !(p.x.is_finite() && p.y.is_finite() && p.theta.is_finite()))
        {
            return Err(ControlError::NonFinitePose(k));
        }
        Ok(())
    }

    fn body(&self) -> &RobotBody {
        &self.plan.body
    }

    /// Contact distance and relative-heading error of goal pair `k`.
    fn pair_errors(p: &GoalPair, poses: &[Pose]) -> (f64, f64) {
        let [a, b] = p.robots;
        let ca = poses[a].transform_point(p.point_offsets[0]);
        let cb = poses[b].transform_point(p.point_offsets[1]);
        let heading = wrap_angle(poses[b].theta - poses[a].theta - p.relative.theta);
        (dist(ca, cb), heading)
    }

    /// Contact distance and relative-heading error of goal pair `k`
    /// averaged over `connect_window` (`control::coupling`), once the window
    /// holds enough frames.
    fn mean_errors(&self, k: usize, p: &GoalPair) -> Option<(f64, f64)> {
        let rel = self.windows[k].mean()?;
        Some(coupling::errors(&rel, p.point_offsets, p.relative.theta))
    }

    /// Whether goal pair `k` sits flush in its goal relation, averaged over
    /// `connect_window`: as latched knobs hold it.
    fn pair_coupled(&self, k: usize, p: &GoalPair) -> bool {
        self.mean_errors(k, p).is_some_and(|e| self.flush(e))
    }

    /// Whether a pair with contact distance and heading error `(d, h)` sits
    /// flush: within `connect_distance` and `connect_heading`.
    fn flush(&self, (d, h): (f64, f64)) -> bool {
        d < self.params.coupling.connect_distance && h.abs() < self.params.coupling.connect_heading
    }

    /// The slowest `robot` really drives, m/s: 10 % above its start-up PWM.
    fn min_speed(&self, robot: usize) -> f64 {
        let c = &self.robots[robot].calibration;
        1.1 * c.k_v * c.m_min as f64
    }

    /// The fastest `robot`'s feasibility region lets it drive, m/s.
    fn top_speed(&self, robot: usize) -> f64 {
        let region = &self.robots[robot].region;
        region.v_max.min(region.b_v)
    }

    /// Connection points to maintain for connected goal pair `k`: the pair at
    /// minimum distance now (Alg. 1 line 5, re-identified every tick) and,
    /// where the coupling has one, a second coincident pair as far from the
    /// first as possible, so the QP also holds the relative heading.
    fn maintained_points(&self, p: &GoalPair, poses: &[Pose]) -> Vec<MaintainedPair> {
        let body = self.body();
        let [a, b] = p.robots;
        let (best, d0) = min_distance_pair(body, &poses[a], &poses[b]);
        let pts = body.connection_points();
        let mut out = vec![MaintainedPair {
            robots: [a, b],
            offsets: [pts[best[0]], pts[best[1]]],
        }];
        let wa = poses[a].transform_points(pts);
        let wb = poses[b].transform_points(pts);
        let mut second: Option<(f64, [usize; 2])> = None;
        for ka in 0..CONNECTION_POINTS {
            for kb in 0..CONNECTION_POINTS {
                if dist(wa[ka], wb[kb]) <= d0 + self.params.qp.epsilon {
                    let sep = dist(pts[ka], pts[best[0]]);
                    if sep > 1e-9 && second.is_none_or(|(s, _)| sep > s + 1e-12) {
                        second = Some((sep, [ka, kb]));
                    }
                }
            }
        }
        if let Some((_, [ka, kb])) = second {
            out.push(MaintainedPair {
                robots: [a, b],
                offsets: [pts[ka], pts[kb]],
            });
        }
        out
    }
}
