//! In-process closed loop: the control core and the physics world stepped
//! together on simulated time (fast: for tests and Monte Carlo).
//!
//! Each physics step the mocap model may deliver a frame; each delivered
//! frame is one controller tick whose (v, ω) go through the Eq. 10 mapping
//! (with the controller's *nominal* calibration) to the robots as wire
//! commands, which the world's robots hold until the next one.

use super::mocap::{Mocap, MocapParams};
use super::world::{Plant, SimRobot, World, WorldParams};
use crate::control::{ConfigurationController, ControlParams, PairPhase};
use crate::drive::{wheel_commands, PwmWeights, WheelCommand};
use crate::geometry::{penetration_depth, wrap_angle, Pose, RobotBody};
use crate::plan::{Goal, GoalHeading, PilotPins, PlanError};
use crate::robot::{RobotKind, RobotSpec};
use crate::safety::{SafetyParams, Supervisor};
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64;
use serde::Serialize;
use thiserror::Error;

/// Errors of a simulated run.
#[derive(Debug, Error)]
pub enum SimError {
    /// The goal or roster could not be planned.
    #[error(transparent)]
    Plan(#[from] PlanError),
    /// The controller rejected its input.
    #[error(transparent)]
    Control(#[from] crate::control::ControlError),
    /// The given starts do not match the goal.
    #[error("{given} start poses given for a goal of {slots} slots")]
    Starts {
        /// Poses given.
        given: usize,
        /// Slots in the goal.
        slots: usize,
    },
    /// The starts could not be placed without overlap.
    #[error("could not place {0} robots without overlap in the start square")]
    Crowded(usize),
}

/// One simulated formation run.
#[derive(Debug, Clone, PartialEq)]
pub struct FormationCase {
    /// Goal spec (`line:N`, `mesh:...`).
    pub goal: String,
    /// Number of pilots (robots 0..pilots are pilots).
    pub pilots: usize,
    /// Where the pilots are pinned.
    pub pins: PilotPins,
    /// Random seed: starts, unit spread, mocap noise.
    pub seed: u64,
    /// Side of the start square, m.
    pub spread: f64,
    /// Simulated time limit, s.
    pub time_limit: f64,
    /// Physics rate, Hz.
    pub physics_hz: f64,
    /// Unit-to-unit gain spread (± fraction).
    pub gain_spread: f64,
    /// World constants.
    pub world: WorldParams,
    /// Mocap model.
    pub mocap: MocapParams,
    /// Controller gains.
    pub control: ControlParams,
    /// Safety rules (stale poses stop robots and their partners).
    pub safety: SafetyParams,
    /// Start poses instead of random ones (one per goal slot).
    pub starts: Option<Vec<Pose>>,
}

impl FormationCase {
    /// A case with the defaults of `bench formation`.
    pub fn new(goal: &str, pilots: usize, seed: u64) -> Self {
        let pins = PilotPins {
            front: pilots >= 1,
            back: pilots >= 2,
        };
        FormationCase {
            goal: goal.to_string(),
            pilots,
            pins,
            seed,
            spread: 0.35,
            time_limit: 120.0,
            physics_hz: 1000.0,
            gain_spread: 0.03,
            world: WorldParams::default(),
            mocap: MocapParams::default(),
            control: ControlParams::default(),
            safety: SafetyParams::default(),
            starts: None,
        }
    }
}

/// What a run did.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RunOutcome {
    /// The world latched every goal pair in the goal's shape.
    pub formed: bool,
    /// Simulated time when that first held, s.
    pub time_to_formed: Option<f64>,
    /// Hard collisions in the world.
    pub hard_collisions: u64,
    /// Latches that popped.
    pub pop_outs: u64,
    /// QP fallbacks in the controller.
    pub qp_fallbacks: u64,
    /// Releases from unplanned couplings the controller started
    /// (`control::release`).
    pub releases: u64,
    /// Controller ticks run.
    pub ticks: u64,
    /// Goal pairs the controller counted as connected at the end.
    pub pairs_connected: usize,
    /// Goal pairs in all.
    pub pairs_total: usize,
    /// Latches in the world at the end that are not goal pairs in their goal
    /// relation (accidental couplings).
    pub unplanned_latches: usize,
}

/// Random, non-overlapping starts with uniform headings in a square of side
/// `spread` (bodies kept 10 % of L apart).
pub fn random_starts(
    n: usize,
    spread: f64,
    side: f64,
    rng: &mut Pcg64,
) -> Result<Vec<Pose>, SimError> {
    let mut poses: Vec<Pose> = Vec::with_capacity(n);
    let mut tries = 0;
    while poses.len() < n {
        tries += 1;
        if tries > 100_000 {
            return Err(SimError::Crowded(n));
        }
        let h = spread / 2.0;
        let p = Pose::new(
            rng.random_range(-h..h),
            rng.random_range(-h..h),
            rng.random_range(-std::f64::consts::PI..std::f64::consts::PI),
        );
        if poses
            .iter()
            .all(|q| penetration_depth(side * 1.1, q, &p) == 0.0)
        {
            poses.push(p);
        }
    }
    Ok(poses)
}

/// Whether the world holds the plan's goal: every goal pair latched and
/// every pair's relative pose within 3 mm and 3° of the goal's.
pub fn world_formed(world: &World, pairs: &[crate::plan::GoalPair]) -> bool {
    pairs.iter().all(|p| {
        let [a, b] = p.robots;
        world.latched(a, b)
            && in_relation(
                &world.robots[a].pose.relative(&world.robots[b].pose),
                &p.relative,
            )
    })
}

/// Whether a relative pose is within 3 mm and 3° of the wanted one.
fn in_relation(have: &Pose, want: &Pose) -> bool {
    (have.x - want.x).abs() < 0.003
        && (have.y - want.y).abs() < 0.003
        && wrap_angle(have.theta - want.theta).abs() < 3f64.to_radians()
}

/// The robots of a case: nominal specs for the controller, perturbed plants
/// for the world.
pub fn make_robots(
    case: &FormationCase,
    n: usize,
    starts: &[Pose],
    rng: &mut Pcg64,
) -> (Vec<RobotSpec>, Vec<SimRobot>) {
    let mut specs = Vec::with_capacity(n);
    let mut sims = Vec::with_capacity(n);
    for k in 0..n {
        let kind = if k < case.pilots {
            RobotKind::Pilot
        } else {
            RobotKind::NonPilot
        };
        let spec = RobotSpec::with_defaults(format!("p{}", 11 + k), kind);
        let cal = spec.calibration;
        let mut spread = || 1.0 + rng.random_range(-case.gain_spread..=case.gain_spread);
        let plant = Plant {
            k_v: cal.k_v * spread(),
            k_omega: cal.k_omega * spread(),
            m_min: cal.m_min,
            gain: [spread(), spread()],
            swapped_leads: cal.swap_wheels,
        };
        sims.push(SimRobot {
            name: spec.name.clone(),
            kind,
            pose: starts[k],
            plant,
            command: WheelCommand::STOP,
            wheel: [0.0, 0.0],
        });
        specs.push(spec);
    }
    (specs, sims)
}

/// What both closed loops start from: the goal, the robots, the world, the
/// mocap model and the safety rules of a case.
struct Setup {
    goal: Goal,
    body: RobotBody,
    starts: Vec<Pose>,
    specs: Vec<RobotSpec>,
    world: World,
    mocap: Mocap,
    weights: PwmWeights,
    safety: Supervisor,
    dt: f64,
}

impl Setup {
    fn new(case: &FormationCase) -> Result<Self, SimError> {
        let body = RobotBody::new(case.world.body_side);
        let mut goal = Goal::parse(&case.goal, &body)?;
        goal.pin_pilots(case.pins)?;
        let n = goal.len();
        let mut rng = Pcg64::seed_from_u64(case.seed);
        let mut starts = random_starts(n, case.spread, body.side, &mut rng)?;
        if let Some(given) = &case.starts {
            if given.len() != n {
                return Err(SimError::Starts {
                    given: given.len(),
                    slots: n,
                });
            }
            starts = given.clone();
        }
        let (specs, sims) = make_robots(case, n, &starts, &mut rng);
        Ok(Setup {
            goal,
            body,
            specs,
            world: World::new(case.world, sims),
            mocap: Mocap::new(case.mocap, case.seed),
            weights: PwmWeights {
                mu_v: case.control.mu_v,
                mu_omega: case.control.mu_omega,
            },
            safety: Supervisor::new(case.safety, starts.clone()),
            starts,
            dt: 1.0 / case.physics_hz,
        })
    }

    /// Eq. 10, safety holds over `links`, and the commands to the world.
    fn send(&mut self, t: f64, u: &[[f64; 2]], links: &[[usize; 2]]) {
        let mut commands = wheel_commands(&self.specs, &self.weights, u);
        Supervisor::apply(&self.safety.holds(t, links), &mut commands);
        for (k, cmd) in commands.into_iter().enumerate() {
            self.world.set_command(k, cmd);
        }
    }
}

/// Runs one formation case in-process.
pub fn run_formation(case: &FormationCase) -> Result<RunOutcome, SimError> {
    let mut st = Setup::new(case)?;
    let mut ctl = ConfigurationController::for_goal(
        &st.goal,
        st.specs.clone(),
        &st.starts,
        &st.body,
        GoalHeading::Fixed(0.0),
        case.control,
    )?;
    let pairs = ctl.plan().pairs.clone();
    let mut ticks = 0u64;
    let mut formed_at = None;
    while st.world.time < case.time_limit {
        st.world.step(st.dt);
        let Some(frame) = st.mocap.poll(&st.world) else {
            continue;
        };
        st.safety.observe(frame.capture_time, &frame.poses);
        let out = ctl.tick(frame.delivery_time, st.safety.poses())?;
        ticks += 1;
        // Stale robots stop, with every robot coupled or docking with them.
        st.send(frame.delivery_time, &out.commands, &ctl.links());
        if ticks % 10 == 0 && formed_at.is_none() && world_formed(&st.world, &pairs) {
            formed_at = Some(st.world.time);
            break;
        }
    }
    let world = st.world;
    Ok(RunOutcome {
        formed: formed_at.is_some(),
        time_to_formed: formed_at,
        hard_collisions: world.hard_collisions,
        pop_outs: world.pop_outs,
        qp_fallbacks: ctl.fallbacks,
        releases: ctl.releases,
        ticks,
        pairs_connected: ctl
            .phases()
            .iter()
            .filter(|p| **p == PairPhase::Connected)
            .count(),
        pairs_total: pairs.len(),
        unplanned_latches: world
            .latches
            .iter()
            .filter(|l| {
                // planned: the two robots sit as their goal slots do (tree
                // pairs and the mesh's other neighbours alike)
                let [a, b] = l.robots;
                let plan = ctl.plan();
                let want = plan.slot_poses[plan.robot_slot[a]]
                    .relative(&plan.slot_poses[plan.robot_slot[b]]);
                !in_relation(&world.robots[a].pose.relative(&world.robots[b].pose), &want)
            })
            .count(),
    })
}

/// What an in-process mission run did.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct MissionRun {
    /// Every stage finished.
    pub done: bool,
    /// Why it failed, if it did.
    pub failure: Option<String>,
    /// Every stage's record (times are simulated seconds).
    pub stages: Vec<crate::mission::StageResult>,
    /// Simulated time at the end, s.
    pub time: f64,
    /// Hard collisions in the world.
    pub hard_collisions: u64,
    /// Every pop-out in the world: (simulated time s, robots).
    pub pop_log: Vec<(f64, [usize; 2])>,
    /// Robots that fell into the gap: (simulated time s, robot).
    pub falls: Vec<(f64, usize)>,
    /// Per `form` stage that finished: whether the world had latched every
    /// goal pair in the goal's shape then (the controller judges from poses
    /// alone).
    pub latched_when_formed: Vec<bool>,
    /// The robots' true poses at the end.
    pub final_poses: Vec<Pose>,
}

/// Runs `mission` in-process on a case's robots and world (the case's goal
/// is the `[goal]` that `form` stages default to; its time limit bounds
/// the whole run).
pub fn run_mission(
    case: &FormationCase,
    mission: &crate::mission::MissionConfig,
) -> Result<MissionRun, SimError> {
    let mut st = Setup::new(case)?;
    let settings = crate::mission::GoalSettings {
        shape: case.goal.clone(),
        pins: case.pins,
        heading: GoalHeading::Fixed(0.0),
        body: st.body,
    };
    let mut m =
        crate::mission::Mission::new(mission.clone(), settings, st.specs.clone(), case.control);
    let mut latched_when_formed = Vec::new();
    while st.world.time < case.time_limit && !m.finished() {
        st.world.step(st.dt);
        let Some(frame) = st.mocap.poll(&st.world) else {
            continue;
        };
        let t = frame.delivery_time;
        st.safety.observe(frame.capture_time, &frame.poses);
        let held = st.safety.holds(t, &m.links()).iter().any(Option::is_some);
        let fresh: Vec<bool> = frame.poses.iter().map(Option::is_some).collect();
        let out = m.tick(t, st.safety.poses(), &fresh, held)?;
        st.send(t, &out.commands, &m.links());
        if out.events.iter().any(|e| e.kind == "stage-done") && out.report.formed {
            if let Some(c) = m.controller() {
                latched_when_formed.push(world_formed(&st.world, &c.plan().pairs));
            }
        }
    }
    // Let the last commands (stops) take effect.
    let settle = st.world.time + 0.3;
    while st.world.time < settle {
        st.world.step(st.dt);
    }
    Ok(MissionRun {
        done: m.status() == crate::mission::StageStatus::Done,
        failure: m.failure().map(str::to_string),
        stages: m.results().to_vec(),
        time: st.world.time,
        hard_collisions: st.world.hard_collisions,
        pop_log: st.world.pop_log.clone(),
        falls: st.world.falls.clone(),
        latched_when_formed,
        final_poses: st.world.robots.iter().map(|r| r.pose).collect(),
    })
}
