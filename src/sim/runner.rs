//! In-process closed loop: the station's pipeline and the physics world
//! stepped together on simulated time (fast: for tests and Monte Carlo).
//!
//! Each physics step the mocap model may deliver a frame; each delivered
//! frame goes to `station::pipeline::Pipeline` as Vicon datagrams, exactly
//! what the daemon runs (safety rules, mission, Eq. 10 with the configured
//! calibration), and the wire commands of its tick go to the world's
//! robots, which hold them until the next one.

use super::mocap::{Mocap, MocapParams};
use super::plant::{Drawn, PlantChoice, PlantDraw};
use super::world::{SimRobot, World, WorldParams};
use crate::control::{ConfigurationController, ControlParams};
use crate::drive::WheelCommand;
use crate::geometry::{penetration_depth, wrap_angle, Pose, RobotBody};
use crate::mission::Mission;
use crate::plan::{Goal, GoalHeading, PilotPins, PlanError};
use crate::robot::{Calibration, RobotKind};
use crate::safety::SafetyParams;
use crate::station::pipeline::{Pipeline, TickStep};
use crate::wire::vicon::{encode_frame, ViconObject};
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
    /// The station's pipeline refused its configuration or input.
    #[error(transparent)]
    Station(#[from] crate::station::StationError),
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
    /// Random seed: starts, the plant, mocap noise.
    pub seed: u64,
    /// The plant: the nominal one, or one drawn from the seed
    /// (`sim::plant`), which then replaces `world` and `mocap`'s drawn
    /// fields.
    pub plant: PlantChoice,
    /// Side of the start square, m.
    pub spread: f64,
    /// Simulated time limit, s.
    pub time_limit: f64,
    /// Physics rate, Hz.
    pub physics_hz: f64,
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

/// The floor of every bench run, `[[x_min, y_min], [x_max, y_max]]` (m): 2 m
/// × 2 m round the start square (issue #24; a pilot's own path stays on it,
/// and the safety rules stop a robot that leaves it).
pub const BENCH_ARENA: [[f64; 2]; 2] = [[-1.0, -1.0], [1.0, 1.0]];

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
            plant: PlantChoice::Random,
            spread: 0.35,
            time_limit: 120.0,
            physics_hz: 1000.0,
            world: WorldParams::default(),
            mocap: MocapParams::default(),
            control: ControlParams::default(),
            safety: SafetyParams {
                arena: Some(BENCH_ARENA),
                ..SafetyParams::default()
            },
            starts: None,
        }
    }
}

/// What a run did.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RunOutcome {
    /// The case's seed.
    pub seed: u64,
    /// The station finished its `form` stage and the world then held every
    /// goal pair latched in the goal's shape.
    pub formed: bool,
    /// Simulated time the station finished its `form` stage, s, when formed.
    pub time_to_formed: Option<f64>,
    /// The station finished its `form` stage (judging from poses alone),
    /// whether or not the world had latched every pair.
    pub judged_formed: bool,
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
    /// The plant's drawn parameters (empty for the nominal plant).
    pub drawn: Vec<Drawn>,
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

/// The world's robots of a case at `starts`, their motors drawn by `plant`
/// from `rng` (the run's stream, after its starts).
fn sim_robots(
    case: &FormationCase,
    plant: &PlantDraw,
    starts: &[Pose],
    rng: &mut Pcg64,
) -> Vec<SimRobot> {
    starts
        .iter()
        .enumerate()
        .map(|(k, pose)| {
            let kind = kind_of(case, k);
            SimRobot {
                name: robot_name(k),
                kind,
                pose: *pose,
                plant: plant.robot(&Calibration::for_kind(kind), rng),
                command: WheelCommand::STOP,
                wheel: [0.0, 0.0],
            }
        })
        .collect()
}

/// The station's side of an in-process run: the configuration a lab would
/// write for these robots, goal and mission (addresses are never used: no
/// socket is opened).
pub fn station_config(
    case: &FormationCase,
    mission: crate::mission::MissionConfig,
) -> crate::config::LabConfig {
    use crate::config::{GoalConfig, LabConfig, RobotConfig};
    let n = Goal::parse(&case.goal, &RobotBody::new(case.world.body_side)).map_or(0, |g| g.len());
    let robots = (0..n)
        .map(|k| RobotConfig {
            name: robot_name(k),
            kind: kind_of(case, k),
            address: std::net::SocketAddr::from(([127, 0, 0, 11 + (k % 200) as u8], 47000)),
            calibration: None,
            region: None,
        })
        .collect();
    let pins = match (case.pins.front, case.pins.back) {
        (true, true) => "front,back",
        (true, false) => "front",
        (false, true) => "back",
        (false, false) => "none",
    };
    let goal = GoalConfig {
        shape: case.goal.clone(),
        pin_pilots: pins.into(),
        heading: GoalHeading::Fixed(0.0),
        body_side: case.world.body_side,
    };
    let mut cfg = LabConfig::local(MOCAP_FROM, CONTROL_SOCKET, goal, robots);
    cfg.control = case.control;
    cfg.safety = case.safety;
    cfg.mission = mission;
    cfg
}

/// Where the in-process mocap "comes from" (allow-listed by
/// [`station_config`]).
const MOCAP_FROM: std::net::SocketAddr = std::net::SocketAddr::V4(std::net::SocketAddrV4::new(
    std::net::Ipv4Addr::LOCALHOST,
    51001,
));
/// Never bound in-process.
const CONTROL_SOCKET: std::net::SocketAddr = std::net::SocketAddr::V4(std::net::SocketAddrV4::new(
    std::net::Ipv4Addr::LOCALHOST,
    51050,
));

/// The mocap name of robot `k` of a case.
fn robot_name(k: usize) -> String {
    format!("p{}", 11 + k)
}

/// Robots `0..pilots` of a case are pilots.
fn kind_of(case: &FormationCase, k: usize) -> RobotKind {
    if k < case.pilots {
        RobotKind::Pilot
    } else {
        RobotKind::NonPilot
    }
}

/// One closed loop: the world and its mocap, and the station's pipeline
/// (what `puzzleswarm run` runs) between them. Each mocap frame goes to
/// the pipeline as the Vicon datagrams a Tracker would send; the wire
/// commands of its tick go to the world's robots, which answer at once.
struct Setup {
    world: World,
    mocap: Mocap,
    pipeline: Pipeline,
    dt: f64,
    /// The plant's drawn parameters (empty: nominal).
    drawn: Vec<Drawn>,
}

impl Setup {
    fn new(case: &FormationCase, mission: crate::mission::MissionConfig) -> Result<Self, SimError> {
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
        let plant = PlantDraw::choose(case.plant, case.world, case.mocap, case.seed);
        let sims = sim_robots(case, &plant, &starts, &mut rng);
        let pipeline = Pipeline::new(&station_config(case, mission))?;
        Ok(Setup {
            world: World::new(plant.world, sims),
            mocap: Mocap::new(plant.mocap, case.seed),
            pipeline,
            dt: 1.0 / case.physics_hz,
            drawn: plant.drawn,
        })
    }

    /// One physics step; a frame that arrives goes through the pipeline,
    /// and the commands of its tick to the robots. Returns that tick.
    fn step(&mut self) -> Result<Option<TickStep>, SimError> {
        self.world.step(self.dt);
        let Some(frame) = self.mocap.poll(&self.world) else {
            return Ok(None);
        };
        let objects: Vec<ViconObject> = frame
            .poses
            .iter()
            .zip(&self.world.robots)
            .filter_map(|(p, r)| p.map(|p| ViconObject::from_pose(&r.name, &p)))
            .collect();
        let t = frame.delivery_time;
        let mut last = None;
        for d in encode_frame(frame.number, &objects) {
            for step in self.pipeline.datagram(t, MOCAP_FROM, &d)? {
                if let Some(tick) = step.tick {
                    last = Some(tick);
                }
            }
        }
        if let Some(tick) = &last {
            for (k, cmd) in tick.commands.iter().enumerate() {
                self.world.set_command(k, *cmd);
                self.pipeline.answer(t, k);
            }
        }
        Ok(last)
    }

    /// Steps the world for `seconds` with the commands it holds.
    fn settle(&mut self, seconds: f64) {
        let end = self.world.time + seconds;
        while self.world.time < end {
            self.world.step(self.dt);
        }
    }

    /// The last `form` stage's controller.
    fn controller(&self) -> Option<&ConfigurationController> {
        self.pipeline.mission().and_then(Mission::controller)
    }
}

/// A mission of one `form` stage of the case's goal, limited to its time.
fn formation_mission(case: &FormationCase) -> crate::mission::MissionConfig {
    crate::mission::MissionConfig {
        stage_time_limit_s: case.time_limit,
        ..crate::mission::MissionConfig::default()
    }
}

/// How many `form` stages the station has finished.
fn forms_done(pipeline: &Pipeline) -> usize {
    pipeline.mission().map_or(0, |m| {
        m.results()
            .iter()
            .filter(|r| r.kind == "form" && r.status == crate::mission::StageStatus::Done)
            .count()
    })
}

/// Runs one formation case in-process: the station forms the goal as
/// `puzzleswarm run` would. The run succeeds when the station finishes its
/// `form` stage and the world then holds every goal pair latched in the
/// goal's shape.
pub fn run_formation(case: &FormationCase) -> Result<RunOutcome, SimError> {
    run_formation_observed(case, &mut |_, _| {})
}

/// [`run_formation`], handing the world and every tick to `observe` (for
/// traces: the world holds what the station cannot see).
pub fn run_formation_observed(
    case: &FormationCase,
    observe: &mut dyn FnMut(&World, &TickStep),
) -> Result<RunOutcome, SimError> {
    let mut st = Setup::new(case, formation_mission(case))?;
    let mut ticks = 0u64;
    let mut judged_at = None;
    while st.world.time < case.time_limit && !st.pipeline.finished() {
        if let Some(tick) = st.step()? {
            ticks += 1;
            observe(&st.world, &tick);
        }
    }
    if forms_done(&st.pipeline) > 0 {
        judged_at = Some(st.world.time);
    }
    // the stage's end sent stops: let them take effect
    st.settle(0.3);
    let ctl = st.controller();
    let pairs = ctl.map(|c| c.plan().pairs.clone()).unwrap_or_default();
    let world = &st.world;
    let latched = !pairs.is_empty() && world_formed(world, &pairs);
    let formed = judged_at.is_some() && latched;
    Ok(RunOutcome {
        seed: case.seed,
        formed,
        time_to_formed: judged_at.filter(|_| formed),
        judged_formed: judged_at.is_some(),
        hard_collisions: world.hard_collisions,
        pop_outs: world.pop_outs,
        qp_fallbacks: ctl.map_or(0, |c| c.fallbacks),
        releases: ctl.map_or(0, |c| c.releases),
        ticks,
        pairs_connected: ctl.map_or(0, |c| c.connected().0),
        pairs_total: pairs.len(),
        unplanned_latches: ctl.map_or(0, |c| unplanned_latches(world, c.plan())),
        drawn: st.drawn.clone(),
    })
}

/// Latches in `world` whose two robots do not sit as their goal slots do
/// (tree pairs and the mesh's other neighbours alike are planned).
fn unplanned_latches(world: &World, plan: &crate::plan::Plan) -> usize {
    world
        .latches
        .iter()
        .filter(|l| {
            let [a, b] = l.robots;
            let want =
                plan.slot_poses[plan.robot_slot[a]].relative(&plan.slot_poses[plan.robot_slot[b]]);
            !in_relation(&world.robots[a].pose.relative(&world.robots[b].pose), &want)
        })
        .count()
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
    /// The plant's drawn parameters (empty for the nominal plant).
    pub drawn: Vec<Drawn>,
}

/// Runs `mission` in-process on a case's robots and world through the
/// station's pipeline (the case's goal is the `[goal]` that `form` stages
/// default to; its time limit bounds the whole run).
pub fn run_mission(
    case: &FormationCase,
    mission: &crate::mission::MissionConfig,
) -> Result<MissionRun, SimError> {
    let mut st = Setup::new(case, mission.clone())?;
    let mut latched_when_formed = Vec::new();
    while st.world.time < case.time_limit && !st.pipeline.finished() {
        if st.step()?.is_none() {
            continue;
        }
        if forms_done(&st.pipeline) > latched_when_formed.len() {
            if let Some(c) = st.controller() {
                latched_when_formed.push(world_formed(&st.world, &c.plan().pairs));
            }
        }
    }
    // Let the last commands (stops) take effect.
    st.settle(0.3);
    let m = st.pipeline.mission();
    Ok(MissionRun {
        done: m.is_some_and(|m| m.status() == crate::mission::StageStatus::Done),
        failure: m.and_then(|m| m.failure()).map(str::to_string),
        stages: m.map(|m| m.results().to_vec()).unwrap_or_default(),
        time: st.world.time,
        hard_collisions: st.world.hard_collisions,
        pop_log: st.world.pop_log.clone(),
        falls: st.world.falls.clone(),
        latched_when_formed,
        final_poses: st.world.robots.iter().map(|r| r.pose).collect(),
        drawn: st.drawn,
    })
}
