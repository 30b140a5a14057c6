//! `puzzleswarm demo`: the sim lab and the station in one process, talking
//! over loopback UDP exactly as they would across a lab network.

use crate::config::{GoalConfig, LabConfig, RobotConfig};
use crate::mission::MissionConfig;
use crate::plan::GoalHeading;
use crate::record::{RecordError, Recorder, RunMetadata};
use crate::sim::lab::{demo_robots, Lab, LabConfig as SimLabConfig, LabError, LabStats};
use crate::sim::runner::random_starts;
use crate::station::{run_recorded, StationError, StationOutcome};
use crate::wire::mocap::MocapKind;
use rand::SeedableRng;
use serde::Serialize;
use std::net::SocketAddr;
use thiserror::Error;

/// Errors of the demo.
#[derive(Debug, Error)]
pub enum DemoError {
    /// The goal or the starts are unusable.
    #[error(transparent)]
    Sim(#[from] crate::sim::SimError),
    /// The goal text is unusable.
    #[error(transparent)]
    Plan(#[from] crate::plan::PlanError),
    /// The sim lab failed to start.
    #[error(transparent)]
    Lab(#[from] LabError),
    /// The station failed.
    #[error(transparent)]
    Station(#[from] StationError),
    /// The recording cannot be created.
    #[error(transparent)]
    Record(#[from] RecordError),
    /// No free loopback port.
    #[error("no free loopback port: {0}")]
    Port(std::io::Error),
}

/// The demo's default seed: one whose starts and randomly drawn plant form
/// `mesh:2,2` with a pilot. Not every seed does (`docs/performance.md`);
/// `--seed` picks others.
pub const DEFAULT_SEED: u64 = 6;

/// What to demonstrate.
#[derive(Debug, Clone, PartialEq)]
pub struct DemoOptions {
    /// Goal shape.
    pub goal: String,
    /// Pilots (0, 1 at the front, 2 at front and back).
    pub pilots: usize,
    /// Seed of the start poses, the plant and the mocap noise.
    pub seed: u64,
    /// The sim lab's plant: drawn at random from the seed (the default:
    /// the ranges of docs/simulator.md), or the nominal one.
    pub plant: crate::sim::PlantChoice,
    /// Side of the start square, m.
    pub spread: f64,
    /// Give up after this many seconds.
    pub time_limit: f64,
    /// Record the run to this MCAP file (`None`: no recording).
    pub record: Option<std::path::PathBuf>,
    /// The stages to run (default [`fig6_mission`]).
    pub mission: MissionConfig,
    /// The protocol the sim lab streams and the station reads: Vicon's UDP
    /// Object Stream (the default) or NatNet 4.1.
    pub mocap: MocapKind,
    /// Serve the run live to Foxglove here (`[live] listen`; `None`: off).
    pub live: Option<SocketAddr>,
}

impl Default for DemoOptions {
    fn default() -> Self {
        DemoOptions {
            goal: "mesh:2,2".into(),
            pilots: 1,
            seed: DEFAULT_SEED,
            plant: crate::sim::PlantChoice::Random,
            spread: 0.35,
            time_limit: 120.0,
            record: None,
            mission: fig6_mission(),
            mocap: MocapKind::ViconUdp,
            live: None,
        }
    }
}

/// The paper's Fig. 6 sequence: form the goal, drive 0.3 m along +x as one
/// assembly, decouple.
pub fn fig6_mission() -> MissionConfig {
    use crate::mission::config::{DecoupleStage, DriveStage, FormStage};
    use crate::mission::{StageConfig, StageKind};
    MissionConfig {
        stages: vec![
            StageConfig::of(StageKind::Form(FormStage { shape: None })),
            StageConfig::of(StageKind::Drive(DriveStage::distance(0.3))),
            StageConfig::of(StageKind::Decouple(DecoupleStage::default())),
        ],
        ..MissionConfig::default()
    }
}

fn free_port() -> Result<u16, DemoError> {
    let s = std::net::UdpSocket::bind("127.0.0.1:0").map_err(DemoError::Port)?;
    Ok(s.local_addr().map_err(DemoError::Port)?.port())
}

/// A station configuration that drives `lab`: its robots at the addresses
/// they listen on, mocap from the lab's stream (allow-listed; NatNet with
/// the lab's command address when it streams NatNet), defaults for the
/// gains and safety rules.
pub fn station_config(lab: &Lab, goal: GoalConfig, control_socket: SocketAddr) -> LabConfig {
    let robots = lab
        .config()
        .robots
        .iter()
        .zip(lab.robot_addresses())
        .map(|(r, address)| RobotConfig {
            name: r.name.clone(),
            kind: r.kind,
            address,
            calibration: None,
            region: None,
        })
        .collect();
    let mut cfg = LabConfig::local(lab.config().mocap_to, control_socket, goal, robots);
    if let (Some(server), Some(n)) = (lab.natnet_command(), lab.config().natnet) {
        cfg.network.mocap = MocapKind::Natnet;
        cfg.network.natnet.server = server;
        cfg.network.natnet.up_axis = n.up_axis;
    }
    cfg
}

/// What a demo did: the station's outcome and the sim lab's account.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DemoOutcome {
    /// The station.
    pub station: StationOutcome,
    /// The sim lab (pop-outs, falls and true poses: what the station cannot see).
    pub lab: LabStats,
    /// The HTML report drawn from the recording (next to it, same name).
    pub report: Option<std::path::PathBuf>,
}

/// Runs the demo: random unaligned starts, the sim lab on 127.0.0.11, …,
/// the station running the mission. Robots are stopped at the end.
pub async fn run_demo(opts: &DemoOptions) -> Result<DemoOutcome, DemoError> {
    let body = crate::geometry::RobotBody::default();
    let n = crate::plan::Goal::parse(&opts.goal, &body)?.len();
    let mut rng = rand_pcg::Pcg64::seed_from_u64(opts.seed);
    let starts = random_starts(n, opts.spread, body.side, &mut rng)?;
    let mocap: SocketAddr = SocketAddr::from(([127, 0, 0, 1], free_port()?));
    let robots = demo_robots(&starts, opts.pilots, 0);
    let mut lab_cfg = SimLabConfig::loopback(mocap, opts.seed, robots);
    if opts.mocap == MocapKind::Natnet {
        lab_cfg.natnet = Some(crate::sim::lab::LabNatNet {
            command: SocketAddr::from(([127, 0, 0, 1], free_port()?)),
            ..Default::default()
        });
    }
    // the motors come from the stream after the starts, as in-process runs
    // draw them, so `bench formation`'s seed S is the demo's seed S
    let plant = lab_cfg.draw_plant(opts.plant, opts.seed, &mut rng);
    tracing::info!("demo: seed {}, {plant}", opts.seed);
    let lab = Lab::bind(lab_cfg).await?;
    let pins = match opts.pilots {
        0 => "none",
        1 => "front",
        _ => "front,back",
    };
    let goal = GoalConfig {
        shape: opts.goal.clone(),
        pin_pilots: pins.into(),
        heading: GoalHeading::Fixed(0.0),
        body_side: body.side,
    };
    let mut cfg = station_config(&lab, goal, SocketAddr::from(([127, 0, 0, 1], free_port()?)));
    cfg.mission = opts.mission.clone();
    cfg.live.listen = opts.live;
    // The bench's floor: a pilot's own path stays on it, and a robot that
    // leaves it is stopped.
    cfg.safety.arena = Some(crate::sim::runner::BENCH_ARENA);
    tracing::info!(
        "demo: {} robots ({} pilot(s)) at random starts (seed {}), goal {}; control socket {}",
        n,
        opts.pilots,
        opts.seed,
        opts.goal,
        cfg.network.control_socket
    );
    let recorder = match &opts.record {
        Some(path) => Some(Recorder::create(
            path,
            RunMetadata::new("demo", &cfg)
                .with("seed", opts.seed)
                .with("goal", &opts.goal)
                .with("pilots", opts.pilots),
        )?),
        None => None,
    };
    let (lab_stop, lab_rx) = tokio::sync::watch::channel(false);
    let lab_task = tokio::spawn(lab.run(lab_rx));
    let (stop_tx, stop_rx) = tokio::sync::watch::channel(false);
    let signal = tokio::spawn(async move {
        let _ = tokio::signal::ctrl_c().await;
        let _ = stop_tx.send(true);
    });
    let outcome = run_recorded(&cfg, opts.time_limit, recorder, stop_rx).await;
    signal.abort();
    let _ = lab_stop.send(true);
    let lab = lab_task.await.unwrap_or_default();
    let station = outcome?;
    let report = station
        .recording
        .as_ref()
        .filter(|r| r.error.is_none())
        .and_then(|r| {
            let out = r.path.with_extension("html");
            match crate::report::render_file(&r.path, &out, true) {
                Ok(()) => Some(out),
                Err(e) => {
                    tracing::warn!("no report: {e}");
                    None
                }
            }
        });
    Ok(DemoOutcome {
        station,
        lab,
        report,
    })
}
