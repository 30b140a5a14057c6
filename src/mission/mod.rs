//! Missions: stages run in order (paper Sec. V-B, Fig. 6) — couple into a
//! configuration, traverse as one assembly, decouple, go about individual
//! tasks. Pure like the control core: poses and time come in as values,
//! (v, ω) per robot goes out.
//!
//! - `form`: Alg. 3 on a goal (a new plan from the poses at the stage's start).
//! - `drive`: the assembly translates along its heading (a rigid assembly of
//!   parallel-axle robots can do nothing else); every robot, pilots included,
//!   gets the same target and the maintenance QP keeps every connected pair.
//! - `decouple`: see [`motion::Decouple`]; done when every two robots'
//!   bodies are `distance_m` apart, and then all stop at once.
//! - `goto`: each named robot to its pose (Eq. 2 docking approach, no
//!   collision avoidance).
//! - `hold`: all stopped for a time or until `ctl resume`.
//!
//! A stage that runs out of time fails the mission; every robot then stops.
//! Time with a robot held by a safety rule does not count against a stage.

pub mod config;
pub mod motion;

pub use config::{MissionConfig, StageConfig, StageKind};

use crate::control::align::{Approach, End};
use crate::control::{
    ConfigurationController, ControlError, ControlParams, PairPhase, Placement, TickReport,
};
use crate::events::EventKind;
use crate::geometry::{Pose, RobotBody};
use crate::plan::{Goal, GoalHeading, PilotPins};
use crate::robot::RobotSpec;
use serde::Serialize;

/// How a stage or the whole mission stands.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum StageStatus {
    /// Not started.
    Pending,
    /// Running.
    Running,
    /// Finished.
    Done,
    /// Ran out of time (or could not start).
    Failed,
}

/// One stage's record, for the run's outcome and the recording.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct StageResult {
    /// Index in `[[mission.stage]]`.
    pub index: usize,
    /// `form`, `drive`, ….
    pub kind: &'static str,
    /// Status.
    pub status: StageStatus,
    /// Station time it started and ended, s.
    pub started_at: Option<f64>,
    /// See `started_at`.
    pub ended_at: Option<f64>,
    /// Why it failed, or what it did.
    pub detail: String,
    /// `drive`: how far the centroid moved along the heading, m.
    pub displacement_m: Option<f64>,
    /// `drive`: largest contact error of a connected pair seen, m.
    pub max_contact_error_m: Option<f64>,
    /// `drive`: connected pairs found broken.
    pub broken_pairs: u64,
}

/// A stage starting, finishing or failing (`EventKind::Stage*`,
/// `MissionDone`).
pub use crate::events::Event as MissionEvent;

/// What one mission tick decided.
#[derive(Debug, Clone, PartialEq)]
pub struct MissionTick {
    /// Command (v, ω) per robot, m/s and rad/s.
    pub commands: Vec<[f64; 2]>,
    /// The controller's report (`form`, `drive`, `hold` with an assembly),
    /// or an empty one.
    pub report: TickReport,
    /// Stages that started, finished or failed this tick.
    pub events: Vec<MissionEvent>,
}

/// The goal settings a `form` stage uses besides its shape (`[goal]`).
#[derive(Debug, Clone, PartialEq)]
pub struct GoalSettings {
    /// Default shape.
    pub shape: String,
    /// Pilot pins.
    pub pins: PilotPins,
    /// Goal heading.
    pub heading: GoalHeading,
    /// Body.
    pub body: RobotBody,
    /// The floor a pilot's own path must stay on (`safety.arena`, m);
    /// `None`: anywhere.
    pub arena: Option<[[f64; 2]; 2]>,
}

impl GoalSettings {
    /// `shape` (or the default), parsed and pinned.
    pub fn goal(&self, shape: Option<&str>) -> Result<Goal, crate::plan::PlanError> {
        let mut g = Goal::parse(shape.unwrap_or(&self.shape), &self.body)?;
        g.pin_pilots(self.pins)?;
        Ok(g)
    }
}

/// Commands, report, and `Some(detail)` when the stage is done.
type StageStep = (Vec<[f64; 2]>, TickReport, Option<String>);

/// Per-stage state.
#[derive(Debug)]
enum Active {
    Form,
    Drive(motion::DrivePlan),
    Decouple(motion::Decouple),
    /// Per robot its target and approach, who has arrived, the stage's gains.
    Goto(Vec<Option<(Pose, Approach)>>, Vec<bool>, Box<ControlParams>),
    Hold,
}

/// A mission being run.
#[derive(Debug)]
pub struct Mission {
    /// Shared, so a tick borrows its stage without copying it.
    cfg: std::sync::Arc<MissionConfig>,
    goal: GoalSettings,
    specs: Vec<RobotSpec>,
    names: Vec<String>,
    base: ControlParams,
    index: usize,
    active: Option<Active>,
    /// Seconds this stage has run with no robot held.
    active_s: f64,
    last_t: Option<f64>,
    resume: bool,
    /// The last `form` stage's controller (its connected pairs are what
    /// `drive` keeps together) ...
    ctl: Option<ConfigurationController>,
    /// Lent to every stage's controller (`set_stopwatch`).
    stopwatch: Option<crate::control::qp::Stopwatch>,
    /// ... while the robots are coupled (until a `decouple` finishes).
    coupled: bool,
    results: Vec<StageResult>,
    status: StageStatus,
    first_formed_at: Option<f64>,
    /// The last tick's commands (held through a frame missing a pose).
    last_commands: Vec<[f64; 2]>,
    /// Pilots the operator has been asked to put in place (`place-pilot`
    /// events), so each request is announced once.
    asked_to_place: Vec<usize>,
    /// Warnings of the stage being started, for its `stage-warning` events.
    warnings: Vec<String>,
}

/// The empty report of a tick without the controller.
fn idle_report(n: usize) -> TickReport {
    TickReport {
        dt: 0.0,
        pairs: Vec::new(),
        busy: vec![false; n],
        completed: Vec::new(),
        started: Vec::new(),
        broken: Vec::new(),
        released: Vec::new(),
        reassigned: Vec::new(),
        qp_status: crate::control::qp::QpStatus::Trivial,
        qp_fallback: false,
        qp_iterations: 0,
        qp_solve_time_s: 0.0,
        maintained: 0,
        maintained_violations: 0,
        formed: false,
        roles: Vec::new(),
    }
}

impl Mission {
    /// A mission for these robots; nothing runs until the first tick.
    pub fn new(
        cfg: MissionConfig,
        goal: GoalSettings,
        specs: Vec<RobotSpec>,
        base: ControlParams,
    ) -> Self {
        let results = cfg
            .stages
            .iter()
            .enumerate()
            .map(|(index, s)| StageResult {
                index,
                kind: s.kind.name(),
                status: StageStatus::Pending,
                started_at: None,
                ended_at: None,
                detail: String::new(),
                displacement_m: None,
                max_contact_error_m: None,
                broken_pairs: 0,
            })
            .collect();
        Mission {
            last_commands: vec![[0.0; 2]; specs.len()],
            names: specs.iter().map(|s| s.name.clone()).collect(),
            cfg: std::sync::Arc::new(cfg),
            goal,
            specs,
            base,
            index: 0,
            active: None,
            active_s: 0.0,
            last_t: None,
            resume: false,
            ctl: None,
            stopwatch: None,
            coupled: false,
            warnings: Vec::new(),
            asked_to_place: Vec::new(),
            results,
            status: StageStatus::Running,
            first_formed_at: None,
        }
    }

    /// Running, done (every stage finished) or failed.
    pub fn status(&self) -> StageStatus {
        self.status
    }

    /// Whether the mission has ended (done or failed).
    pub fn finished(&self) -> bool {
        matches!(self.status, StageStatus::Done | StageStatus::Failed)
    }

    /// The current stage's kind, `done` or `failed`.
    pub fn stage_name(&self) -> &'static str {
        match self.status {
            StageStatus::Done => "done",
            StageStatus::Failed => "failed",
            _ => self.cfg.stages[self.index].kind.name(),
        }
    }

    /// Index of the current stage.
    pub fn stage_index(&self) -> usize {
        self.index
    }

    /// Every stage's record.
    pub fn results(&self) -> &[StageResult] {
        &self.results
    }

    /// Why the mission failed.
    pub fn failure(&self) -> Option<&str> {
        self.results
            .iter()
            .find(|r| r.status == StageStatus::Failed)
            .map(|r| r.detail.as_str())
    }

    /// Station time the first `form` stage finished, s.
    pub fn first_formed_at(&self) -> Option<f64> {
        self.first_formed_at
    }

    /// The last `form` stage's controller (kept after a `decouple` for its
    /// report of the pairs as they last stood).
    pub fn controller(&self) -> Option<&ConfigurationController> {
        self.ctl.as_ref()
    }

    /// Times the QP's solves with the caller's clock, in this stage's
    /// controller and every later one (`MaintenanceQp::set_stopwatch`).
    pub fn set_stopwatch(&mut self, stopwatch: Option<crate::control::qp::Stopwatch>) {
        self.stopwatch = stopwatch;
        if let Some(c) = self.ctl.as_mut() {
            c.set_stopwatch(stopwatch);
        }
    }

    /// Every robot's start-up PWM (M_min) as learned online
    /// (`drive::startup`): the slowest speeds the stages ask for follow it.
    pub fn set_start_up_pwm(&mut self, m_min: &[i32]) {
        for (s, &m) in self.specs.iter_mut().zip(m_min) {
            s.calibration.m_min = m;
        }
        if let Some(c) = self.ctl.as_mut() {
            c.set_start_up_pwm(m_min);
        }
    }

    /// `ctl resume`: ends a `hold` stage without a time.
    pub fn resume(&mut self) {
        self.resume = true;
    }

    /// Robot pairs a robot that must stop stops with it: the assembly's
    /// coupled and docking pairs (while the assembly exists).
    pub fn links(&self) -> Vec<[usize; 2]> {
        if self.finished() || !self.coupled {
            return Vec::new();
        }
        self.ctl.as_ref().map(|c| c.links()).unwrap_or_default()
    }

    fn event(&self, t: f64, kind: EventKind, detail: String) -> MissionEvent {
        MissionEvent { t, kind, detail }
    }

    fn stage_label(&self) -> String {
        format!(
            "stage {} ({})",
            self.index,
            self.cfg.stages[self.index].kind.name()
        )
    }

    fn fail(&mut self, t: f64, reason: String, events: &mut Vec<MissionEvent>) {
        let detail = format!("{} failed: {reason}", self.stage_label());
        let r = &mut self.results[self.index];
        r.status = StageStatus::Failed;
        r.ended_at = Some(t);
        r.detail = detail.clone();
        self.status = StageStatus::Failed;
        self.active = None;
        events.push(self.event(t, EventKind::StageFailed, detail));
    }

    fn done(&mut self, t: f64, detail: String, events: &mut Vec<MissionEvent>) {
        let label = self.stage_label();
        let r = &mut self.results[self.index];
        r.status = StageStatus::Done;
        r.ended_at = Some(t);
        r.detail = detail.clone();
        events.push(self.event(t, EventKind::StageDone, format!("{label}: {detail}")));
        self.active = None;
        self.index += 1;
        if self.index == self.cfg.stages.len() {
            self.status = StageStatus::Done;
            events.push(self.event(
                t,
                EventKind::MissionDone,
                format!("all {} stages done", self.index),
            ));
        }
    }

    /// Starts the current stage at the poses of `t`.
    fn start(&mut self, t: f64, poses: &[Pose]) -> Result<Active, String> {
        let cfg = std::sync::Arc::clone(&self.cfg);
        let stage = &cfg.stages[self.index];
        let params = stage.params(&self.base)?;
        let active = match &stage.kind {
            StageKind::Form(f) => {
                let goal = self
                    .goal
                    .goal(f.shape.as_deref())
                    .map_err(|e| e.to_string())?;
                let mut ctl = ConfigurationController::for_goal(
                    &goal,
                    self.specs.clone(),
                    poses,
                    &self.goal.body,
                    self.goal.heading,
                    params,
                )
                .map_err(|e| e.to_string())?;
                let stranded = ctl.stranded_pilots();
                if !stranded.is_empty() {
                    let names: Vec<&str> = stranded
                        .iter()
                        .map(|&r| self.specs[r].name.as_str())
                        .collect();
                    self.warnings.push(format!(
                        "{}: pilot(s) {} are not the root, cannot dock by themselves \
                         (only a pilot at a leaf of the goal, joining nose to tail, does) \
                         and may not move until coupled with a non-pilot (pilot rule), so \
                         this stage finishes only if they already stand where the goal \
                         puts them",
                        self.stage_label(),
                        names.join(", ")
                    ));
                }
                ctl.set_stopwatch(self.stopwatch);
                ctl.set_arena(self.goal.arena);
                self.ctl = Some(ctl);
                self.coupled = true;
                Active::Form
            }
            StageKind::Drive(d) => {
                let Some(ctl) = self.ctl.as_mut().filter(|_| self.coupled) else {
                    return Err("a drive needs an assembly: put a form stage before it".into());
                };
                ctl.set_params(params).map_err(|e| e.to_string())?;
                Active::Drive(motion::DrivePlan::new(d, poses)?)
            }
            StageKind::Decouple(d) => {
                Active::Decouple(motion::Decouple::new(poses, d.speed_m_s, t, d.ramp_s))
            }
            StageKind::Goto(g) => {
                let targets = self
                    .names
                    .iter()
                    .map(|n| g.targets.get(n).map(|p| (*p, Approach::new(End::Behind))))
                    .collect();
                Active::Goto(targets, vec![false; self.names.len()], Box::new(params))
            }
            StageKind::Hold(_) => {
                if let Some(ctl) = self.ctl.as_mut().filter(|_| self.coupled) {
                    ctl.set_params(params).map_err(|e| e.to_string())?;
                }
                Active::Hold
            }
        };
        let r = &mut self.results[self.index];
        r.status = StageStatus::Running;
        r.started_at = Some(t);
        Ok(active)
    }

    /// One tick at station time `t` with one pose per robot (the last known
    /// where this frame has none: `fresh[k]` false). `held`: some robot is
    /// held by a safety rule this tick (the stage's clock stops).
    pub fn tick(
        &mut self,
        t: f64,
        poses: &[Pose],
        fresh: &[bool],
        held: bool,
    ) -> Result<MissionTick, ControlError> {
        let n = self.specs.len();
        let mut events = Vec::new();
        let still = vec![[0.0, 0.0]; n];
        if self.finished() {
            return Ok(MissionTick {
                commands: still,
                report: idle_report(n),
                events,
            });
        }
        if self.active.is_none() {
            self.resume = false;
            self.active_s = 0.0;
            match self.start(t, poses) {
                Ok(a) => {
                    self.active = Some(a);
                    events.push(self.event(t, EventKind::StageStarted, self.stage_label()));
                    for w in std::mem::take(&mut self.warnings) {
                        events.push(self.event(t, EventKind::StageWarning, w));
                    }
                }
                Err(reason) => {
                    self.fail(t, reason, &mut events);
                    return Ok(MissionTick {
                        commands: still,
                        report: idle_report(n),
                        events,
                    });
                }
            }
        } else if !held {
            self.active_s += self.last_t.map_or(0.0, |l| (t - l).max(0.0));
        }
        self.last_t = Some(t);
        let cfg = std::sync::Arc::clone(&self.cfg);
        let stage = &cfg.stages[self.index];
        let limit = stage.time_limit(&cfg);
        let all_fresh = fresh.iter().all(|f| *f);
        let (commands, report, outcome) = if !all_fresh && matches!(stage.kind, StageKind::Drive(_))
        {
            // A pose missing from this frame: the assembly's pairs are not
            // judged on a stale pose; the robots hold their course until the
            // safety rules stop them (stale_after) or the pose returns.
            let keep = if held {
                still.clone()
            } else {
                self.last_commands.clone()
            };
            (keep, idle_report(n), None)
        } else {
            self.run_stage(stage, t, poses)?
        };
        if matches!(stage.kind, StageKind::Form(_)) {
            self.announce_placements(t, &mut events);
        }
        match outcome {
            Some(detail) => {
                if matches!(stage.kind, StageKind::Form(_)) && self.first_formed_at.is_none() {
                    self.first_formed_at = Some(t);
                }
                self.done(t, detail, &mut events);
                Ok(MissionTick {
                    commands: still,
                    report,
                    events,
                })
            }
            None if self.active_s > limit => {
                let why = self.progress(stage, poses);
                self.fail(
                    t,
                    format!("not finished within {limit} s ({why})"),
                    &mut events,
                );
                Ok(MissionTick {
                    commands: still,
                    report,
                    events,
                })
            }
            None => {
                self.last_commands.clone_from(&commands);
                Ok(MissionTick {
                    commands,
                    report,
                    events,
                })
            }
        }
    }

    /// Pilots waiting to be put in place by hand (issue #24's `place`
    /// step), with their names.
    pub fn placements(&self) -> Vec<(String, Placement)> {
        if !matches!(self.active, Some(Active::Form)) {
            return Vec::new();
        }
        self.ctl
            .as_ref()
            .map(|c| c.placements())
            .unwrap_or_default()
            .into_iter()
            .map(|p| (self.specs[p.robot].name.clone(), p))
            .collect()
    }

    /// A `place-pilot` event for each pilot newly waiting to be placed.
    fn announce_placements(&mut self, t: f64, events: &mut Vec<MissionEvent>) {
        let asked = self.placements();
        for (name, p) in &asked {
            if self.asked_to_place.contains(&p.robot) {
                continue;
            }
            let detail = format!(
                "{}: pilot {name} finds no path of its own to its slot: put it at \
                 x = {:.3} m, y = {:.3} m, heading {:.1}° (within {:.0} mm and {:.1}°), \
                 then it goes on by itself (or `ctl resume`)",
                self.stage_label(),
                p.pose.x,
                p.pose.y,
                p.pose.theta.to_degrees(),
                p.tolerance_m * 1e3,
                p.tolerance_rad.to_degrees()
            );
            events.push(self.event(t, EventKind::PlacePilot, detail));
        }
        self.asked_to_place = asked.iter().map(|(_, p)| p.robot).collect();
    }

    /// How far the current stage got, for a failure message.
    fn progress(&self, stage: &StageConfig, poses: &[Pose]) -> String {
        match (&stage.kind, &self.active) {
            (StageKind::Form(_), _) => {
                let (c, total) = self
                    .ctl
                    .as_ref()
                    .map_or((0, 0), ConfigurationController::connected);
                format!("{c} of {total} goal pairs connected")
            }
            (StageKind::Drive(_), Some(Active::Drive(p))) => {
                format!("moved {:.3} of {:.3} m", p.progress(poses), p.length())
            }
            (StageKind::Decouple(d), _) => {
                let close = motion::close_pairs(&self.goal.body, poses, d.distance_m).len();
                format!(
                    "{close} pairs of robots still closer than {} m",
                    d.distance_m
                )
            }
            (StageKind::Goto(_), Some(Active::Goto(_, arrived, _))) => format!(
                "{} robots not yet arrived",
                arrived.iter().filter(|a| !**a).count()
            ),
            _ => "still holding".into(),
        }
    }

    /// Runs the active stage: commands, report, and `Some(detail)` when done.
    fn run_stage(
        &mut self,
        stage: &StageConfig,
        t: f64,
        poses: &[Pose],
    ) -> Result<StageStep, ControlError> {
        let n = self.specs.len();
        let body = self.goal.body;
        let active_s = self.active_s;
        let resume = self.resume;
        let result = &mut self.results[self.index];
        match (&stage.kind, self.active.as_mut()) {
            (StageKind::Form(_), Some(Active::Form)) => {
                let ctl = self.ctl.as_mut().ok_or_else(no_assembly)?;
                if resume {
                    // `ctl resume`: the pilots asked for are in place.
                    ctl.placed_by_hand();
                    self.resume = false;
                }
                let out = ctl.tick(t, poses)?;
                let done = out.report.formed.then(|| {
                    format!(
                        "every goal pair connected after {:.2} s",
                        t - result.started_at.unwrap_or(t)
                    )
                });
                Ok((out.commands, out.report, done))
            }
            (StageKind::Drive(d), Some(Active::Drive(plan))) => {
                let ctl = self.ctl.as_mut().ok_or_else(no_assembly)?;
                let moved = plan.progress(poses);
                let targets = plan.targets(d, &self.specs, poses, moved);
                let out = ctl.maintain(t, poses, &targets)?;
                result.broken_pairs += out.report.broken.len() as u64;
                let worst = out
                    .report
                    .pairs
                    .iter()
                    .filter(|p| p.phase == PairPhase::Connected)
                    .map(|p| p.contact_error)
                    .fold(result.max_contact_error_m.unwrap_or(0.0), f64::max);
                result.max_contact_error_m = Some(worst);
                result.displacement_m = Some(moved * plan.sign());
                let done = plan.finished(d, moved, active_s).then(|| {
                    format!(
                        "drove {:.3} m along {:.1}°",
                        moved,
                        plan.heading().to_degrees()
                    )
                });
                Ok((out.commands, out.report, done))
            }
            (StageKind::Decouple(d), Some(Active::Decouple(plan))) => {
                if motion::close_pairs(&body, poses, d.distance_m).is_empty() {
                    self.coupled = false; // the assembly is gone
                    let detail = format!("every two robots at least {} m apart", d.distance_m);
                    return Ok((vec![[0.0; 2]; n], idle_report(n), Some(detail)));
                }
                let cmds = plan.targets(&self.specs, poses, t);
                Ok((cmds, idle_report(n), None))
            }
            (StageKind::Goto(g), Some(Active::Goto(targets, arrived, params))) => {
                let mut cmds = vec![[0.0; 2]; n];
                for r in 0..n {
                    let Some((target, approach)) = targets[r].as_mut() else {
                        arrived[r] = true;
                        continue;
                    };
                    let e = target.relative(&poses[r]);
                    if !arrived[r]
                        && e.x.hypot(e.y) < g.tolerance_m
                        && crate::geometry::wrap_angle(e.theta).abs() < g.heading_tolerance
                    {
                        arrived[r] = true;
                    }
                    if !arrived[r] {
                        let region = &self.specs[r].region;
                        let u = approach.command(
                            &poses[r],
                            target,
                            true,
                            motion::min_speed(&self.specs[r]),
                            params,
                        );
                        cmds[r] = region.fit_curvature(u, region.v_max);
                    }
                }
                let done = arrived
                    .iter()
                    .all(|a| *a)
                    .then(|| format!("{} robots at their poses", g.targets.len()));
                Ok((cmds, idle_report(n), done))
            }
            (StageKind::Hold(h), Some(Active::Hold)) => {
                let done = match h.time_s {
                    Some(s) => (active_s >= s).then(|| format!("held {s} s")),
                    None => resume.then(|| "resumed by the operator".to_string()),
                };
                let report = match self.ctl.as_mut().filter(|_| self.coupled) {
                    Some(ctl) => ctl.maintain(t, poses, &vec![[0.0; 2]; n])?.report,
                    None => idle_report(n),
                };
                Ok((vec![[0.0; 2]; n], report, done))
            }
            _ => Err(ControlError::BadParams(format!(
                "internal: {} has no state of its own",
                self.stage_label()
            ))),
        }
    }
}

fn no_assembly() -> ControlError {
    ControlError::BadParams("internal: the stage lost its assembly's controller".into())
}

#[cfg(test)]
mod tests;
