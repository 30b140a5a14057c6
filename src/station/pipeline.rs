//! The station's decisions, without sockets or clocks: what the live
//! daemon and `replay` both run, so that the same datagrams at the same
//! times give the same wheel commands.
//!
//! Vicon bytes → `wire::vicon::decode` → `FrameAssembler` → `Supervisor`
//! → `Mission::tick` (Alg. 3 and the other stages) → Eq. 10 → held robots
//! stopped.
//! Time comes in as seconds since the station started.

use super::{StationError, StationOutcome, StationStats, TICK_WINDOW};
use crate::calibrate::sweep::Sweep;
use crate::config::LabConfig;
use crate::control::{ConfigurationController, TickReport};
use crate::drive::{wheel_commands, PwmWeights, StartupLearner, WheelCommand};
use crate::geometry::Pose;
use crate::mission::{Mission, MissionEvent, StageStatus};
use crate::robot::RobotSpec;
use crate::safety::{HoldReason, Supervisor};
use crate::stats::percentile;
use crate::wire::vicon;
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
    /// Vicon FrameNumber.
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

/// The station's state between events.
pub struct Pipeline {
    cfg: LabConfig,
    names: Vec<String>,
    specs: Vec<RobotSpec>,
    weights: PwmWeights,
    safety: Supervisor,
    assembler: vicon::FrameAssembler,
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
    frame_times: VecDeque<f64>,
    tick_times: VecDeque<f64>,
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
                mu_v: cfg.control.mu_v,
                mu_omega: cfg.control.mu_omega,
            },
            safety: Supervisor::new(cfg.safety, vec![Pose::default(); n]),
            assembler: vicon::FrameAssembler::new(names.clone()),
            mission: None,
            sweep: None,
            first_frame: None,
            startup: StartupLearner::new(
                cfg.control.startup,
                specs.iter().map(|s| s.calibration).collect(),
                cfg.goal.body_side,
            ),
            sent: vec![WheelCommand::STOP; n],
            frame_times: VecDeque::new(),
            tick_times: VecDeque::with_capacity(TICK_WINDOW),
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
        run: &std::collections::BTreeMap<String, String>,
        cfg: &LabConfig,
    ) -> Result<Self, StationError> {
        match (run.get("command").map(String::as_str), run.get("robot")) {
            (Some(crate::calibrate::SWEEP_COMMAND), Some(robot)) => Self::sweep(cfg, robot),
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
    /// a valid Vicon datagram; otherwise the frames it completes, each with
    /// its tick.
    pub fn datagram(
        &mut self,
        t: f64,
        from: SocketAddr,
        bytes: &[u8],
    ) -> Result<Vec<FrameStep>, StationError> {
        self.stats.datagrams += 1;
        if !super::mocap_allowed(&self.cfg, from.ip()) {
            self.stats.dropped_source += 1;
            if self.stats.dropped_source.is_power_of_two() {
                tracing::warn!(
                    "ignored a mocap datagram from {from}: not in mocap_allow ({} so far)",
                    self.stats.dropped_source
                );
            }
            return Ok(Vec::new());
        }
        let d = match vicon::decode(bytes) {
            Ok(d) => d,
            Err(e) => {
                self.stats.dropped_malformed += 1;
                if self.stats.dropped_malformed.is_power_of_two() {
                    tracing::warn!(
                        "dropped a mocap datagram from {from}: {e} ({} so far)",
                        self.stats.dropped_malformed
                    );
                }
                return Ok(Vec::new());
            }
        };
        let mut steps = Vec::new();
        for frame in self.assembler.push(d) {
            steps.push(self.frame(t, frame)?);
        }
        self.stats.late = self.assembler.late;
        Ok(steps)
    }

    fn frame(&mut self, t: f64, frame: vicon::AssembledFrame) -> Result<FrameStep, StationError> {
        let n = self.len();
        self.stats.frames += 1;
        let (poses, unknown) = self.assembler.poses(&frame);
        self.stats.unknown_objects += unknown;
        self.safety.observe(t, &poses);
        self.frame_times.push_back(t);
        while self.frame_times.front().is_some_and(|f| t - f > 1.0) {
            self.frame_times.pop_front();
        }
        let mut step = FrameStep {
            t,
            frame_number: frame.frame_number,
            complete: frame.complete,
            poses,
            tick: None,
        };
        if self.sweep.is_some() {
            self.sweep_tick(&mut step);
            return Ok(step);
        }
        if self.mission.is_none() && (0..n).all(|k| self.safety.age(k, t).is_finite()) {
            self.mission = Some(Mission::new(
                self.cfg.mission.clone(),
                self.cfg.goal_settings()?,
                self.specs.clone(),
                self.cfg.control,
            ));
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
        let tick_time_s = t0.elapsed().as_secs_f64();
        if self.tick_times.len() == TICK_WINDOW {
            self.tick_times.pop_front();
        }
        self.tick_times.push_back(tick_time_s);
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
            if e.kind == "stage-warning" {
                tracing::warn!("{}", e.detail);
            } else {
                tracing::info!("{}", e.detail);
            }
        }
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
            if e.kind == crate::calibrate::sweep::event::STEP {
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
        let mut sorted: Vec<f64> = self.tick_times.iter().copied().collect();
        sorted.sort_by(|a, b| a.total_cmp(b));
        let (connected, total) = self.pairs();
        let robots: Vec<serde_json::Value> = (0..self.len())
            .map(|k| {
                serde_json::json!({
                    "name": self.names[k],
                    "start_up_pwm": self.specs[k].calibration.m_min,
                    "pose_age_s": self.safety.age(k, t),
                    "answers": self.stats.answers_per_robot[k],
                    "link_lost": self.safety.link_lost(k, t),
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
            "tick_p50_s": percentile(&sorted, 0.5).unwrap_or(0.0),
            "tick_p99_s": percentile(&sorted, 0.99).unwrap_or(0.0),
            "qp_fallbacks": self.stats.qp_fallbacks,
            "dropped_datagrams": self.stats.dropped_malformed + self.stats.dropped_source,
            "robots": robots,
        })
    }

    /// How the run ended.
    pub fn outcome(&self) -> StationOutcome {
        let mut sorted: Vec<f64> = self.tick_times.iter().copied().collect();
        sorted.sort_by(|a, b| a.total_cmp(b));
        let mut stats = self.stats.clone();
        stats.tick_p50 = percentile(&sorted, 0.5).unwrap_or(0.0);
        stats.tick_p99 = percentile(&sorted, 0.99).unwrap_or(0.0);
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
