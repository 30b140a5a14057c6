//! The sim lab: the physics world and mocap model behind the real wire
//! protocols, over loopback UDP, so that the daemon (or any other ground
//! station) can drive simulated robots exactly as it would drive real ones.
//!
//! - Mocap out: each frame as Vicon Tracker UDP Object Stream datagrams
//!   (several per frame, 256 bytes each) sent to `mocap_to`; or, with
//!   `[natnet]`, as OptiTrack Motive does: a NatNet server answering
//!   NAT_CONNECT and NAT_REQUEST_MODELDEF on its command address and
//!   streaming frames of data (unicast) to `mocap_to`, every robot a rigid
//!   body of its name, an occluded one present with tracking not valid.
//! - Robots in: each simulated robot listens on its own UDP address for the
//!   firmware's ASCII command line, applies it (holding it, like the
//!   firmware, until the next one) and answers with the applied values.
//!
//! Time: the world is stepped in real time (scaled by `speed`), so the
//! station's own clock sees a lab that behaves like a real one. Every
//! address must be on loopback (127.0.0.0/8 or ::1): the lab refuses others.

use super::mocap::{Mocap, MocapParams};
use super::world::{Plant, SimRobot, World, WorldParams};
use crate::drive::WheelCommand;
use crate::geometry::Pose;
use crate::robot::{Calibration, RobotKind};
use crate::wire::natnet::{Bitstream, NatNetServer, UpAxis};
use crate::wire::{command, vicon};
use serde::{Deserialize, Serialize};
use std::net::SocketAddr;
use thiserror::Error;
use tokio::net::UdpSocket;

/// Errors of the sim lab.
#[derive(Debug, Error)]
pub enum LabError {
    /// An address is not on loopback.
    #[error("{0} is not a loopback address: the sim lab only talks to 127.0.0.0/8 and ::1")]
    NotLoopback(SocketAddr),
    /// A socket could not be opened.
    #[error("cannot bind {addr}: {source}")]
    Bind {
        /// The address.
        addr: SocketAddr,
        /// The reason.
        source: std::io::Error,
    },
    /// The configuration is unusable.
    #[error("bad sim-lab config: {0}")]
    Config(String),
}

/// One simulated robot of the lab.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LabRobot {
    /// Name: its Vicon object name.
    pub name: String,
    /// Kind.
    pub kind: RobotKind,
    /// UDP address it listens on, e.g. `127.0.0.11:47000` (port 0: any).
    pub address: SocketAddr,
    /// Start pose `[x, y, theta]` (m, rad).
    pub pose: Pose,
    /// True plant; default: the paper's calibration for the kind.
    #[serde(default)]
    pub plant: Option<Plant>,
}

/// The sim lab's configuration (`puzzleswarm sim-lab --config FILE`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LabConfig {
    /// Where the Vicon datagrams go (the station's mocap port).
    pub mocap_to: SocketAddr,
    /// Physics rate, Hz.
    #[serde(default = "default_physics_hz")]
    pub physics_hz: f64,
    /// Simulated seconds per wall-clock second.
    #[serde(default = "default_speed")]
    pub speed: f64,
    /// Seed of the mocap noise.
    #[serde(default)]
    pub seed: u64,
    /// World constants.
    #[serde(default)]
    pub world: WorldParams,
    /// Mocap model.
    #[serde(default)]
    pub mocap: MocapParams,
    /// Stream NatNet instead of Vicon (absent: Vicon).
    #[serde(default)]
    pub natnet: Option<LabNatNet>,
    /// The robots.
    #[serde(rename = "robot")]
    pub robots: Vec<LabRobot>,
}

/// `[natnet]` of the sim lab: a Motive-like NatNet server.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LabNatNet {
    /// The bitstream version spoken: `"3.0"`, `"3.1"`, `"4.0"` or `"4.1"`.
    pub version: Bitstream,
    /// Where it answers commands (Motive's command port); loopback only.
    pub command: SocketAddr,
    /// Its up axis (Motive's default: `y`).
    pub up_axis: UpAxis,
}

impl Default for LabNatNet {
    fn default() -> Self {
        LabNatNet {
            version: Bitstream::V4_1,
            command: SocketAddr::from(([127, 0, 0, 1], 1510)),
            up_axis: UpAxis::Y,
        }
    }
}

fn default_physics_hz() -> f64 {
    1000.0
}
fn default_speed() -> f64 {
    1.0
}

impl LabConfig {
    /// A lab sending mocap to `mocap_to` with these robots, at the defaults:
    /// 1 kHz physics in real time, the default world and mocap model.
    pub fn loopback(mocap_to: SocketAddr, seed: u64, robots: Vec<LabRobot>) -> Self {
        LabConfig {
            mocap_to,
            physics_hz: default_physics_hz(),
            speed: default_speed(),
            seed,
            world: WorldParams::default(),
            mocap: MocapParams::default(),
            natnet: None,
            robots,
        }
    }

    /// The lab on the plant `choice` draws from `seed` (`sim::plant`): the
    /// world, the mocap model and every robot's motors (a robot given a
    /// `plant` of its own keeps it). `rng` draws the motors, as the
    /// in-process runs do after their starts. Returns the plant's
    /// description, for the log.
    pub fn draw_plant(
        &mut self,
        choice: super::plant::PlantChoice,
        seed: u64,
        rng: &mut rand_pcg::Pcg64,
    ) -> String {
        let draw = super::plant::PlantDraw::choose(choice, self.world, self.mocap, seed);
        self.world = draw.world;
        self.mocap = draw.mocap;
        self.seed = seed;
        for r in &mut self.robots {
            let plant = draw.robot(&Calibration::for_kind(r.kind), rng);
            r.plant.get_or_insert(plant);
        }
        draw.describe()
    }

    /// Checks rates, names and that every address is on loopback.
    pub fn validate(&self) -> Result<(), LabError> {
        if !is_loopback(&self.mocap_to) {
            return Err(LabError::NotLoopback(self.mocap_to));
        }
        if let Some(n) = &self.natnet {
            if !is_loopback(&n.command) {
                return Err(LabError::NotLoopback(n.command));
            }
        }
        for r in &self.robots {
            if !is_loopback(&r.address) {
                return Err(LabError::NotLoopback(r.address));
            }
            if r.name.is_empty() || r.name.len() >= vicon::NAME_LEN || !r.name.is_ascii() {
                return Err(LabError::Config(format!(
                    "robot name `{}` must be 1–23 ASCII characters (the Vicon name field)",
                    r.name
                )));
            }
        }
        if !(self.physics_hz.is_finite() && self.physics_hz >= 500.0) {
            return Err(LabError::Config("physics_hz must be at least 500".into()));
        }
        if !(self.speed.is_finite() && self.speed > 0.0) {
            return Err(LabError::Config("speed must be positive".into()));
        }
        if !(self.mocap.rate_hz.is_finite()
            && self.mocap.rate_hz > 0.0
            && self.mocap.rate_hz <= self.physics_hz)
        {
            return Err(LabError::Config(
                "mocap.rate_hz must be positive and at most physics_hz".into(),
            ));
        }
        Ok(())
    }
}

/// Whether an address is on loopback.
pub fn is_loopback(addr: &SocketAddr) -> bool {
    addr.ip().is_loopback()
}

/// What the lab did, reported when it stops.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct LabStats {
    /// Mocap frames sent.
    pub frames: u64,
    /// Command lines applied.
    pub commands: u64,
    /// Datagrams to robots that were not a command line.
    pub bad_commands: u64,
    /// Simulated time, s.
    pub sim_time: f64,
    /// Hard collisions in the world.
    pub hard_collisions: u64,
    /// Latches formed at the end.
    pub latches: usize,
    /// The command each robot holds at the end.
    pub last_commands: Vec<WheelCommand>,
    /// Every latch that popped: (simulated time s, the two robots' names).
    pub pop_outs: Vec<(f64, [String; 2])>,
    /// Every robot that fell into the gap: (simulated time s, name).
    pub falls: Vec<(f64, String)>,
    /// The robots' true poses at the end.
    pub final_poses: Vec<Pose>,
}

/// A lab with its sockets bound (their actual addresses are known), ready
/// to run.
pub struct Lab {
    /// Set to hold the mocap stream (a blackout); cleared to resume.
    pub mocap_paused: std::sync::Arc<std::sync::atomic::AtomicBool>,
    /// Every command applied while `record_commands` is set:
    /// (simulated time s, robot, command). Off by default: a sim lab left
    /// running would otherwise grow it for ever.
    pub command_log: std::sync::Arc<std::sync::Mutex<Vec<(f64, usize, WheelCommand)>>>,
    /// Whether to fill `command_log`.
    pub record_commands: std::sync::Arc<std::sync::atomic::AtomicBool>,
    /// Robots that ignore commands and never answer (a dead WiFi link).
    pub silent: std::sync::Arc<std::sync::Mutex<Vec<usize>>>,
    /// Robots left out of the mocap frames (occluded markers).
    pub hidden: std::sync::Arc<std::sync::Mutex<Vec<usize>>>,
    cfg: LabConfig,
    world: World,
    mocap: Mocap,
    /// Sends the stream; with NatNet, also Motive's command socket.
    mocap_socket: UdpSocket,
    /// The NatNet server, when the lab streams NatNet.
    natnet: Option<NatNetServer>,
    robot_sockets: Vec<UdpSocket>,
    /// The live view of the true world, when served.
    live: Option<super::live::LabView>,
}

impl Lab {
    /// Validates the config and binds every socket.
    pub async fn bind(cfg: LabConfig) -> Result<Lab, LabError> {
        cfg.validate()?;
        let mut robot_sockets = Vec::with_capacity(cfg.robots.len());
        for r in &cfg.robots {
            let s = UdpSocket::bind(r.address)
                .await
                .map_err(|source| LabError::Bind {
                    addr: r.address,
                    source,
                })?;
            robot_sockets.push(s);
        }
        let from: SocketAddr = match (&cfg.natnet, cfg.mocap_to.is_ipv4()) {
            (Some(n), _) => n.command,
            (None, true) => "127.0.0.1:0".parse().unwrap(),
            (None, false) => "[::1]:0".parse().unwrap(),
        };
        let mocap_socket = UdpSocket::bind(from)
            .await
            .map_err(|source| LabError::Bind { addr: from, source })?;
        let robots = cfg
            .robots
            .iter()
            .map(|r| SimRobot {
                name: r.name.clone(),
                kind: r.kind,
                pose: r.pose,
                plant: r.plant.unwrap_or(Plant::nominal(r.kind)),
                command: WheelCommand::STOP,
                wheel: [0.0, 0.0],
            })
            .collect();
        Ok(Lab {
            mocap_paused: Default::default(),
            command_log: Default::default(),
            record_commands: Default::default(),
            silent: Default::default(),
            hidden: Default::default(),
            world: World::new(cfg.world, robots),
            mocap: Mocap::new(cfg.mocap, cfg.seed),
            natnet: cfg.natnet.map(|n| NatNetServer {
                version: n.version.version(),
                up: n.up_axis,
                names: cfg.robots.iter().map(|r| r.name.clone()).collect(),
                data_port: cfg.mocap_to.port(),
            }),
            cfg,
            mocap_socket,
            robot_sockets,
            live: None,
        })
    }

    /// The addresses the robots actually listen on (port 0 resolved).
    pub fn robot_addresses(&self) -> Vec<SocketAddr> {
        self.robot_sockets
            .iter()
            .map(|s| s.local_addr().expect("bound socket has an address"))
            .collect()
    }

    /// The lab's configuration.
    pub fn config(&self) -> &LabConfig {
        &self.cfg
    }

    /// Where the NatNet server answers commands (its bound address), when
    /// the lab streams NatNet.
    pub fn natnet_command(&self) -> Option<SocketAddr> {
        self.natnet.as_ref()?;
        self.mocap_socket.local_addr().ok()
    }

    /// Shows the true world on `view` while the lab runs
    /// (`sim::live`).
    pub fn serve_live(&mut self, view: std::sync::Arc<crate::live::LiveView>) {
        self.live = Some(super::live::LabView::new(view, &self.world));
    }

    /// The world, for inspection.
    pub fn world(&self) -> &World {
        &self.world
    }

    /// Runs until `stop` resolves (or its sender is dropped).
    pub async fn run(mut self, mut stop: tokio::sync::watch::Receiver<bool>) -> LabStats {
        let dt = 1.0 / self.cfg.physics_hz;
        let wall_dt = std::time::Duration::from_secs_f64(dt / self.cfg.speed);
        let mut ticker = tokio::time::interval(std::time::Duration::from_millis(1).max(wall_dt));
        ticker.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Skip);
        let start = tokio::time::Instant::now();
        let mut stats = LabStats::default();
        let mut buf = [0u8; 512];
        loop {
            tokio::select! {
                _ = ticker.tick() => {}
                changed = stop.changed() => {
                    if changed.is_err() || *stop.borrow() {
                        break;
                    }
                }
            }
            // Commands that arrived: apply and answer, like the firmware.
            let silent = self.silent.lock().map(|s| s.clone()).unwrap_or_default();
            for (k, sock) in self.robot_sockets.iter().enumerate() {
                while let Ok((len, from)) = sock.try_recv_from(&mut buf) {
                    if silent.contains(&k) {
                        continue;
                    }
                    match command::decode(&buf[..len]) {
                        Ok(cmd) => {
                            let applied = WheelCommand {
                                left: cmd.left.clamp(-250, 250),
                                right: cmd.right.clamp(-250, 250),
                            };
                            self.world.set_command(k, applied);
                            stats.commands += 1;
                            if self
                                .record_commands
                                .load(std::sync::atomic::Ordering::Relaxed)
                            {
                                if let Ok(mut log) = self.command_log.lock() {
                                    log.push((self.world.time, k, applied));
                                }
                            }
                            if is_loopback(&from) {
                                let _ = sock.try_send_to(command::encode(applied).as_bytes(), from);
                            }
                        }
                        Err(_) => stats.bad_commands += 1,
                    }
                }
            }
            if let Some(server) = &self.natnet {
                answer_natnet(server, &self.mocap_socket, &mut buf);
            }
            // Catch the world up with the (scaled) wall clock.
            let due = start.elapsed().as_secs_f64() * self.cfg.speed;
            let hidden = self.hidden.lock().map(|h| h.clone()).unwrap_or_default();
            let mut steps = 0;
            while self.world.time + dt <= due && steps < 200 {
                let falls = self.world.falls.len();
                self.world.step(dt);
                steps += 1;
                let paused = self.mocap_paused.load(std::sync::atomic::Ordering::Relaxed);
                if let Some(frame) = self.mocap.poll(&self.world).filter(|_| !paused) {
                    if let Some(server) = &self.natnet {
                        let poses: Vec<Option<Pose>> = frame
                            .poses
                            .iter()
                            .enumerate()
                            .map(|(k, p)| p.filter(|_| !hidden.contains(&k)))
                            .collect();
                        if let Ok(d) = server.frame(frame.number, self.world.time, &poses, false) {
                            let _ = self.mocap_socket.try_send_to(&d, self.cfg.mocap_to);
                        }
                    } else {
                        let objects: Vec<vicon::ViconObject> = frame
                            .poses
                            .iter()
                            .zip(&self.world.robots)
                            .enumerate()
                            .filter(|(k, _)| !hidden.contains(k))
                            .filter_map(|(_, (p, r))| {
                                p.map(|p| vicon::ViconObject::from_pose(&r.name, &p))
                            })
                            .collect();
                        for d in vicon::encode_frame(frame.number, &objects) {
                            let _ = self.mocap_socket.try_send_to(&d, self.cfg.mocap_to);
                        }
                    }
                    stats.frames += 1;
                }
                for &(t, k) in &self.world.falls[falls..] {
                    tracing::warn!(
                        "sim lab: {} fell into the gap at t={t:.2} s (x = {:.3} m)",
                        self.world.robots[k].name,
                        self.world.robots[k].pose.x
                    );
                }
            }
            if let Some(live) = &mut self.live {
                live.publish(&self.world);
            }
        }
        stats.sim_time = self.world.time;
        stats.hard_collisions = self.world.hard_collisions;
        stats.latches = self.world.latches.len();
        stats.last_commands = self.world.robots.iter().map(|r| r.command).collect();
        let name = |k: usize| self.world.robots[k].name.clone();
        stats.pop_outs = self
            .world
            .pop_log
            .iter()
            .map(|&(t, [a, b])| (t, [name(a), name(b)]))
            .collect();
        stats.falls = self
            .world
            .falls
            .iter()
            .map(|&(t, k)| (t, name(k)))
            .collect();
        stats.final_poses = self.world.robots.iter().map(|r| r.pose).collect();
        stats
    }
}

/// Answers the NatNet requests waiting on the server's command socket, as
/// Motive does: SERVERINFO to NAT_CONNECT, MODELDEF to
/// NAT_REQUEST_MODELDEF; keep-alives and anything else get no answer. Only
/// loopback peers are answered.
fn answer_natnet(server: &NatNetServer, socket: &UdpSocket, buf: &mut [u8]) {
    while let Ok((len, from)) = socket.try_recv_from(buf) {
        if !is_loopback(&from) || len < 2 {
            continue;
        }
        let reply = match u16::from_le_bytes([buf[0], buf[1]]) {
            natnet::NAT_CONNECT => server.server_info(),
            natnet::NAT_REQUEST_MODELDEF => server.model_def(),
            _ => continue,
        };
        if let Ok(r) = reply {
            let _ = socket.try_send_to(&r, from);
        }
    }
}

/// Lab robots at the given start poses: named `p11`, `p12`, … on
/// `127.0.0.11:port`, `127.0.0.12:port`, … (port 0: any), robots
/// `0..pilots` pilots, the rest non-pilots.
pub fn demo_robots(starts: &[Pose], pilots: usize, port: u16) -> Vec<LabRobot> {
    starts
        .iter()
        .enumerate()
        .map(|(k, p)| LabRobot {
            name: format!("p{}", 11 + k),
            kind: if k < pilots {
                RobotKind::Pilot
            } else {
                RobotKind::NonPilot
            },
            address: SocketAddr::from(([127, 0, 0, 11 + (k % 200) as u8], port)),
            pose: *p,
            plant: None,
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn config(mocap_to: SocketAddr, robots: Vec<LabRobot>) -> LabConfig {
        LabConfig {
            mocap_to,
            physics_hz: 1000.0,
            speed: 1.0,
            seed: 1,
            world: WorldParams::default(),
            mocap: MocapParams {
                occlusion: 0.0,
                ..MocapParams::default()
            },
            natnet: None,
            robots,
        }
    }

    #[test]
    fn refuses_addresses_off_loopback() {
        let robots = demo_robots(&[Pose::default()], 0, 0);
        let c = config("10.0.0.5:51001".parse().unwrap(), robots.clone());
        assert!(matches!(c.validate(), Err(LabError::NotLoopback(_))));
        let mut r = robots;
        r[0].address = "192.168.1.20:47000".parse().unwrap();
        let c = config("127.0.0.1:51001".parse().unwrap(), r);
        assert!(matches!(c.validate(), Err(LabError::NotLoopback(_))));
    }

    /// Over real loopback sockets: Vicon frames arrive and decode to the
    /// robots' poses; a command line is answered with the applied values and
    /// the robot then moves; garbage is counted, not applied.
    #[tokio::test(flavor = "current_thread")]
    async fn speaks_vicon_and_the_firmware_protocol() {
        let station = UdpSocket::bind("127.0.0.1:0").await.unwrap();
        let starts = [Pose::new(0.0, 0.0, 0.0), Pose::new(0.2, 0.1, 1.0)];
        let mut robots = demo_robots(&starts, 0, 0);
        for r in &mut robots {
            r.address = "127.0.0.1:0".parse().unwrap();
        }
        let lab = Lab::bind(config(station.local_addr().unwrap(), robots))
            .await
            .unwrap();
        let addrs = lab.robot_addresses();
        let (tx, rx) = tokio::sync::watch::channel(false);
        let handle = tokio::spawn(lab.run(rx));

        let mut buf = [0u8; 512];
        let mut assembler = vicon::FrameAssembler::new(vec!["p11".into(), "p12".into()]);
        let first = loop {
            let (len, _) = tokio::time::timeout(
                std::time::Duration::from_secs(2),
                station.recv_from(&mut buf),
            )
            .await
            .expect("mocap frames arrive")
            .unwrap();
            assert_eq!(len, vicon::PADDED_SIZE);
            if let Some(f) = assembler.push(vicon::decode(&buf[..len]).unwrap()).pop() {
                break f;
            }
        };
        assert!(first.complete);
        let p12 = first
            .objects
            .iter()
            .find(|o| o.name == "p12")
            .unwrap()
            .pose()
            .unwrap();
        assert!(p12.distance(&starts[1]) < 0.002);

        // drive p11 forward
        station.send_to(b"0150,0150\n", addrs[0]).await.unwrap();
        let (len, from) = tokio::time::timeout(
            std::time::Duration::from_secs(2),
            station.recv_from(&mut buf),
        )
        .await
        .unwrap()
        .unwrap();
        // mocap datagrams keep coming; skip them until the robot's answer
        let mut answer = (len, from);
        while answer.1 != addrs[0] {
            answer = station.recv_from(&mut buf).await.unwrap();
        }
        assert_eq!(&buf[..answer.0], b"0150,0150\n");
        station.send_to(b"garbage", addrs[1]).await.unwrap();
        tokio::time::sleep(std::time::Duration::from_millis(400)).await;
        // drain what queued up during the sleep; the newest frame counts
        let mut moved = None;
        while let Ok((len, _)) = station.try_recv_from(&mut buf) {
            if len == vicon::PADDED_SIZE {
                if let Some(f) = assembler.push(vicon::decode(&buf[..len]).unwrap()).pop() {
                    moved = Some(f);
                }
            }
        }
        let moved = moved.expect("frames kept coming");
        let p11 = moved
            .objects
            .iter()
            .find(|o| o.name == "p11")
            .unwrap()
            .pose()
            .unwrap();
        assert!(p11.x > 0.01, "p11 should have driven forward: {p11:?}");
        tx.send(true).unwrap();
        let stats = handle.await.unwrap();
        assert_eq!(stats.commands, 1);
        assert_eq!(stats.bad_commands, 1);
        assert!(stats.frames > 10);
    }
}
