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
//! 4. target inputs: the moving side of each executing pair by Eq. 2
//!    (line 9), non-busy connected robots mimic their busy partner
//!    (line 10), blended with the connection bias (line 11);
//! 5. the maintenance QP (line 12) inside each robot's feasibility region.
//!
//! Where the paper is silent or its literal reading fails, we chose (see
//! `docs/architecture.md`):
//! - **Who moves.** Each goal pair is oriented away from a root robot (a
//!   pilot if there is one). The parent side waits; the child side (a robot
//!   or its whole assembly) moves in. The root never moves, which also
//!   satisfies the pilot rule for a pilot root.
//! - **Busy assemblies.** A pair starts only if no robot of either assembly
//!   is busy, so an assembly follows one target at a time.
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

use super::align::{jacobian_pinv, pure_pursuit, Approach};
use super::assembly::{member_commands, Member};
use super::avoid::closing_on;
use super::coupling::{self, PairWindow};
use super::give_way::{who_waits, GiveWaySettings, Mover};
use super::make_way::{choose_way, ways_out, Corridor, TOUCH};
use super::params::ControlParams;
use super::qp::{MaintainedPair, MaintenanceQp, QpOutcome, QpRobot, QpSettings, QpStatus};
use super::reassign;
use super::release::{as_in_goal, engaged, Release};
use super::route::{carrot_on, point_along, route, segment_clear, RouteSettings};
use crate::geometry::{dist, separation, wrap_angle, Pose, RobotBody, CONNECTION_POINTS};
use crate::plan::{pairs::min_distance_pair, GoalPair, Plan};
use crate::robot::{RobotKind, RobotSpec};
use serde::Serialize;
use thiserror::Error;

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
    /// Per robot making way: the way (±1) it turned round to, kept until
    /// it is out of the corridors (`make_way::choose_way`).
    make_way_dir: Vec<Option<f64>>,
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
    /// Total QP fallbacks since the start.
    pub fallbacks: u64,
    /// Total pop-outs (connected pairs found broken) since the start.
    pub pop_outs: u64,
    /// Total releases from unplanned couplings since the start.
    pub releases: u64,
}

/// Grid cell of the router, m.
const ROUTE_CELL: f64 = 0.01;
/// How far along its route a detouring robot aims, m.
const ROUTE_LOOKAHEAD: f64 = 0.05;
/// Least clearance a route keeps beyond the bodies' corners, m.
const ROUTE_MARGIN: f64 = 0.005;
/// Fastest a detouring robot drives, m/s.
const ROUTE_SPEED: f64 = 0.08;
/// An approach changes sides only for a corridor cheaper by more than this
/// (`approach_side`'s cost: steps along a face); with mocap noise, two
/// nearly equal sides took turns every tick, and so did the robot's route.
const SIDE_MARGIN: f64 = 2.0;
/// Cost (as `approach_side` counts steps along a face) added to a side for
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
/// Clearance (m) a pre-dock pose keeps to other robots (`clear_predock`).
const PREDOCK_CLEARANCE: f64 = 0.005;
/// A robot follows the route it was given for this long (s) before the
/// router is asked again ...
const ROUTE_HOLD: f64 = 1.0;
/// ... unless its aim moves by more than this (m) or it strays this far
/// from the route.
const ROUTE_STRAY: f64 = 0.01;

/// A head placed by itself that has come this many placing tolerances
/// (`place_distance`, `place_heading`) off its place places itself again.
const DISPLACED: f64 = 3.0;

/// A route round other robots a robot keeps to for a while. Planned afresh
/// every tick, two ways round an obstacle of nearly equal cost took turns
/// with every millimetre of mocap noise, and the robot drove forward and
/// back on the spot for good.
#[derive(Debug, Clone, PartialEq)]
struct KeptRoute {
    path: Vec<[f64; 2]>,
    aim: [f64; 2],
    since: f64,
    /// The way the robot drives along it: +1 forward, −1 backing up.
    way: f64,
}

/// Where a moving robot is going this tick (its route's carrot, and what
/// the filters after the approach read).
#[derive(Debug, Clone, Copy)]
struct Heading {
    /// Its target pose.
    pose: Pose,
    /// The point its command steers towards.
    aim: [f64; 2],
    /// Whether it is in the far field of its approach (free to be routed).
    far: bool,
}

impl Heading {
    fn of(pose: Pose, a: &Approach) -> Self {
        Heading {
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
            approach: vec![Approach::new(-1.0); pair_count],
            pre_approach: vec![Approach::new(-1.0); pair_count],
            windows: vec![PairWindow::default(); pair_count],
            last_now: None,
            release: vec![None; n],
            make_way_dir: vec![None; n],
            touching: Default::default(),
            release_tries: Default::default(),
            fits: Default::default(),
            routes: vec![None; n],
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

    /// Pilots other than the root that are not yet coupled to the root's
    /// assembly. The pilot rule keeps each still until it is coupled with a
    /// non-pilot, and an assembly built round it can only translate, so the
    /// goal forms only if they already stand where the goal puts them
    /// (`docs/architecture.md`, "Known limit: two pilots").
    pub fn stranded_pilots(&self) -> Vec<usize> {
        let comp = assemblies(self.robots.len(), &self.plan.pairs, &self.phase);
        let root = comp[self.plan.root];
        (0..comp.len())
            .filter(|&r| self.robots[r].kind == RobotKind::Pilot && comp[r] != root)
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
        d < self.params.connect_distance && h.abs() < self.params.connect_heading
    }

    /// Staged target pose of `robot`: its slot relative to the root's current
    /// pose, moved back along the goal x axis by its staging level.
    ///
    /// The column is also turned by `staging_tilt` about its head robot's
    /// slot, so that travelling into place it closes the last millimetres
    /// sideways and presses its knobs in (the paper's θ_bias for
    /// side-by-side pairs), instead of sliding along the other column's
    /// face. `side` is the side its approach comes from (−1 behind: it
    /// drives forward, so it turns towards the column it will join; +1 in
    /// front: it backs in, so it turns away, and its tail leads the press).
    fn staged_target(&self, robot: usize, poses: &[Pose], side: f64) -> Pose {
        self.staged_target_tilted(robot, poses, -side.signum() * self.params.staging_tilt)
    }

    /// `staged_target` with the column turned by `staging_tilt` rad.
    fn staged_target_tilted(&self, robot: usize, poses: &[Pose], staging_tilt: f64) -> Pose {
        let plan = &self.plan;
        let root = plan.root;
        let g_root = plan.slot_poses[plan.robot_slot[root]];
        let g = plan.slot_poses[plan.robot_slot[robot]];
        let depth = plan.stage_depth[robot] as f64;
        let staged = if depth == 0.0 {
            g
        } else {
            let head = plan.slot_poses[plan.robot_slot[plan.stage_anchor[robot]]];
            let tilt = plan.stage_side[robot] * staging_tilt;
            // the head turned about its slot's centre
            let head_staged = head.compose(&Pose::new(0.0, 0.0, tilt));
            head_staged.compose(&head.relative(&g))
        };
        poses[root].compose(&g_root.relative(&staged))
    }

    /// The side (−1 behind, +1 in front, along the target's axis) from which
    /// `robot` comes into `target` (to couple with `partner`, whose body a
    /// corridor may not pass through): the one whose corridor (the pre-dock
    /// distance straight into the target) runs along or through other
    /// robots' bodies least by more than `SIDE_MARGIN`, else `default` (the
    /// side taken so far, once there is one). Sliding along a face passes
    /// connection points that match at the wrong offset, and a body in the
    /// corridor blocks it. Each approach from a side that ended in an
    /// unplanned coupling (`failed`: behind, in front) adds `FAILED_SIDE`.
    fn approach_side(
        &self,
        target: &Pose,
        robot: usize,
        partner: Option<usize>,
        poses: &[Pose],
        default: f64,
        failed: [u32; 2],
    ) -> f64 {
        let side = self.plan.body.side;
        let steps = 20;
        // Bodies whose centres are further than this from a point are more
        // than 2 mm from a body there (circumscribed circles): skipping them
        // changes no cost and keeps this O(neighbours), not O(N).
        let near = side * std::f64::consts::SQRT_2 + 0.002;
        let reach = self.params.predock_distance + near;
        let candidates: Vec<(usize, &Pose)> = poses
            .iter()
            .enumerate()
            .filter(|(j, q)| *j != robot && q.distance(target) <= reach)
            .collect();
        let cost = |s: f64| -> f64 {
            let mut c = 0.0;
            for k in 1..=steps {
                let t = self.params.predock_distance * k as f64 / steps as f64;
                let p = target.compose(&Pose::new(s * t, 0.0, 0.0));
                for &(j, q) in &candidates {
                    if p.distance(q) > near {
                        continue;
                    }
                    let d = separation(side, &p, q);
                    if d < -0.002 && Some(j) == partner {
                        c += 1000.0; // through the partner: no way in
                    } else if d < -0.002 {
                        c += 10.0; // through a body (it may make way)
                    } else if d < 0.002 {
                        c += 1.0; // along a face
                    }
                }
            }
            c
        };
        let (back, front) = (
            cost(-1.0) + FAILED_SIDE * failed[0] as f64,
            cost(1.0) + FAILED_SIDE * failed[1] as f64,
        );
        if back + SIDE_MARGIN < front {
            -1.0
        } else if front + SIDE_MARGIN < back {
            1.0
        } else {
            default
        }
    }

    /// The way into `target` for an approach still in its far field: the
    /// side it comes from (`approach_side`, keeping `kept` unless the other
    /// is clearly better) and how far out its pre-dock pose lies
    /// (`clear_predock`).
    fn way_in(
        &self,
        target: &Pose,
        robot: usize,
        partner: Option<usize>,
        poses: &[Pose],
        a: &Approach,
    ) -> (f64, f64) {
        let side = self.approach_side(target, robot, partner, poses, a.side, a.failed);
        (side, self.clear_predock(target, side, robot, poses))
    }

    /// How far out on `side` of `target` (m) the pre-dock pose must lie
    /// for `robot`'s body there to stand `PREDOCK_CLEARANCE` clear of every
    /// other robot: `predock_distance`, or further out when the target's
    /// axis runs beside robots (an inner slot of a mesh column), so that
    /// the robot is on the axis, with its heading, before it passes them;
    /// at most twice `predock_distance`.
    fn clear_predock(&self, target: &Pose, side: f64, robot: usize, poses: &[Pose]) -> f64 {
        let base = self.params.predock_distance;
        let l = self.plan.body.side;
        let near = 2.0 * l + 2.0 * base;
        let others: Vec<&Pose> = poses
            .iter()
            .enumerate()
            .filter(|&(j, q)| j != robot && q.distance(target) < near)
            .map(|(_, q)| q)
            .collect();
        let steps = 20;
        (0..=steps)
            .map(|k| base * (1.0 + k as f64 / steps as f64))
            .find(|&t| {
                let p = target.compose(&Pose::new(side * t, 0.0, 0.0));
                others
                    .iter()
                    .all(|q| separation(l, &p, q) >= PREDOCK_CLEARANCE)
            })
            .unwrap_or(base)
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
        let wa = pts.map(|q| poses[a].transform_point(q));
        let wb = pts.map(|q| poses[b].transform_point(q));
        let mut second: Option<(f64, [usize; 2])> = None;
        for ka in 0..CONNECTION_POINTS {
            for kb in 0..CONNECTION_POINTS {
                if dist(wa[ka], wb[kb]) <= d0 + self.params.epsilon {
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

    /// One control tick at time `now_s` (s, any epoch) with one pose per robot.
    pub fn tick(&mut self, now_s: f64, poses: &[Pose]) -> Result<TickOutput, ControlError> {
        let (dt, mut pairs, broken) = self.begin(now_s, poses)?;
        let n = self.robots.len();
        let prm = self.params;

        // Assemblies under the connected pairs; placement spreads through them.
        let mut comp = assemblies(n, &pairs, &self.phase);
        self.placed[self.plan.root] = true;
        self.spread_placement(&comp);
        let reassigned = self.reassign_early_latches(now_s, &mut pairs, poses, &comp);
        self.orient_towards_placed(&mut pairs);

        // Alg. 3 lines 3–4 for every goal pair: a pending pair whose robots
        // sit flush as in the goal, one of them in place, latched early and
        // is connected whatever its turn (releasing it would only undo a
        // coupling the goal wants).
        let mut completed = Vec::new();
        for k in 0..pairs.len() {
            let [a, b] = pairs[k].robots;
            if self.phase[k] == PairPhase::Pending
                && (self.placed[a] || self.placed[b])
                && self.pair_coupled(k, &pairs[k])
            {
                self.phase[k] = PairPhase::Connected;
                completed.push(k);
            }
        }
        if !completed.is_empty() {
            comp = assemblies(n, &pairs, &self.phase);
            self.spread_placement(&comp);
        }

        // 2. Completions (and pre-positioned parents reaching their pose).
        let mut stopped = vec![false; n];
        let members = assembly_sizes(&comp);
        for k in 0..pairs.len() {
            if self.phase[k] != PairPhase::Executing {
                continue;
            }
            let [parent, child] = pairs[k].robots;
            let placed_by_itself = self.placed[parent]
                && members[comp[parent]] == 1
                && self.side_on_partner(&pairs, parent).is_some();
            if placed_by_itself || !self.placed[parent] {
                // Lateral and heading errors stay with the column for good.
                // A staged column takes up an error along its axis when it
                // drives in; a head placed at its slot never does, and 2.3
                // mm short of a staggered partner it touched less than half
                // a face, so its knobs never engaged while the controller
                // counted the pair.
                // The tilt is only the way in: a head whose knobs latched on
                // the way, turning it straight, is placed as well.
                let axial = 2.0 * prm.place_distance;
                let placed_within = |target: Pose, f: f64| {
                    let e = target.relative(&poses[parent]);
                    e.y.abs() < f * prm.place_distance
                        && e.x.abs() < f * axial
                        && wrap_angle(e.theta).abs() < f * prm.place_heading
                };
                let tilted = self.staged_target(parent, poses, self.pre_approach[k].side);
                let straight = self.staged_target_tilted(parent, poses, 0.0);
                if placed_by_itself
                    && !placed_within(tilted, DISPLACED)
                    && !placed_within(straight, DISPLACED)
                {
                    // A head not latched to anything is as light as the
                    // robot docking to it, which pushed it off its place
                    // by centimetres, and the column it then headed could
                    // not join; it places itself again, and its child
                    // waits.
                    self.placed[parent] = false;
                    self.pre_approach[k] = Approach::new(self.pre_approach[k].side);
                }
                if !self.placed[parent]
                    && (placed_within(tilted, 1.0) || placed_within(straight, 1.0))
                {
                    self.placed[parent] = true;
                    stopped[parent] = true;
                }
            }
            if self.placed[parent] && self.pair_coupled(k, &pairs[k]) {
                self.phase[k] = PairPhase::Connected;
                self.busy[parent] = false;
                self.busy[child] = false;
                stopped[parent] = true;
                stopped[child] = true;
                completed.push(k);
            }
        }
        if !completed.is_empty() {
            comp = assemblies(n, &pairs, &self.phase);
            self.spread_placement(&comp);
        }

        // 3. Start pending pairs (convex first, one target per assembly).
        let mut started = Vec::new();
        let mut comp_busy = vec![false; n];
        for r in 0..n {
            if self.busy[r] {
                comp_busy[comp[r]] = true;
            }
        }
        for k in 0..pairs.len() {
            if self.phase[k] != PairPhase::Pending {
                continue;
            }
            if !pairs[k]
                .depends_on
                .iter()
                .all(|&q| self.phase[q] == PairPhase::Connected)
            {
                continue;
            }
            let [parent, child] = pairs[k].robots;
            if comp_busy[comp[parent]] || comp_busy[comp[child]] {
                continue;
            }
            if !self.placed[parent] {
                match self.side_on_partner(&pairs, parent) {
                    // Pre-positioned on its slot, a parent that later joins
                    // nose to tail would close the way into the slots
                    // between it and the structure: it waits to be docked
                    // itself.
                    None => continue,
                    // A column head places itself only beside a partner in
                    // place: placed before it, its knobs find nothing to
                    // latch to, and once its column has grown behind it the
                    // column cannot steer in sideways.
                    Some(partner) if !self.placed[partner] => continue,
                    Some(_) => {}
                }
            }
            self.phase[k] = PairPhase::Executing;
            // Come in from the side of the target away from the parent
            // unless the other side's corridor is clearer.
            let parent_seen_from_target = pairs[k].relative.inverse();
            let goal = poses[parent].compose(&pairs[k].relative);
            let default = -parent_seen_from_target.x.signum();
            let side = self.approach_side(&goal, child, Some(parent), poses, default, [0, 0]);
            self.approach[k] = Approach::new(side);
            let staged = self.staged_target_tilted(parent, poses, 0.0);
            let side = self.approach_side(&staged, parent, None, poses, -1.0, [0, 0]);
            self.pre_approach[k] = Approach::new(side);
            self.busy[parent] = true;
            self.busy[child] = true;
            comp_busy[comp[parent]] = true;
            comp_busy[comp[child]] = true;
            started.push(k);
        }

        // 4. Target inputs û.
        let comp_size = assembly_sizes(&comp);
        let mut target = vec![[0.0f64; 2]; n];
        let mut leader = vec![usize::MAX; n]; // busy robot that sets each assembly's motion
        let mut heading_for: Vec<Option<Heading>> = vec![None; n];
        for (k, p) in pairs.iter().enumerate() {
            if self.phase[k] != PairPhase::Executing {
                continue;
            }
            let [parent, child] = p.robots;
            if self.placed[parent] {
                let goal = poses[parent].compose(&p.relative);
                let can_steer = comp_size[comp[child]] == 1;
                let min_speed = self.min_speed(child);
                if self.approach[k].far_field() {
                    let a = self.approach[k];
                    let (side, predock) = self.way_in(&goal, child, Some(parent), poses, &a);
                    self.approach[k].set_side(side);
                    self.approach[k].set_predock(predock);
                }
                let side = if can_steer {
                    self.neighbour_side(&goal, child, &comp, poses)
                } else {
                    0.0
                };
                self.approach[k].set_neighbour_side(side);
                // nose to tail: keep clear of the side neighbour's face
                let nose_to_tail = p.relative.x.abs() > p.relative.y.abs();
                let aim = if nose_to_tail {
                    -side * prm.neighbour_clearance
                } else {
                    0.0
                };
                self.approach[k].set_lateral_aim(aim);
                target[child] =
                    self.approach[k].command(&poses[child], &goal, can_steer, min_speed, &prm);
                heading_for[child] = Some(Heading::of(goal, &self.approach[k]));
            } else {
                // The parent first drives to its staging pose; the child waits.
                let min_speed = self.min_speed(parent);
                if self.pre_approach[k].far_field() {
                    let straight = self.staged_target_tilted(parent, poses, 0.0);
                    let a = self.pre_approach[k];
                    let (side, predock) = self.way_in(&straight, parent, None, poses, &a);
                    self.pre_approach[k].set_side(side);
                    self.pre_approach[k].set_predock(predock);
                }
                let tp = self.staged_target(parent, poses, self.pre_approach[k].side);
                // No side press here: a placement must end in its pose.
                self.pre_approach[k].set_neighbour_side(0.0);
                target[parent] =
                    self.pre_approach[k].command(&poses[parent], &tp, true, min_speed, &prm);
                heading_for[parent] = Some(Heading::of(tp, &self.pre_approach[k]));
            }
            leader[comp[parent]] = parent;
            leader[comp[child]] = child;
        }
        // Steering commands keep their path but slow to what the region allows.
        for r in 0..n {
            if self.busy[r] {
                let region = &self.robots[r].region;
                target[r] = region.fit_curvature(target[r], region.v_max);
            }
        }
        self.detour_far_field(
            now_s,
            &mut target,
            &mut heading_for,
            &comp_size,
            &comp,
            poses,
        );
        if prm.make_way_margin > 0.0 {
            self.make_way(
                &pairs,
                poses,
                &comp_size,
                &comp,
                &mut target,
                &mut heading_for,
            );
        }
        let released = if prm.release_distance > 0.0 {
            self.release_unplanned(
                now_s,
                &pairs,
                poses,
                &comp,
                &leader,
                &mut target,
                &mut heading_for,
            )
        } else {
            Vec::new()
        };
        if prm.give_way_margin > 0.0 {
            self.give_way(&mut target, &heading_for, &comp_size, &comp, poses);
        }
        if prm.slow_distance > 0.0 {
            self.slow_near_others(&mut target, &leader, &comp, poses);
        }
        // Alg. 3 line 10, as one twist: every member of an assembly moves
        // with its leader's (v, ω) read as the assembly's rigid motion,
        // raised to what its slowest member drives (`control::assembly`).
        for l in 0..n {
            if leader[comp[l]] != l || comp_size[comp[l]] < 2 {
                continue;
            }
            let members: Vec<usize> = (0..n).filter(|&m| comp[m] == comp[l]).collect();
            let spec: Vec<Member> = members
                .iter()
                .map(|&m| Member {
                    pose: poses[m],
                    min_speed: self.min_speed(m),
                    max_speed: self.top_speed(m),
                })
                .collect();
            let cmds = member_commands(&poses[l], target[l], &spec);
            for (&m, c) in members.iter().zip(cmds) {
                target[m] = c;
            }
        }
        let steps = Steps {
            completed,
            started,
            broken,
            released,
            reassigned,
            bias_added: false,
        };
        Ok(self.finish(dt, pairs, poses, target, stopped, steps))
    }

    /// Missions (`drive`, `hold`): keeps every connected pair together (Alg. 3
    /// steps 1 and 5, the connection bias of line 11 and the pilot rule)
    /// while each robot follows `targets` (v, ω); pending pairs stay pending
    /// and pairs that break are reported, not executed again (pending pairs
    /// whose robots are coupled again count as connected). The bias is
    /// added to the targets rather than blended with them, so that the
    /// assembly keeps the commanded speed.
    pub fn maintain(
        &mut self,
        now_s: f64,
        poses: &[Pose],
        targets: &[[f64; 2]],
    ) -> Result<TickOutput, ControlError> {
        let (dt, pairs, broken) = self.begin(now_s, poses)?;
        let n = self.robots.len();
        if targets.len() != n {
            self.plan.pairs = pairs;
            return Err(ControlError::WrongPoseCount {
                expected: n,
                got: targets.len(),
            });
        }
        // A pair that came apart in the poses but is together again (a
        // glitch in the poses) is maintained again.
        let mut completed = Vec::new();
        for k in 0..pairs.len() {
            if self.phase[k] == PairPhase::Pending && self.pair_coupled(k, &pairs[k]) {
                self.phase[k] = PairPhase::Connected;
                completed.push(k);
            }
        }
        let steps = Steps {
            broken,
            completed,
            bias_added: true,
            ..Steps::default()
        };
        Ok(self.finish(dt, pairs, poses, targets.to_vec(), vec![false; n], steps))
    }

    /// Δt of this tick, the goal pairs borrowed out of the plan (`finish`
    /// puts them back) and step 1: connected pairs re-identified, those that
    /// came apart dropped to pending.
    fn begin(
        &mut self,
        now_s: f64,
        poses: &[Pose],
    ) -> Result<(f64, Vec<GoalPair>, Vec<usize>), ControlError> {
        self.check_poses(poses)?;
        let prm = self.params;
        let dt = match self.last_now {
            Some(t) if (now_s - t).is_finite() && now_s > t => {
                (now_s - t).clamp(prm.dt_min, prm.dt_max)
            }
            _ => prm.nominal_dt,
        };
        self.last_now = Some(now_s);
        let pairs = std::mem::take(&mut self.plan.pairs);
        for (w, p) in self.windows.iter_mut().zip(&pairs) {
            let [a, b] = p.robots;
            w.push(now_s, poses[a].relative(&poses[b]), prm.connect_window);
        }
        let mut broken = Vec::new();
        for k in 0..pairs.len() {
            if self.phase[k] == PairPhase::Connected {
                let (d, h) = self
                    .mean_errors(k, &pairs[k])
                    .unwrap_or_else(|| Self::pair_errors(&pairs[k], poses));
                if d > prm.break_distance || h.abs() > 4.0 * prm.connect_heading {
                    self.phase[k] = PairPhase::Pending;
                    broken.push(k);
                    self.pop_outs += 1;
                }
            }
        }
        Ok((dt, pairs, broken))
    }

    /// Alg. 3 lines 11–12 on the target inputs: connection bias, the pilot
    /// rule, robots in `stopped` held still, the maintenance QP; then the
    /// report. Puts `pairs` back into the plan.
    fn finish(
        &mut self,
        dt: f64,
        pairs: Vec<GoalPair>,
        poses: &[Pose],
        mut target: Vec<[f64; 2]>,
        stopped: Vec<bool>,
        steps: Steps,
    ) -> TickOutput {
        let n = self.robots.len();
        let prm = self.params;
        let comp = assemblies(n, &pairs, &self.phase);
        // Alg. 3 line 11: connection bias on robots with connected pairs.
        let mut bias = vec![[0.0f64; 2]; n];
        let mut has_bias = vec![false; n];
        for (k, p) in pairs.iter().enumerate() {
            if self.phase[k] != PairPhase::Connected {
                continue;
            }
            let [a, b] = p.robots;
            let want_b = poses[a].compose(&p.relative);
            let want_a = poses[b].compose(&p.relative.inverse());
            for (r, want) in [(a, want_a), (b, want_b)] {
                let d = [
                    want.x - poses[r].x,
                    want.y - poses[r].y,
                    wrap_angle(want.theta - poses[r].theta),
                ];
                let u = jacobian_pinv(poses[r].theta, d);
                bias[r][0] += u[0];
                bias[r][1] += u[1];
                has_bias[r] = true;
            }
        }
        let keep = if steps.bias_added {
            1.0
        } else {
            1.0 - prm.k_bias
        };
        for r in 0..n {
            if has_bias[r] {
                for c in 0..2 {
                    target[r][c] = keep * target[r][c] + prm.k_bias * bias[r][c];
                }
            }
        }
        // The pilot rule: a pilot not coupled with a non-pilot gets no velocity.
        let mut comp_has_nonpilot = vec![false; n];
        for r in 0..n {
            if self.robots[r].kind == RobotKind::NonPilot {
                comp_has_nonpilot[comp[r]] = true;
            }
        }
        let mut locked = stopped;
        for r in 0..n {
            if self.robots[r].kind == RobotKind::Pilot && !comp_has_nonpilot[comp[r]] {
                locked[r] = true;
            }
            if locked[r] {
                target[r] = [0.0, 0.0];
            }
        }

        // 5. The maintenance QP.
        let maintained: Vec<MaintainedPair> = (0..pairs.len())
            .filter(|&k| self.phase[k] == PairPhase::Connected)
            .flat_map(|k| self.maintained_points(&pairs[k], poses))
            .collect();
        let qp_robots: Vec<QpRobot> = (0..n)
            .map(|r| QpRobot {
                pose: poses[r],
                region: self.robots[r].region,
                target: target[r],
                locked: locked[r],
            })
            .collect();
        let settings = QpSettings {
            epsilon: prm.epsilon,
            weight_v: prm.weight_v,
            weight_omega: prm.weight_omega,
            slack_quadratic: prm.slack_quadratic,
            slack_linear: prm.slack_linear,
            max_iter: prm.qp_max_iter,
        };
        let out: QpOutcome = self.qp.solve(&qp_robots, &maintained, dt, &settings);
        if out.fallback {
            self.fallbacks += 1;
        }
        let mut commands = out.u.clone();
        for r in 0..n {
            if locked[r] {
                commands[r] = [0.0, 0.0];
            }
        }

        let reports = (0..pairs.len())
            .map(|k| {
                let (d, h) = Self::pair_errors(&pairs[k], poses);
                let a = if self.placed[pairs[k].robots[0]] {
                    &self.approach[k]
                } else {
                    &self.pre_approach[k]
                };
                PairReport {
                    robots: pairs[k].robots,
                    phase: self.phase[k],
                    contact_error: d,
                    heading_error: h,
                    approach: (self.phase[k] == PairPhase::Executing).then_some(a.phase),
                    retries: a.retries,
                }
            })
            .collect();
        self.plan.pairs = pairs;
        TickOutput {
            commands,
            report: TickReport {
                dt,
                pairs: reports,
                busy: self.busy.clone(),
                completed: steps.completed,
                started: steps.started,
                broken: steps.broken,
                released: steps.released,
                reassigned: steps.reassigned,
                qp_status: out.status,
                qp_fallback: out.fallback,
                qp_iterations: out.iterations,
                qp_solve_time_s: out.solve_time_s,
                maintained: maintained.len(),
                maintained_violations: out.pair_satisfied.iter().filter(|s| !**s).count(),
                formed: self.formed(),
            },
        }
    }

    /// Step 4a (`control::make_way`): every idle lone non-pilot (or child
    /// standing by for its parent) that stands in the corridor of an
    /// executing pair's mover drives straight out of it, not into a
    /// structure it touches (`make_way::choose_way`).
    fn make_way(
        &mut self,
        pairs: &[GoalPair],
        poses: &[Pose],
        comp_size: &[usize],
        comp: &[usize],
        target: &mut [[f64; 2]],
        heading_for: &mut [Option<Heading>],
    ) {
        let prm = self.params;
        let side = self.plan.body.side;
        // Idle lone non-pilots, and children standing by until their parent
        // is placed; most ticks there are none, and then no corridor is
        // built.
        let idle: Vec<usize> = (0..poses.len())
            .filter(|&r| {
                (!self.busy[r] || heading_for[r].is_none())
                    && !self.placed[r]
                    && comp_size[comp[r]] == 1
                    && self.robots[r].kind == RobotKind::NonPilot
            })
            .collect();
        if idle.is_empty() {
            self.make_way_dir.fill(None);
            return;
        }
        let corridors: Vec<Corridor> = (0..pairs.len())
            .filter(|&k| self.phase[k] == PairPhase::Executing)
            .map(|k| {
                let [parent, _] = pairs[k].robots;
                if self.placed[parent] {
                    let goal = poses[parent].compose(&pairs[k].relative);
                    let a = &self.approach[k];
                    Corridor::new(&goal, a.side, a.predock_distance(&prm))
                } else {
                    let a = &self.pre_approach[k];
                    let tp = self.staged_target(parent, poses, a.side);
                    Corridor::new(&tp, a.side, a.predock_distance(&prm))
                }
            })
            .collect();
        if corridors.is_empty() {
            self.make_way_dir.fill(None);
            return;
        }
        let mut kept = vec![None; poses.len()];
        for r in idle {
            let Some(exits) = ways_out(side, &poses[r], &corridors, prm.make_way_margin) else {
                continue;
            };
            let speed = 1.2 * self.min_speed(r);
            // the structures (assemblies) it touches, which do not give
            // when pushed; lone robots are left out: turned round from the
            // braked lone root, a robot on its tail backed down the whole
            // corridor into the robot docking there, where pushing on
            // it, it slid off sideways
            let touching: Vec<Pose> = (0..poses.len())
                .filter(|&j| {
                    comp_size[comp[j]] > 1 && separation(side, &poses[r], &poses[j]) < TOUCH
                })
                .map(|j| poses[j])
                .collect();
            let pushing = |dir: f64| {
                closing_on(
                    side,
                    &[poses[r]],
                    poses[r].theta,
                    dir * speed,
                    &touching,
                    TOUCH,
                )
            };
            let Some((dir, d, keep)) = choose_way(exits, self.make_way_dir[r], pushing) else {
                continue;
            };
            if keep {
                kept[r] = Some(dir);
            }
            target[r] = [dir * speed, 0.0];
            let exit = poses[r].compose(&Pose::new(dir * d, 0.0, 0.0));
            heading_for[r] = Some(Heading {
                pose: exit,
                aim: exit.position(),
                far: false,
            });
        }
        self.make_way_dir = kept;
    }

    /// The robot `robot` joins the structure beside, if it joins through a
    /// cross pair (side on, the head of a staged column) rather than nose
    /// to tail.
    fn side_on_partner(&self, pairs: &[GoalPair], robot: usize) -> Option<usize> {
        let depth = &self.plan.stage_depth;
        pairs
            .iter()
            .find(|p| p.robots[1] == robot)
            .filter(|p| depth[robot] > depth[p.robots[0]])
            .map(|p| p.robots[0])
    }

    /// Step 4b (`control::release`): finds unplanned couplings that have
    /// lasted `release_after`, starts a release for the leader of one
    /// driven side (the other side holds still while it lasts), and
    /// replaces the target of every releasing leader by its straight
    /// pull-out; a finished release restarts the leader's docking
    /// approaches. Returns the releases started.
    #[allow(clippy::too_many_arguments)]
    fn release_unplanned(
        &mut self,
        now: f64,
        pairs: &[GoalPair],
        poses: &[Pose],
        comp: &[usize],
        leader: &[usize],
        target: &mut [[f64; 2]],
        heading_for: &mut [Option<Heading>],
    ) -> Vec<[usize; 2]> {
        let prm = self.params;
        let n = poses.len();
        let body = self.plan.body;
        let slot = |r: usize| &self.plan.slot_poses[self.plan.robot_slot[r]];
        // A coupling as in the goal is accepted once one of its robots is in
        // place (it latched early, into its slot); between two robots not
        // in place it is premature: coupled, they can only translate, and
        // cannot steer into their slots.
        let premature = |a: usize, b: usize| !self.placed[a] && !self.placed[b];
        // Unplanned touches, and how long each has lasted.
        let mut touching = std::collections::BTreeMap::new();
        for a in 0..n {
            for b in a + 1..n {
                if comp[a] == comp[b]
                    || engaged(&body, &poses[a], &poses[b], prm.release_distance).is_none()
                    || (as_in_goal(&poses[a], &poses[b], slot(a), slot(b)) && !premature(a, b))
                {
                    continue;
                }
                let since = self.touching.get(&[a, b]).copied().unwrap_or(now);
                touching.insert([a, b], since);
            }
        }
        self.touching = touching;
        let mut started = Vec::new();
        let releasing = |release: &[Option<Release>], c: usize| {
            (0..n).any(|l| comp[l] == c && release[l].is_some())
        };
        for (&[a, b], &since) in &self.touching {
            if now - since < prm.release_after {
                continue;
            }
            // One side pulls out, the other holds still: two driven sides
            // that both pulled out moved their coupled pair as one and never
            // came apart (and drove off the arena that way).
            if releasing(&self.release, comp[a]) || releasing(&self.release, comp[b]) {
                continue;
            }
            // Each release that did not separate the pair is followed by a
            // harder, longer one; from the third on, the two sides take
            // turns pulling.
            let effort = self.release_tries.get(&[a, b]).copied().unwrap_or(0);
            let sides = if effort >= 2 && effort % 2 == 1 {
                [(b, a), (a, b)]
            } else {
                [(a, b), (b, a)]
            };
            for (me, other) in sides {
                let l = leader[comp[me]];
                if l == usize::MAX || target[l] == [0.0, 0.0] {
                    continue;
                }
                self.release[l] = Some(
                    Release::new(
                        &poses[l],
                        me,
                        &poses[me],
                        other,
                        &poses[other],
                        target[l][0],
                        now,
                    )
                    .escalated(effort),
                );
                self.releases += 1;
                started.push([me, other]);
                break;
            }
        }
        for l in 0..n {
            let Some(r) = self.release[l] else { continue };
            let clear = 2.0 * prm.release_distance;
            if leader[comp[l]] != l || r.finished(&body, poses, clear, now) {
                let key = [r.member.min(r.other), r.member.max(r.other)];
                if r.separated(&body, poses, clear) {
                    self.release_tries.remove(&key);
                } else {
                    *self.release_tries.entry(key).or_insert(0) += 1;
                }
                self.release[l] = None;
                self.restart_approaches(pairs, l);
                continue;
            }
            let speed = r.speed(
                prm.release_speed,
                1.2 * self.min_speed(l),
                self.top_speed(l),
            );
            target[l] = r.command(speed);
            heading_for[l] = None;
            // The other side holds still (braked) while this one pulls out.
            let held = match leader[comp[r.other]] {
                usize::MAX => r.other, // idle, perhaps making way
                h => h,
            };
            if self.release[held].is_none() {
                target[held] = [0.0, 0.0];
                heading_for[held] = None;
            }
        }
        started
    }

    /// Every docking approach `robot` drives in starts again from its far
    /// field (one more retry).
    fn restart_approaches(&mut self, pairs: &[GoalPair], robot: usize) {
        for (k, p) in pairs.iter().enumerate() {
            if self.phase[k] != PairPhase::Executing {
                continue;
            }
            let [parent, child] = p.robots;
            let a = if child == robot && self.placed[parent] {
                &mut self.approach[k]
            } else if parent == robot && !self.placed[parent] {
                &mut self.pre_approach[k]
            } else {
                continue;
            };
            let retries = a.retries + 1;
            let mut failed = a.failed;
            failed[usize::from(a.side > 0.0)] += 1;
            let aim_scale = (2.0 * a.aim_scale).min(MAX_AIM_SCALE);
            *a = Approach::new(a.side);
            a.retries = retries;
            a.failed = failed;
            a.aim_scale = aim_scale;
        }
    }

    /// A lone robot in the far field of its approach whose straight way to
    /// its aim passes another robot follows a route round them instead
    /// (`control::route`): Eq. 2 alone drives it through them, often
    /// through the very robot it docks to. Its heading's aim becomes the
    /// route's carrot, for the guard.
    fn detour_far_field(
        &mut self,
        now_s: f64,
        target: &mut [[f64; 2]],
        heading_for: &mut [Option<Heading>],
        comp_size: &[usize],
        comp: &[usize],
        poses: &[Pose],
    ) {
        let prm = self.params;
        let side = self.plan.body.side;
        let n = poses.len();
        for r in 0..n {
            let Some(h) = heading_for[r].as_mut() else {
                self.routes[r] = None;
                continue;
            };
            if !h.far || comp_size[comp[r]] != 1 {
                self.routes[r] = None;
                continue;
            }
            let others: Vec<Pose> = (0..n).filter(|&j| j != r).map(|j| poses[j]).collect();
            let Some(carrot) = self.detour(r, now_s, poses[r], h.aim, &others) else {
                continue;
            };
            h.aim = carrot;
            let local = poses[r].inverse().transform_point(carrot);
            // A carrot abeam (a turn on the spot, which the region does not
            // allow) is taken the way the approach drove when the route was
            // made, and that way is kept: taken by the sign of each tick's
            // command, a robot whose Eq. 2 asked to turn on the spot went
            // forward one tick and back the next, and rocked there for good.
            let kept = self.routes[r].as_ref().map_or(1.0, |k| k.way);
            let fresh = self.routes[r].as_ref().is_none_or(|k| k.since == now_s);
            let dir = if local[0] < -0.5 * side {
                -1.0
            } else if local[0] > 0.5 * side {
                1.0
            } else if fresh && target[r][0] != 0.0 {
                target[r][0].signum()
            } else {
                kept
            };
            if let Some(k) = self.routes[r].as_mut() {
                k.way = dir;
            }
            // a pilot's start-up speed is above the route's cap
            let slowest = 1.2 * self.min_speed(r);
            let speed = (prm.k_rho * dist(poses[r].position(), carrot))
                .clamp(slowest, ROUTE_SPEED.max(slowest));
            let region = &self.robots[r].region;
            target[r] = region.fit_curvature(
                pure_pursuit(&poses[r], carrot, dir, speed, prm.lookahead),
                region.v_max,
            );
        }
    }

    /// Step 4c (`control::give_way`): of two lone robots whose paths would
    /// meet, the one further from its target stands still this tick.
    fn give_way(
        &self,
        target: &mut [[f64; 2]],
        heading_for: &[Option<Heading>],
        comp_size: &[usize],
        comp: &[usize],
        poses: &[Pose],
    ) {
        let (robots, movers): (Vec<usize>, Vec<Mover>) = (0..poses.len())
            .filter_map(|r| {
                let h = heading_for[r]?;
                let moving = comp_size[comp[r]] == 1 && target[r] != [0.0, 0.0];
                moving.then(|| {
                    let m = Mover {
                        pose: poses[r],
                        twist: target[r],
                        to_go: poses[r].distance(&h.pose),
                    };
                    (r, m)
                })
            })
            .unzip();
        let settings = GiveWaySettings {
            side: self.plan.body.side,
            horizon: self.params.give_way_horizon,
            margin: self.params.give_way_margin,
        };
        for m in who_waits(&movers, &settings) {
            target[robots[m]] = [0.0, 0.0];
        }
    }

    /// Caps at `slow_speed` (or the robot's slowest real speed, if higher)
    /// the speed of every robot or assembly that moves by its own command
    /// (not one that mimics its busy partner) and is within `slow_distance`
    /// of another robot and closing on it (our addition). In the far field
    /// Eq. 2 drives at up to the feasibility region's v_max, and a robot
    /// that backed at 0.1 m/s into one that had just stopped in its way
    /// counted as a hard collision.
    /// The turn rate scales with the speed, so the path keeps its
    /// curvature.
    fn slow_near_others(
        &self,
        target: &mut [[f64; 2]],
        leader: &[usize],
        comp: &[usize],
        poses: &[Pose],
    ) {
        let prm = &self.params;
        let n = poses.len();
        let side = self.plan.body.side;
        for r in 0..n {
            let [v, omega] = target[r];
            let l = leader[comp[r]];
            // never below what the robot really drives (a pilot starts at
            // about 0.1 m/s): the wheel mapping would round it to a stop
            let cap = prm.slow_speed.max(self.min_speed(r));
            if v.abs() <= cap || (l != usize::MAX && l != r) {
                continue;
            }
            let members: Vec<Pose> = (0..n)
                .filter(|&m| comp[m] == comp[r])
                .map(|m| poses[m])
                .collect();
            let others: Vec<Pose> = (0..n)
                .filter(|&j| comp[j] != comp[r])
                .map(|j| poses[j])
                .collect();
            if closing_on(
                side,
                &members,
                poses[r].theta,
                v,
                &others,
                prm.slow_distance,
            ) {
                let k = cap / v.abs();
                target[r] = [v * k, omega * k];
            }
        }
    }

    /// The side (`Approach::set_neighbour_side`) on which `target` touches
    /// robots of other assemblies than `robot`'s side on: +1 left, −1 right,
    /// 0 none or both.
    fn neighbour_side(&self, target: &Pose, robot: usize, comp: &[usize], poses: &[Pose]) -> f64 {
        let others = (0..poses.len())
            .filter(|&j| comp[j] != comp[robot])
            .map(|j| &poses[j]);
        match crate::geometry::sides_on(self.plan.body.side, target, others) {
            (true, false) => 1.0,
            (false, true) => -1.0,
            _ => 0.0,
        }
    }

    /// If the straight way from `robot` at `pose` to `aim` passes too close
    /// to another robot, the point one look-ahead along a route round them.
    fn detour(
        &mut self,
        robot: usize,
        now_s: f64,
        pose: Pose,
        aim: [f64; 2],
        obstacles: &[Pose],
    ) -> Option<[f64; 2]> {
        let side = self.plan.body.side;
        let s = RouteSettings {
            side,
            clearance: side * std::f64::consts::FRAC_1_SQRT_2 + ROUTE_MARGIN,
            cell: ROUTE_CELL,
        };
        // A robot on a route leaves it for the straight way only once that
        // is clear by a further margin: at one threshold, a straight way
        // grazing a body was clear one tick and blocked the next, the robot
        // switched between Eq. 2 and the route each time, and it rocked on
        // the spot.
        let strict = RouteSettings {
            clearance: s.clearance + ROUTE_MARGIN,
            ..s
        };
        let check = if self.routes[robot].is_some() {
            &strict
        } else {
            &s
        };
        if segment_clear(pose.position(), aim, obstacles, check) {
            self.routes[robot] = None;
            return None;
        }
        if let Some(kept) = &self.routes[robot] {
            let fresh = now_s - kept.since < ROUTE_HOLD && dist(kept.aim, aim) < ROUTE_STRAY;
            if let Some(carrot) = fresh
                .then(|| carrot_on(&kept.path, pose.position(), ROUTE_LOOKAHEAD, ROUTE_STRAY))
                .flatten()
            {
                return Some(carrot);
            }
        }
        let path = route(pose.position(), aim, obstacles, &s);
        let carrot = path.as_ref().map(|p| point_along(p, ROUTE_LOOKAHEAD));
        let way = self.routes[robot].as_ref().map_or(1.0, |k| k.way);
        self.routes[robot] = path.map(|path| KeptRoute {
            path,
            aim,
            since: now_s,
            way,
        });
        carrot
    }

    /// Step 0 (`control::reassign`): a lone robot that has sat flush for
    /// `connect_window` in the goal slot of another lone, unplaced robot of
    /// its kind, as seen from a robot in place beside it, trades slots
    /// with that robot: it is in place, and the pairs of both slots start
    /// again from pending (the early-latch rule connects those it already
    /// sits in). Returns the trades `[robot, robot it traded with]`.
    fn reassign_early_latches(
        &mut self,
        now: f64,
        pairs: &mut Vec<GoalPair>,
        poses: &[Pose],
        comp: &[usize],
    ) -> Vec<[usize; 2]> {
        let n = poses.len();
        let prm = self.params;
        let body = self.plan.body;
        let sizes = assembly_sizes(comp);
        let lone = |r: usize| sizes[comp[r]] == 1;
        let remaining: Vec<[usize; 2]> = (0..pairs.len())
            .filter(|&k| self.phase[k] != PairPhase::Connected)
            .map(|k| pairs[k].slots)
            .collect();
        let mut filled_now = vec![false; n];
        for x in (0..n).filter(|&x| self.placed[x]) {
            filled_now[self.plan.robot_slot[x]] = true;
        }
        let mut fits = std::collections::BTreeMap::new();
        for r in (0..n).filter(|&r| !self.placed[r] && lone(r)) {
            for q in (0..n).filter(|&q| q != r && self.placed[q]) {
                if engaged(&body, &poses[q], &poses[r], prm.release_distance).is_none() {
                    continue;
                }
                let Some(t) = reassign::slot_taken(
                    &self.plan,
                    poses,
                    r,
                    q,
                    2.0 * prm.connect_distance,
                    2.0 * prm.connect_heading,
                ) else {
                    continue;
                };
                let u = self.plan.slot_robot[t];
                let fillable = || {
                    let mut filled = filled_now.clone();
                    filled[t] = true;
                    reassign::fill_order_reachable(
                        &self.plan,
                        &filled,
                        &remaining,
                        prm.predock_distance,
                    )
                };
                if u != self.plan.root
                    && !self.placed[u]
                    && lone(u)
                    && self.robots[u].kind == self.robots[r].kind
                    && fillable()
                {
                    let since = self.fits.get(&[r, u]).copied().unwrap_or(now);
                    fits.insert([r, u], since);
                }
            }
        }
        self.fits = fits;
        // One trade a tick: the fill-order check above saw the slots as
        // they were before any trade.
        let due = self
            .fits
            .iter()
            .find(|(_, &since)| now - since >= prm.connect_window)
            .map(|(&k, _)| k);
        let mut traded = Vec::new();
        if let Some([r, u]) = due {
            self.plan.pairs = std::mem::take(pairs);
            let swapped = self.plan.swap_robots(r, u);
            *pairs = std::mem::take(&mut self.plan.pairs);
            if !swapped {
                return traded;
            }
            for (k, p) in pairs.iter().enumerate() {
                if !(p.robots.contains(&r) || p.robots.contains(&u)) {
                    continue;
                }
                if self.phase[k] == PairPhase::Executing {
                    self.phase[k] = PairPhase::Pending;
                    for x in p.robots {
                        self.busy[x] = false;
                    }
                }
                self.restart_pair(k);
            }
            for x in [r, u] {
                self.busy[x] = false;
                self.release[x] = None;
                self.routes[x] = None;
            }
            self.placed[r] = true;
            self.release_tries
                .retain(|k, _| !(k.contains(&r) || k.contains(&u)));
            self.touching
                .retain(|k, _| !(k.contains(&r) || k.contains(&u)));
            self.fits.retain(|k, _| !(k.contains(&r) || k.contains(&u)));
            traded.push([r, u]);
        }
        traded
    }

    /// Goal pair `k`'s approaches and its window of relative poses start
    /// afresh (its robots or its orientation changed).
    fn restart_pair(&mut self, k: usize) {
        self.approach[k] = Approach::new(self.approach[k].side);
        self.pre_approach[k] = Approach::new(self.pre_approach[k].side);
        self.windows[k].clear();
    }

    /// A pair not yet connected whose child is in place and whose parent
    /// is not (its child took a slot early, `reassign_early_latches`, or
    /// joined the structure through another pair) turns round
    /// (`GoalPair::flipped`): the parent docks to it, as to any robot in
    /// place, instead of placing itself beside it; its approaches start
    /// again.
    fn orient_towards_placed(&mut self, pairs: &mut [GoalPair]) {
        for (k, p) in pairs.iter_mut().enumerate() {
            let [parent, child] = p.robots;
            if self.phase[k] != PairPhase::Connected && self.placed[child] && !self.placed[parent] {
                *p = p.flipped();
                self.restart_pair(k);
            }
        }
    }

    fn spread_placement(&mut self, comp: &[usize]) {
        let n = comp.len();
        let mut comp_placed = vec![false; n];
        for r in 0..n {
            if self.placed[r] {
                comp_placed[comp[r]] = true;
            }
        }
        for r in 0..n {
            if comp_placed[comp[r]] {
                self.placed[r] = true;
            }
        }
    }
}
