//! The station's decisions, without sockets or clocks: what the live
//! daemon and `replay` both run, so that the same datagrams at the same
//! times give the same wheel commands.
//!
//! Mocap bytes → `wire::mocap::MocapSource` (Vicon or NatNet) → `Supervisor`
//! → `Mission::tick` (Alg. 3 and the other stages) → Eq. 10 → held robots
//! stopped.
//! Time comes in as seconds since the station started.

use super::{StationError, StationOutcome, StationStats, TICK_WINDOW};
use crate::calibrate::sweep::Sweep;
use crate::config::LabConfig;
use crate::control::{ConfigurationController, Role, TickReport};
use crate::drive::{wheel_commands, PwmWeights, StartupLearner, WheelCommand};
use crate::events::EventKind;
use crate::geometry::Pose;
use crate::mission::{Mission, MissionEvent, StageStatus};
use crate::robot::RobotSpec;
use crate::safety::{HoldReason, Supervisor};
use crate::stats::p50_p99;
use crate::wire::mocap::{MocapError, MocapFrame, MocapNotice, MocapSource};
use crate::wire::natnet::NatNetError;
use std::collections::VecDeque;
use std::net::SocketAddr;

/// During a sweep, other robots seen this recently (s) are kept clear of;
/// a robot taken off the floor stops counting after this long.
const OTHERS_SEEN_WITHIN: f64 = 1.0;

/// One motion-capture frame handed on by the assembler, and the tick it
/// caused (none until every robot has been seen once).
#[derive(Debug, Clone, PartialEq)]
pub struct FrameStep {
    /// Station time the frame completed, s.
    pub t: f64,
    /// The mocap's frame number.
    pub frame_number: u32,
    /// Whether every configured robot's datagram arrived.
    pub complete: bool,
    /// This frame's pose of each robot (`None`: occluded or missing), m/rad.
    pub poses: Vec<Option<Pose>>,
    /// The controller tick on this frame.
    pub tick: Option<TickStep>,
}

/// One controller tick: what it decided and what was sent.
#[derive(Debug, Clone, PartialEq)]
pub struct TickStep {
    /// Wheel command per robot, after the safety holds.
    pub commands: Vec<WheelCommand>,
    /// Why each held robot was held.
    pub holds: Vec<Option<HoldReason>>,
    /// The controller's report (pairs, busy flags, QP status and time).
    pub report: TickReport,
    /// Mission stages that started, finished or failed on this tick.
    pub events: Vec<MissionEvent>,
    /// Each robot's start-up PWM (M_min) the Eq. 10 mapping used, as
    /// learned so far (`drive::startup`).
    pub start_up_pwm: Vec<i32>,
    /// Wall time the tick took, s (diagnostic; not part of the decisions).
    pub tick_time_s: f64,
}

/// NatNet frames dropped while the handshake is under way before the drops
/// are warned about (about a second of a 120 Hz stream).
const UNREADY_QUIET: u64 = 128;

/// The station's clock, lent to the QP to time its solves
/// (`qp::Stopwatch`): seconds since its first reading.
fn station_clock() -> f64 {
    static EPOCH: std::sync::OnceLock<std::time::Instant> = std::sync::OnceLock::new();
    EPOCH
        .get_or_init(std::time::Instant::now)
        .elapsed()
        .as_secs_f64()
}

/// A mocap source's news in the log: which NatNet server answered (with a
/// warning when it streams to another port than the station listens on),
/// and which robots its model definitions lack.
pub(crate) fn log_notice(n: &MocapNotice, listen_port: u16) {
    match n {
        MocapNotice::Server {
            server,
            version,
            data_port,
        } => {
            tracing::info!(
                "NatNet server `{server}` speaks bitstream {version}, streams to port {data_port}"
            );
            if *data_port != listen_port {
                tracing::warn!("the NatNet server streams to port {data_port} but network.mocap_listen is on port {listen_port}");
            }
        }
        MocapNotice::Models {
            rigid_bodies,
            missing,
        } => {
            if missing.is_empty() {
                tracing::info!(
                    "NatNet model definitions: {rigid_bodies} rigid bodies, every robot among them"
                );
            } else {
                tracing::warn!("NatNet model definitions ({rigid_bodies} rigid bodies) have no rigid body named {}", missing.join(", "));
            }
        }
    }
}

/// The station's state between events.
pub struct Pipeline {
    cfg: LabConfig,
    names: Vec<String>,
    specs: Vec<RobotSpec>,
    weights: PwmWeights,
    safety: Supervisor,
    mocap: MocapSource,
    /// An unsupported NatNet version was logged (once per run).
    version_refused: bool,
    /// Built when every robot has been seen once.
    mission: Option<Mission>,
    /// Instead of the mission: the calibration sweep of one robot (its
    /// index); every other robot is sent stops.
    sweep: Option<(usize, Sweep)>,
    first_frame: Option<f64>,
    /// The start-up PWM learned online (`drive::startup`).
    startup: StartupLearner,
    /// What every robot holds now: the last commands sent.
    sent: Vec<WheelCommand>,
    /// Every robot's role in the last tick (`control::role`; empty before
    /// the first, and on ticks that only keep pairs together).
    roles: Vec<Role>,
    frame_times: VecDeque<f64>,
    tick_times: VecDeque<f64>,
    /// The newest frame observed and not yet ticked (`tick_newest`).
    newest: Option<FrameStep>,
    /// Counters of the run.
    pub stats: StationStats,
}

impl Pipeline {
    /// A pipeline for a validated configuration.
    pub fn new(cfg: &LabConfig) -> Result<Self, StationError> {
        cfg.validate()?;
        let specs = cfg.specs();
        let names: Vec<String> = specs.iter().map(|s| s.name.clone()).collect();
        let n = names.len();
        Ok(Pipeline {
            cfg: cfg.clone(),
            weights: PwmWeights {
                mu_v: cfg.control.pwm.mu_v,
                mu_omega: cfg.control.pwm.mu_omega,
            },
            safety: Supervisor::new(cfg.safety, vec![Pose::default(); n]),
            mocap: MocapSource::new(cfg.network.mocap, names.clone(), cfg.network.natnet.up_axis),
            version_refused: false,
            mission: None,
            sweep: None,
            first_frame: None,
            startup: StartupLearner::new(
                cfg.control.startup,
                specs.iter().map(|s| s.calibration).collect(),
                cfg.goal.body_side,
            ),
            sent: vec![WheelCommand::STOP; n],
            roles: Vec::new(),
            frame_times: VecDeque::new(),
            tick_times: VecDeque::with_capacity(TICK_WINDOW),
            newest: None,
            stats: StationStats {
                answers_per_robot: vec![0; n],
                ..StationStats::default()
            },
            names,
            specs,
        })
    }

    /// A pipeline that runs the calibration sweep of `robot` (paper Sec.
    /// V-A, `[calibrate]`) instead of the mission. The configuration needs
    /// `safety.arena`: a sweep drives a robot open-loop.
    pub fn sweep(cfg: &LabConfig, robot: &str) -> Result<Self, StationError> {
        let mut pipe = Self::new(cfg)?;
        use crate::config::invalid;
        let k = pipe.names.iter().position(|n| n == robot).ok_or_else(|| {
            invalid(
                "robot",
                format!(
                    "no robot named `{robot}` (configured: {})",
                    pipe.names.join(", ")
                ),
            )
        })?;
        if cfg.safety.arena.is_none() {
            return Err(invalid(
                "safety.arena",
                "a calibration sweep needs an arena: set [[x_min, y_min], [x_max, y_max]]",
            )
            .into());
        }
        let spec = &pipe.specs[k];
        let sweep = Sweep::new(
            pipe.names.clone(),
            k,
            cfg.calibrate.clone(),
            spec.calibration,
            cfg.safety.arena,
        );
        pipe.sweep = Some((k, sweep));
        Ok(pipe)
    }

    /// The pipeline a recording was made with: the sweep for a
    /// `calibrate-sweep` recording (its `robot` metadata), else the mission.
    pub fn for_recording(
        run: &crate::record::RunMetadata,
        cfg: &LabConfig,
    ) -> Result<Self, StationError> {
        match (run.command.as_str(), run.robot.as_deref()) {
            (crate::calibrate::SWEEP_COMMAND, Some(robot)) => Self::sweep(cfg, robot),
            _ => Self::new(cfg),
        }
    }

    /// The robots' names (mocap object names), in configuration order.
    pub fn names(&self) -> &[String] {
        &self.names
    }

    /// Number of robots.
    pub fn len(&self) -> usize {
        self.names.len()
    }

    /// Whether no robot is configured (never: the configuration needs one).
    pub fn is_empty(&self) -> bool {
        self.names.is_empty()
    }

    /// One mocap datagram received at `t` from `from`: dropped (counted,
    /// warned at powers of two) if it is from a source not allowed or is not
    /// a valid Vicon datagram; otherwise the frames it completes (and one
    /// left waiting by [`datagram_queued`](Self::datagram_queued)), the
    /// newest with its tick and any older one without.
    pub fn datagram(
        &mut self,
        t: f64,
        from: SocketAddr,
        bytes: &[u8],
    ) -> Result<Vec<FrameStep>, StationError> {
        let mut steps = self.datagram_queued(t, from, bytes);
        steps.extend(self.tick_newest()?);
        Ok(steps)
    }

    /// One mocap datagram received at `t` while more were already waiting
    /// (the station is behind): the frames it completes are observed (poses,
    /// safety, frame rate) but not ticked. The newest waits for the next
    /// [`tick_newest`](Self::tick_newest); the frames it supersedes are
    /// returned without a tick and counted in `stats.skipped_frames`, so a
    /// slow tick never makes the next one later still.
    pub fn datagram_queued(&mut self, t: f64, from: SocketAddr, bytes: &[u8]) -> Vec<FrameStep> {
        self.stats.datagrams += 1;
        if !super::mocap_allowed(&self.cfg, from.ip()) {
            self.stats.dropped_source += 1;
            if self.stats.dropped_source.is_power_of_two() {
                tracing::warn!(
                    "ignored a mocap datagram from {from}: not in mocap_allow ({} so far)",
                    self.stats.dropped_source
                );
            }
            return Vec::new();
        }
        let input = match self.mocap.push(bytes) {
            Ok(i) => i,
            Err(e) => {
                self.drop_datagram(from, &e);
                return Vec::new();
            }
        };
        if let Some(n) = &input.notice {
            log_notice(n, self.cfg.network.mocap_listen.port());
        }
        let mut superseded = Vec::new();
        for frame in input.frames {
            let step = self.observe(t, frame);
            if let Some(old) = self.newest.replace(step) {
                self.stats.skipped_frames += 1;
                superseded.push(old);
            }
        }
        self.stats.late = self.mocap.late();
        superseded
    }

    /// Ticks the controller (or the sweep) on the newest frame observed and
    /// not yet ticked, if there is one.
    pub fn tick_newest(&mut self) -> Result<Option<FrameStep>, StationError> {
        match self.newest.take() {
            Some(step) => self.tick(step).map(Some),
            None => Ok(None),
        }
    }

    /// A datagram that gave nothing, counted and warned at powers of two:
    /// a protocol's refusal (an unsupported NatNet version) is logged at
    /// once, the first time.
    fn drop_datagram(&mut self, from: SocketAddr, e: &MocapError) {
        let count = self.stats.drop_counter(e);
        *count += 1;
        if let MocapError::NatNet(NatNetError::UnsupportedVersion { .. }) = e {
            if !self.version_refused {
                self.version_refused = true;
                tracing::error!("{e}: its frames are dropped until it speaks one of them");
            }
        } else if count.is_power_of_two() {
            if !e.is_unready() {
                tracing::warn!("dropped a mocap datagram from {from}: {e} ({count} so far)");
            } else if *count < UNREADY_QUIET {
                // the handshake takes a few frames
                tracing::debug!("dropped a mocap datagram from {from}: {e} ({count} so far)");
            } else {
                tracing::warn!(
                    "dropped a mocap datagram from {from}: {e} ({count} so far): does Motive answer on network.natnet.server ({})?",
                    self.cfg.network.natnet.server
                );
            }
        }
    }

    /// The mocap protocol this pipeline decodes.
    pub fn mocap_kind(&self) -> crate::wire::mocap::MocapKind {
        self.mocap.kind()
    }

    /// The requests the mocap source needs sent to its server at `t`
    /// (NatNet's handshake and keep-alive; none for Vicon).
    pub fn mocap_requests(&mut self, t: f64) -> Vec<Vec<u8>> {
        self.mocap.due_requests(t)
    }

    /// A frame's poses into the safety supervisor and the frame rate.
    fn observe(&mut self, t: f64, frame: MocapFrame) -> FrameStep {
        self.stats.frames += 1;
        let poses = frame.poses;
        self.stats.unknown_objects += frame.unknown_objects;
        self.safety.observe(t, &poses);
        self.frame_times.push_back(t);
        while self.frame_times.front().is_some_and(|f| t - f > 1.0) {
            self.frame_times.pop_front();
        }
        FrameStep {
            t,
            frame_number: frame.frame_number,
            complete: frame.complete,
            poses,
            tick: None,
        }
    }

    /// The decisions on one observed frame: the mission's tick (built once
    /// every robot has been seen), or the sweep's.
    fn tick(&mut self, mut step: FrameStep) -> Result<FrameStep, StationError> {
        let (n, t) = (self.len(), step.t);
        if self.sweep.is_some() {
            self.sweep_tick(&mut step);
            return Ok(step);
        }
        if self.mission.is_none() && (0..n).all(|k| self.safety.age(k, t).is_finite()) {
            let mut mission = Mission::new(
                self.cfg.mission.clone(),
                self.cfg.goal_settings()?,
                self.specs.clone(),
                self.cfg.control,
            );
            mission.set_stopwatch(Some(station_clock));
            self.mission = Some(mission);
            self.first_frame = Some(t);
            tracing::info!(
                "all {n} robots seen; mission of {} stage(s)",
                self.cfg.mission.stages.len()
            );
        }
        let Some(m) = self.mission.as_mut() else {
            return Ok(step);
        };
        if m.finished() {
            return Ok(step);
        }
        let t0 = std::time::Instant::now();
        let changes = self.startup.observe(t, &step.poses, &self.sent);
        if !changes.is_empty() {
            let m_min = self.startup.m_min();
            for c in &changes {
                self.specs[c.robot].calibration.m_min = c.to;
                tracing::info!(
                    "{}: start-up PWM (M_min) {} -> {} (learned from the mocap)",
                    self.names[c.robot],
                    c.from,
                    c.to
                );
            }
            m.set_start_up_pwm(&m_min);
        }
        let held = self.safety.holds(t, &m.links()).iter().any(Option::is_some);
        let fresh: Vec<bool> = step.poses.iter().map(Option::is_some).collect();
        let out = m.tick(t, self.safety.poses(), &fresh, held)?;
        let mut commands = wheel_commands(&self.specs, &self.weights, &out.commands);
        let holds = self.safety.holds(t, &m.links());
        Supervisor::apply(&holds, &mut commands);
        self.sent.clone_from(&commands);
        self.roles.clone_from(&out.report.roles);
        let tick_time_s = t0.elapsed().as_secs_f64();
        self.stats.ticks += 1;
        self.stats.qp_fallbacks = m
            .controller()
            .map_or(self.stats.qp_fallbacks, |c| c.fallbacks);
        self.safety.commands_sent(t);
        for &k in &out.report.broken {
            if let Some(p) = out.report.pairs.get(k) {
                let [a, b] = p.robots.map(|r| self.names[r].as_str());
                tracing::warn!(
                    "pair {k} ({a}, {b}) came apart in the poses ({:.1} mm): a pop-out (a form stage docks it again)",
                    p.contact_error * 1e3
                );
            }
        }
        for &[r, u] in &out.report.reassigned {
            let [a, b] = [r, u].map(|x| self.names[x].as_str());
            tracing::info!(
                "{a} latched flush into {b}'s goal slot: the two trade slots ({b} takes {a}'s)"
            );
        }
        for e in &out.events {
            if matches!(e.kind, EventKind::StageWarning | EventKind::PlacePilot) {
                tracing::warn!("{}", e.detail);
            } else {
                tracing::info!("{}", e.detail);
            }
        }
        self.tick_took(tick_time_s);
        step.tick = Some(TickStep {
            commands,
            holds,
            report: out.report,
            events: out.events,
            start_up_pwm: self.startup.m_min(),
            tick_time_s,
        });
        Ok(step)
    }

    /// Keeps a tick's wall time for the percentiles, and counts (and warns
    /// at powers of two) a tick longer than `safety.tick_budget` of the
    /// frame period measured over the last second.
    fn tick_took(&mut self, tick_time_s: f64) {
        if self.tick_times.len() == TICK_WINDOW {
            self.tick_times.pop_front();
        }
        self.tick_times.push_back(tick_time_s);
        if let Some(period) = self.frame_period() {
            let budget = self.cfg.safety.tick_budget * period;
            if tick_time_s > budget {
                self.stats.slow_ticks += 1;
                if self.stats.slow_ticks.is_power_of_two() {
                    tracing::warn!(
                        "a tick took {:.2} ms, over safety.tick_budget ({:.0} % of the {:.2} ms frame period): the station skips frames to keep up ({} slow ticks, {} frames skipped so far)",
                        tick_time_s * 1e3,
                        self.cfg.safety.tick_budget * 100.0,
                        period * 1e3,
                        self.stats.slow_ticks,
                        self.stats.skipped_frames
                    );
                }
            }
        }
    }

    /// The mean frame period over the last second, s (`None` before two
    /// frames).
    fn frame_period(&self) -> Option<f64> {
        let (first, last) = (self.frame_times.front()?, self.frame_times.back()?);
        let gaps = self.frame_times.len().checked_sub(1).filter(|&g| g > 0)?;
        Some((last - first) / gaps as f64).filter(|p| *p > 0.0)
    }

    /// One frame of the calibration sweep: the swept robot's command, stops
    /// to the others, the safety holds on top.
    fn sweep_tick(&mut self, step: &mut FrameStep) {
        let Some((k, sweep)) = self.sweep.as_mut() else {
            return;
        };
        let (k, t) = (*k, step.t);
        if sweep.finished() {
            return;
        }
        let t0 = std::time::Instant::now();
        let seen = self.safety.age(k, t).is_finite();
        if self.first_frame.is_none() && seen {
            self.first_frame = Some(t);
        }
        let holds = self.safety.holds(t, &[]);
        let pose = seen.then(|| self.safety.poses()[k]);
        let others: Vec<(usize, Pose)> = (0..self.names.len())
            .filter(|&j| j != k && self.safety.age(j, t) < OTHERS_SEEN_WITHIN)
            .map(|j| (j, self.safety.poses()[j]))
            .collect();
        let out = sweep.tick(t, pose, holds[k], &others);
        let mut commands = vec![WheelCommand::STOP; self.names.len()];
        commands[k] = out.command;
        Supervisor::apply(&holds, &mut commands);
        self.stats.ticks += 1;
        self.safety.commands_sent(t);
        for e in &out.events {
            if e.kind == EventKind::CalibrateStep {
                tracing::debug!("{}: {}", e.kind, e.detail);
            } else {
                tracing::info!("{}: {}", e.kind, e.detail);
            }
        }
        step.tick = Some(TickStep {
            commands,
            holds,
            report: TickReport::default(),
            events: out.events,
            start_up_pwm: self.specs.iter().map(|s| s.calibration.m_min).collect(),
            tick_time_s: t0.elapsed().as_secs_f64(),
        });
    }

    /// Robot `robot` answered at `t`.
    pub fn answer(&mut self, t: f64, robot: usize) {
        if robot < self.len() {
            self.stats.answers += 1;
            self.stats.answers_per_robot[robot] += 1;
            self.safety.answered(robot, t);
        }
    }

    /// Call between frames: whether a round of stops to every robot is due
    /// at `t` because the mocap stream is gone (counted).
    pub fn blackout_stop_due(&mut self, t: f64) -> bool {
        let due = self.safety.blackout_stop_due(t);
        if due {
            self.stats.blackout_stops += 1;
            self.sent.fill(WheelCommand::STOP);
        }
        due
    }

    /// Sets (`stop`) or clears (`resume`) the operator stop; a resume also
    /// ends a `hold` stage that waits for it.
    pub fn set_operator_stop(&mut self, stop: bool) {
        self.safety.set_operator_stop(stop);
        if !stop {
            if let Some(m) = self.mission.as_mut() {
                m.resume();
            }
            if let Some((_, s)) = self.sweep.as_mut() {
                s.resume();
            }
        }
    }

    /// What the station is doing: `waiting-for-mocap`, the current stage's
    /// kind (`form`, `drive`, …), `done` or `failed`.
    pub fn stage(&self) -> &'static str {
        if let Some((_, s)) = &self.sweep {
            return s.stage_name();
        }
        self.mission
            .as_ref()
            .map_or("waiting-for-mocap", Mission::stage_name)
    }

    /// Whether the mission has ended (every stage done, or one failed).
    pub fn finished(&self) -> bool {
        if let Some((_, s)) = &self.sweep {
            return s.finished();
        }
        self.mission.as_ref().is_some_and(Mission::finished)
    }

    /// The mission, once every robot has been seen.
    pub fn mission(&self) -> Option<&Mission> {
        self.mission.as_ref()
    }

    /// Goal pairs connected, and in all (0, 0 before planning).
    pub fn pairs(&self) -> (usize, usize) {
        self.mission
            .as_ref()
            .and_then(Mission::controller)
            .map_or((0, 0), ConfigurationController::connected)
    }

    /// One line of progress for the log: goal pairs connected, or the
    /// sweep's steps done.
    pub fn progress(&self) -> String {
        match &self.sweep {
            Some((_, s)) => format!(
                "{} step {}/{}",
                s.stage_name(),
                s.completed(),
                s.steps().len()
            ),
            None => {
                let (connected, total) = self.pairs();
                format!("{} pairs {connected}/{total}", self.stage())
            }
        }
    }

    /// The answer to `ctl status` at `t`.
    pub fn status(&self, t: f64) -> serde_json::Value {
        let [tick_p50, tick_p99] = p50_p99(self.tick_times.iter().copied().collect());
        let (connected, total) = self.pairs();
        let robots: Vec<serde_json::Value> = (0..self.len())
            .map(|k| {
                serde_json::json!({
                    "name": self.names[k],
                    "start_up_pwm": self.specs[k].calibration.m_min,
                    "pose_age_s": self.safety.age(k, t),
                    "answers": self.stats.answers_per_robot[k],
                    "link_lost": self.safety.link_lost(k, t),
                    "role": self.roles.get(k).map(ToString::to_string),
                })
            })
            .collect();
        serde_json::json!({
            "ok": true,
            "stage": self.stage(),
            "stage_index": self.mission.as_ref().map(Mission::stage_index),
            "stopped": self.safety.operator_stop(),
            "sweep_steps": self.sweep.as_ref().map(|(_, s)| [s.completed(), s.steps().len()]),
            "pairs_connected": connected,
            "pairs_total": total,
            "frame_rate_hz": self.frame_times.len(),
            "tick_p50_s": tick_p50,
            "tick_p99_s": tick_p99,
            "qp_fallbacks": self.stats.qp_fallbacks,
            "skipped_frames": self.stats.skipped_frames,
            "slow_ticks": self.stats.slow_ticks,
            "dropped_datagrams": self.stats.dropped(),
            "robots": robots,
            "place_pilots": self.mission.as_ref().map(Mission::placements).unwrap_or_default()
                .iter()
                .map(|(name, p)| serde_json::json!({
                    "name": name,
                    "pose": [p.pose.x, p.pose.y, p.pose.theta],
                    "tolerance_m": p.tolerance_m,
                    "tolerance_rad": p.tolerance_rad,
                }))
                .collect::<Vec<_>>(),
        })
    }

    /// How the run ended.
    pub fn outcome(&self) -> StationOutcome {
        let [tick_p50, tick_p99] = p50_p99(self.tick_times.iter().copied().collect());
        let mut stats = self.stats.clone();
        stats.tick_p50 = tick_p50;
        stats.tick_p99 = tick_p99;
        let m = self.mission.as_ref();
        let formed_at = m.and_then(Mission::first_formed_at);
        StationOutcome {
            formed: formed_at.is_some(),
            time_to_formed: formed_at.map(|f| f - self.first_frame.unwrap_or(f)),
            mission_done: m.is_some_and(|m| m.status() == StageStatus::Done)
                || self.sweep.as_ref().is_some_and(|(_, s)| s.finished()),
            failure: m.and_then(Mission::failure).map(str::to_string),
            stages: m.map(|m| m.results().to_vec()).unwrap_or_default(),
            pairs: self.pairs(),
            sweep_steps: self
                .sweep
                .as_ref()
                .map(|(_, s)| (s.completed(), s.steps().len())),
            stats,
            recording: None,
        }
    }
}

#[cfg(test)]
mod tests;
