//! The calibration sweep (paper Sec. V-A), pure: a plan of PWM steps and
//! the state machine that drives one robot through them, one mocap frame at
//! a time. Time comes in as a value; the station supplies poses and holds.
//!
//! Each step holds one wire command `(left, right)` for its hold time and is
//! followed by a stop. Steps come in mirrored pairs, `(l, r)` then
//! `(−l, −r)`, so each pair drives an arc and back along it: the robot stays
//! near where it started. Two parts:
//! - the **start-up ramp**: both wheels equal, from `startup_from` to
//!   `startup_to` PWM: finds M_min;
//! - the **grid**: PWM mean × difference (right − left): k_v, k_ω and the
//!   feasibility region.
//!
//! Safety, on top of the station's supervisor: before a step starts, its
//! path is predicted with the configured calibration, and a step that would
//! leave the arena (shrunk by `arena_margin_m`) or pass within
//! `clearance_m` of another robot the mocap sees runs after its mirror, or
//! the sweep pauses; a robot that leaves that box or comes that close to
//! another while driving is stopped and the sweep pauses until the operator
//! clears the way and resumes. A
//! robot that is lost (stale pose, silent link) is stopped; its step is
//! driven again once it is back. Only completed steps are reported.

use super::fit::predict;
use crate::drive::WheelCommand;
use crate::events::{Event as MissionEvent, EventKind};
use crate::geometry::Pose;
use crate::robot::{Calibration, FIRMWARE_PWM_LIMIT};
use crate::safety::HoldReason;
use serde::{Deserialize, Serialize};

/// `[calibrate]`: the sweep's grid and timing. Defaults take about four
/// minutes per robot.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SweepConfig {
    /// PWM means of the grid (positive; each is also driven backwards).
    pub means: Vec<i32>,
    /// PWM differences right − left of the grid (any sign).
    pub differences: Vec<i32>,
    /// How long each grid step is held, s.
    pub hold_s: f64,
    /// First PWM of the start-up ramp (both wheels equal).
    pub startup_from: i32,
    /// Last PWM of the start-up ramp.
    pub startup_to: i32,
    /// PWM between ramp levels: the resolution of M_min.
    pub startup_step: i32,
    /// How long each ramp step is held, s.
    pub startup_hold_s: f64,
    /// Stop between steps, s.
    pub rest_s: f64,
    /// The start of each step left out of its averages (motor lag, mocap
    /// latency), s.
    pub settle_s: f64,
    /// Distance kept from the arena's edges (`safety.arena`), m.
    pub arena_margin_m: f64,
    /// Centre distance kept from every other robot the mocap sees, m (a
    /// bump spoils a step's average, and may couple the two).
    pub clearance_m: f64,
}

impl Default for SweepConfig {
    fn default() -> Self {
        SweepConfig {
            means: vec![80, 120, 160, 200],
            differences: vec![0, 40, 80, -40, -80],
            hold_s: 3.0,
            startup_from: 20,
            startup_to: 120,
            startup_step: 5,
            startup_hold_s: 1.0,
            rest_s: 0.75,
            settle_s: 0.5,
            arena_margin_m: 0.1,
            clearance_m: 0.12,
        }
    }
}

impl SweepConfig {
    /// Checks the numbers; the error names the key under `calibrate.`.
    pub fn validate(&self) -> Result<(), (String, String)> {
        let bad = |k: &str, m: &str| Err((format!("calibrate.{k}"), m.to_string()));
        let pwm_ok = |m: i32| (1..=FIRMWARE_PWM_LIMIT).contains(&m);
        if self.means.is_empty() || !self.means.iter().all(|&m| pwm_ok(m)) {
            return bad("means", "needs at least one PWM mean in 1..=250");
        }
        if self.differences.is_empty()
            || !self
                .differences
                .iter()
                .all(|d| d.abs() <= 2 * FIRMWARE_PWM_LIMIT)
        {
            return bad("differences", "needs at least one difference in -500..=500");
        }
        if !(pwm_ok(self.startup_from) && pwm_ok(self.startup_to))
            || self.startup_from > self.startup_to
        {
            return bad("startup_from", "startup_from ≤ startup_to, both in 1..=250");
        }
        if self.startup_step < 1 {
            return bad("startup_step", "must be at least 1 PWM");
        }
        let pos = |x: f64| x.is_finite() && x > 0.0;
        if !pos(self.hold_s) || !pos(self.startup_hold_s) {
            return bad("hold_s", "hold times must be positive seconds");
        }
        if !(self.rest_s.is_finite() && self.rest_s >= 0.0) {
            return bad("rest_s", "must be seconds ≥ 0");
        }
        if !(self.settle_s.is_finite()
            && self.settle_s >= 0.0
            && self.settle_s < self.hold_s.min(self.startup_hold_s))
        {
            return bad("settle_s", "must be ≥ 0 and shorter than every hold time");
        }
        if !(self.arena_margin_m.is_finite() && self.arena_margin_m >= 0.0) {
            return bad("arena_margin_m", "must be metres ≥ 0");
        }
        if !(self.clearance_m.is_finite() && self.clearance_m >= 0.0) {
            return bad("clearance_m", "must be metres ≥ 0");
        }
        Ok(())
    }

    /// Every step in order: the ramp, then the grid, each as a mirrored pair.
    pub fn steps(&self) -> Vec<SweepStep> {
        let mut out = Vec::new();
        let mut pair = |left: i32, right: i32, hold_s: f64, part: SweepPart| {
            for s in [1, -1] {
                out.push(SweepStep {
                    index: out.len(),
                    part,
                    command: WheelCommand {
                        left: s * left,
                        right: s * right,
                    },
                    hold_s,
                });
            }
        };
        let mut m = self.startup_from;
        while m <= self.startup_to {
            pair(m, m, self.startup_hold_s, SweepPart::Startup);
            m += self.startup_step.max(1);
        }
        for &mean in &self.means {
            for &d in &self.differences {
                let left = (mean - d / 2).clamp(-FIRMWARE_PWM_LIMIT, FIRMWARE_PWM_LIMIT);
                let right = (mean + d - d / 2).clamp(-FIRMWARE_PWM_LIMIT, FIRMWARE_PWM_LIMIT);
                pair(left, right, self.hold_s, SweepPart::Grid);
            }
        }
        out
    }

    /// Seconds the whole sweep takes without pauses.
    pub fn duration_s(&self) -> f64 {
        self.steps().iter().map(|s| s.hold_s + self.rest_s).sum()
    }
}

/// Which part of the sweep a step belongs to.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum SweepPart {
    /// Both wheels equal, rising PWM: finds M_min.
    Startup,
    /// Mean × difference: k_v, k_ω, the feasibility region.
    Grid,
}

/// One step: a wire command held for a while.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SweepStep {
    /// Position in the plan, from 0.
    pub index: usize,
    /// Ramp or grid.
    pub part: SweepPart,
    /// What is sent, as on the wire (before any wiring swap: the sweep
    /// measures what the wire's left and right do).
    pub command: WheelCommand,
    /// How long it is held, s (shorter than configured if it would drive
    /// further than half the arena).
    pub hold_s: f64,
}

/// A completed step, as recorded in the `calibrate-step` event's detail.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct StepRecord {
    /// The step.
    #[serde(flatten)]
    pub step: SweepStep,
    /// When its command was first sent, s (station time).
    pub start: f64,
    /// When the stop after it was sent, s.
    pub end: f64,
}

/// The `calibrate-plan` event's detail: what the fit needs to know.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PlanRecord {
    /// The robot calibrated.
    pub robot: String,
    /// Steps planned.
    pub steps: usize,
    /// The sweep's settings.
    pub config: SweepConfig,
}

/// Event kinds the sweep emits (in `/events`).

#[derive(Debug, Clone, Copy, PartialEq)]
enum Phase {
    /// Not yet seen.
    Waiting,
    /// Driving step `k` since `since`.
    Drive { since: f64 },
    /// Stopped after a step (or before a retry) since `since`.
    Rest { since: f64 },
    /// Lost (stale, silent): wait until it is back, then rest.
    Lost,
    /// Waiting for the operator.
    Paused,
    /// Every step done.
    Done,
}

/// The sweep of one robot, ticked once per mocap frame.
#[derive(Debug, Clone)]
pub struct Sweep {
    /// Every configured robot's name, and which of them is swept.
    names: Vec<String>,
    robot: usize,
    cfg: SweepConfig,
    steps: Vec<SweepStep>,
    /// The configured calibration (to predict where a step goes).
    cal: Calibration,
    /// The arena shrunk by the margin; `None`: no arena check.
    keep_in: Option<[[f64; 2]; 2]>,
    /// Other robots seen lately: index into `names`, and pose.
    others: Vec<(usize, Pose)>,
    next: usize,
    phase: Phase,
    resume_requested: bool,
}

/// What one tick of the sweep decided.
#[derive(Debug, Clone, PartialEq)]
pub struct SweepTick {
    /// The wire command for the robot.
    pub command: WheelCommand,
    /// What happened.
    pub events: Vec<MissionEvent>,
}

impl Sweep {
    /// A sweep of robot `names[robot]` (configured calibration `cal`)
    /// inside `arena` (`[[x_min, y_min], [x_max, y_max]]`, m).
    pub fn new(
        names: Vec<String>,
        robot: usize,
        cfg: SweepConfig,
        cal: Calibration,
        arena: Option<[[f64; 2]; 2]>,
    ) -> Self {
        let m = cfg.arena_margin_m;
        let keep_in = arena.map(|[lo, hi]| [[lo[0] + m, lo[1] + m], [hi[0] - m, hi[1] - m]]);
        let mut steps = cfg.steps();
        if let Some([lo, hi]) = keep_in {
            // no step may drive further than half the arena's smaller side:
            // a fast one is held shorter (never shorter than its settling
            // time and half a second of average)
            let reach = ((hi[0] - lo[0]).min(hi[1] - lo[1]) / 2.0).max(0.0);
            for st in &mut steps {
                let v = predict(&cal, st.command)[0].abs();
                if v * st.hold_s > reach {
                    st.hold_s = (reach / v).max(cfg.settle_s + 0.5).min(st.hold_s);
                }
            }
        }
        Sweep {
            names,
            robot,
            steps,
            cfg,
            cal,
            keep_in,
            others: Vec::new(),
            next: 0,
            phase: Phase::Waiting,
            resume_requested: false,
        }
    }

    /// The swept robot's name.
    fn name(&self) -> &str {
        &self.names[self.robot]
    }

    /// The plan.
    pub fn steps(&self) -> &[SweepStep] {
        &self.steps
    }

    /// Steps completed.
    pub fn completed(&self) -> usize {
        self.next
    }

    /// Whether every step is done.
    pub fn finished(&self) -> bool {
        self.phase == Phase::Done
    }

    /// `waiting-for-mocap`, `calibrate`, `paused` or `done`.
    pub fn stage_name(&self) -> &'static str {
        match self.phase {
            Phase::Waiting => "waiting-for-mocap",
            Phase::Paused => "paused",
            Phase::Done => "done",
            _ => "calibrate",
        }
    }

    /// The operator resumed (`ctl resume`): a paused sweep goes on at the
    /// next frame that shows the robot inside the arena, clear of others.
    pub fn resume(&mut self) {
        self.resume_requested = true;
    }

    /// Why the robot may not be at `p` (outside the arena's margin, or too
    /// close to another robot), or `None`.
    fn blocked(&self, p: &Pose) -> Option<String> {
        let inside = self.keep_in.is_none_or(|[lo, hi]| {
            (lo[0]..=hi[0]).contains(&p.x) && (lo[1]..=hi[1]).contains(&p.y)
        });
        if !inside {
            return Some("at the arena's margin".into());
        }
        self.others
            .iter()
            .map(|(k, o)| (k, o.distance(p)))
            .find(|(_, d)| *d < self.cfg.clearance_m)
            .map(|(k, d)| format!("{:.0} mm from {}", d * 1e3, self.names[*k]))
    }

    /// Whether the path of `step` from `p`, as the configured calibration
    /// predicts it (dead band included), stays inside the arena's margin and
    /// clear of the other robots.
    pub fn predicted_clear(&self, p: &Pose, step: &SweepStep) -> bool {
        let u = predict(&self.cal, step.command);
        const SAMPLES: usize = 40;
        let dt = step.hold_s / SAMPLES as f64;
        let mut q = *p;
        (0..SAMPLES).all(|_| {
            q = q.unicycle_step(u, dt);
            self.blocked(&q).is_none()
        })
    }

    fn event(t: f64, kind: EventKind, detail: String) -> MissionEvent {
        MissionEvent { t, kind, detail }
    }

    /// One frame at `t`: the robot's last known pose (`None`: never seen),
    /// the safety hold the station puts on it, if any, and the other robots
    /// the mocap saw lately (index into the names, pose).
    pub fn tick(
        &mut self,
        t: f64,
        pose: Option<Pose>,
        hold: Option<HoldReason>,
        others: &[(usize, Pose)],
    ) -> SweepTick {
        self.others.clear();
        self.others.extend_from_slice(others);
        let mut events = Vec::new();
        let stop = WheelCommand::STOP;
        let resume = std::mem::take(&mut self.resume_requested);
        let Some(p) = pose else {
            return SweepTick {
                command: stop,
                events,
            };
        };
        if self.phase == Phase::Waiting {
            let plan = PlanRecord {
                robot: self.name().to_string(),
                steps: self.steps.len(),
                config: self.cfg.clone(),
            };
            events.push(Self::event(
                t,
                EventKind::CalibratePlan,
                serde_json::to_string(&plan).unwrap_or_default(),
            ));
            tracing::info!(
                "calibrating {}: {} steps, about {:.0} s",
                self.name(),
                self.steps.len(),
                self.cfg.duration_s()
            );
            self.phase = Phase::Rest { since: t };
        }
        // Interruptions first: a held, escaping or crowded robot stops at once.
        if let Phase::Drive { .. } = self.phase {
            let why = match hold {
                Some(HoldReason::Operator) => Some("operator stop".to_string()),
                Some(HoldReason::OutOfArena) => Some("left the arena".into()),
                Some(HoldReason::Stale) => Some("not seen by mocap".into()),
                Some(HoldReason::LinkLost) => Some("its link is silent".into()),
                Some(HoldReason::Partner) | None => self.blocked(&p),
            };
            if let Some(why) = why {
                let step = self.steps[self.next];
                events.push(Self::event(
                    t,
                    EventKind::CalibrateAborted,
                    format!(
                        "step {} ({},{}) interrupted: {why}",
                        step.index, step.command.left, step.command.right
                    ),
                ));
                match hold {
                    Some(HoldReason::Stale) | Some(HoldReason::LinkLost) => {
                        self.phase = Phase::Lost
                    }
                    _ => self.pause(t, &mut events, &why),
                }
            }
        }
        match self.phase {
            Phase::Lost if hold.is_none() => self.phase = Phase::Rest { since: t },
            Phase::Paused if resume => match (hold, self.blocked(&p)) {
                (None, None) => self.phase = Phase::Rest { since: t },
                (_, Some(why)) => self.pause(t, &mut events, &format!("still {why}")),
                (Some(h), None) => self.pause(t, &mut events, &format!("still held ({h:?})")),
            },
            Phase::Drive { since } => {
                let step = self.steps[self.next];
                if t - since >= step.hold_s {
                    let rec = StepRecord {
                        step,
                        start: since,
                        end: t,
                    };
                    events.push(Self::event(
                        t,
                        EventKind::CalibrateStep,
                        serde_json::to_string(&rec).unwrap_or_default(),
                    ));
                    self.next += 1;
                    self.phase = if self.next == self.steps.len() {
                        events.push(Self::event(
                            t,
                            EventKind::CalibrateDone,
                            format!("{}: {} steps", self.name(), self.steps.len()),
                        ));
                        Phase::Done
                    } else {
                        Phase::Rest { since: t }
                    };
                }
            }
            Phase::Rest { since } if t - since >= self.cfg.rest_s && hold.is_none() => {
                self.start_next(t, &p, &mut events);
            }
            _ => {}
        }
        let command = match self.phase {
            Phase::Drive { .. } if hold.is_none() => self.steps[self.next].command,
            _ => stop,
        };
        SweepTick { command, events }
    }

    /// Starts the next step, or its mirror first if only that one stays
    /// clear, or pauses.
    fn start_next(&mut self, t: f64, p: &Pose, events: &mut Vec<MissionEvent>) {
        let k = self.next;
        if !self.predicted_clear(p, &self.steps[k]) {
            let mirror = k + 1 < self.steps.len()
                && self.steps[k + 1].command.left == -self.steps[k].command.left
                && self.steps[k + 1].command.right == -self.steps[k].command.right
                && self.predicted_clear(p, &self.steps[k + 1]);
            if !mirror {
                let why = self.blocked(p).unwrap_or_else(|| {
                    "the next step would leave the arena or come too close to another robot".into()
                });
                self.pause(t, events, &why);
                return;
            }
            // keep each step's index: only the order of the two changes
            self.steps.swap(k, k + 1);
        }
        self.phase = Phase::Drive { since: t };
    }

    /// Stops and waits for `ctl resume`, saying why and what to do.
    fn pause(&mut self, t: f64, events: &mut Vec<MissionEvent>, why: &str) {
        let msg = format!(
            "{} stopped: {why}. Re-centre it in the arena, clear of other robots, then run `puzzleswarm ctl resume`",
            self.name()
        );
        tracing::warn!("{msg}");
        events.push(Self::event(t, EventKind::CalibratePaused, msg));
        self.resume_requested = false;
        self.phase = Phase::Paused;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::robot::RobotKind;

    fn small() -> SweepConfig {
        SweepConfig {
            means: vec![100],
            differences: vec![0, 40],
            hold_s: 1.0,
            startup_from: 50,
            startup_to: 60,
            startup_step: 10,
            startup_hold_s: 0.5,
            rest_s: 0.2,
            settle_s: 0.1,
            arena_margin_m: 0.1,
            clearance_m: 0.12,
        }
    }

    /// p1 is swept; p9 is another robot.
    fn names() -> Vec<String> {
        vec!["p1".into(), "p9".into()]
    }

    const ARENA: Option<[[f64; 2]; 2]> = Some([[-1.0, -1.0], [1.0, 1.0]]);

    fn sweep() -> Sweep {
        Sweep::new(
            names(),
            0,
            small(),
            Calibration::for_kind(RobotKind::NonPilot),
            ARENA,
        )
    }

    /// Ticks at 100 Hz from `t` for `secs` with the robot at `p`.
    fn run(
        s: &mut Sweep,
        t: &mut f64,
        secs: f64,
        p: Pose,
        hold: Option<HoldReason>,
    ) -> Vec<SweepTick> {
        let mut out = Vec::new();
        let end = *t + secs;
        while *t < end - 1e-9 {
            out.push(s.tick(*t, Some(p), hold, &[]));
            *t += 0.01;
        }
        out
    }

    fn kinds(ticks: &[SweepTick]) -> Vec<EventKind> {
        ticks
            .iter()
            .flat_map(|k| k.events.iter().map(|e| e.kind))
            .collect()
    }

    #[test]
    fn plan_is_the_ramp_then_the_grid_in_mirrored_pairs() {
        let steps = small().steps();
        let cmds: Vec<(i32, i32)> = steps
            .iter()
            .map(|s| (s.command.left, s.command.right))
            .collect();
        assert_eq!(
            cmds,
            [
                (50, 50),
                (-50, -50),
                (60, 60),
                (-60, -60),
                (100, 100),
                (-100, -100),
                (80, 120),
                (-80, -120)
            ]
        );
        assert!(steps[..4].iter().all(|s| s.part == SweepPart::Startup));
        assert!((small().duration_s() - (4.0 * 0.7 + 4.0 * 1.2)).abs() < 1e-9);
        let mut bad = small();
        bad.settle_s = 2.0;
        assert_eq!(bad.validate().unwrap_err().0, "calibrate.settle_s");
    }

    #[test]
    fn drives_every_step_with_stops_between_and_reports_each() {
        let mut s = sweep();
        let mut t = 0.0;
        assert!(s.tick(t, None, None, &[]).command.is_stop(), "unseen: stop");
        let ticks = run(&mut s, &mut t, 8.0, Pose::default(), None);
        assert!(s.finished());
        let k = kinds(&ticks);
        assert_eq!(k.first(), Some(&EventKind::CalibratePlan));
        assert_eq!(
            k.iter().filter(|e| **e == EventKind::CalibrateStep).count(),
            8
        );
        assert_eq!(k.last(), Some(&EventKind::CalibrateDone));
        // each step's command is sent for its hold time, with stops between
        let sent: Vec<WheelCommand> = ticks.iter().map(|k| k.command).collect();
        let first_drive = sent.iter().position(|c| !c.is_stop()).unwrap();
        let run_len = sent[first_drive..]
            .iter()
            .take_while(|c| **c == sent[first_drive])
            .count();
        assert_eq!(run_len, 50, "0.5 s at 100 Hz");
        assert!(sent[first_drive + run_len].is_stop());
        assert!(sent.last().unwrap().is_stop());
        let rec: StepRecord = serde_json::from_str(
            &ticks
                .iter()
                .flat_map(|k| &k.events)
                .find(|e| e.kind == EventKind::CalibrateStep)
                .unwrap()
                .detail,
        )
        .unwrap();
        assert_eq!(
            rec.step.command,
            WheelCommand {
                left: 50,
                right: 50
            }
        );
        assert!((rec.end - rec.start - 0.5).abs() < 0.011);
    }

    #[test]
    fn leaving_the_arena_stops_and_pauses_until_resumed() {
        let mut s = sweep();
        let mut t = 0.0;
        run(&mut s, &mut t, 0.3, Pose::default(), None);
        assert!(
            !s.tick(t, Some(Pose::default()), None, &[])
                .command
                .is_stop(),
            "driving step 0"
        );
        // the robot reaches the margin (0.1 m inside the arena)
        let edge = Pose::new(0.95, 0.0, 0.0);
        let ticks = run(&mut s, &mut t, 1.0, edge, None);
        assert!(ticks.iter().all(|k| k.command.is_stop()));
        assert_eq!(
            kinds(&ticks),
            [EventKind::CalibrateAborted, EventKind::CalibratePaused]
        );
        assert_eq!(s.stage_name(), "paused");
        // resumed while still outside: stays paused and says so
        s.resume();
        let again = run(&mut s, &mut t, 0.5, edge, None);
        assert_eq!(kinds(&again), [EventKind::CalibratePaused]);
        // re-centred and resumed: the interrupted step is driven again
        s.resume();
        let back = run(&mut s, &mut t, 0.5, Pose::default(), None);
        assert!(back.iter().any(|k| k.command
            == WheelCommand {
                left: 50,
                right: 50
            }));
        assert_eq!(s.completed(), 0);
    }

    #[test]
    fn a_lost_robot_is_stopped_and_its_step_driven_again() {
        let mut s = sweep();
        let mut t = 0.0;
        run(&mut s, &mut t, 0.4, Pose::default(), None);
        let lost = run(
            &mut s,
            &mut t,
            0.5,
            Pose::default(),
            Some(HoldReason::Stale),
        );
        assert!(lost.iter().all(|k| k.command.is_stop()));
        assert_eq!(kinds(&lost), [EventKind::CalibrateAborted]);
        run(&mut s, &mut t, 8.0, Pose::default(), None);
        assert!(s.finished(), "resumes by itself once seen again");
    }

    #[test]
    fn a_step_heading_out_runs_after_its_mirror() {
        // 5 cm from the margin, facing +x: the forward ramp step would cross it
        let cal = Calibration::for_kind(RobotKind::Pilot);
        let mut cfg = small();
        cfg.startup_hold_s = 1.0;
        let mut s = Sweep::new(names(), 0, cfg, cal, ARENA);
        let p = Pose::new(0.85, 0.0, 0.0);
        assert!(!s.predicted_clear(&p, &s.steps()[0]));
        assert!(s.predicted_clear(&p, &s.steps()[1]));
        let mut t = 0.0;
        let ticks = run(&mut s, &mut t, 0.5, p, None);
        let first = ticks
            .iter()
            .map(|k| k.command)
            .find(|c| !c.is_stop())
            .unwrap();
        assert_eq!(
            first,
            WheelCommand {
                left: -50,
                right: -50
            }
        );
        // in an arena too small for either direction it pauses instead
        let tiny = Some([[-0.11, -0.11], [0.11, 0.11]]);
        let mut s = Sweep::new(names(), 0, small(), cal, tiny);
        let ticks = run(&mut s, &mut t, 0.5, Pose::default(), None);
        assert!(ticks.iter().all(|k| k.command.is_stop()));
        assert!(kinds(&ticks).contains(&EventKind::CalibratePaused));
    }

    #[test]
    fn other_robots_are_kept_clear_of() {
        let cal = Calibration::for_kind(RobotKind::Pilot);
        let mut cfg = small();
        cfg.startup_hold_s = 1.0;
        // a robot 0.2 m ahead: the forward ramp step (0.12 m/s for 1 s) would
        // reach it, the backward one runs first
        let ahead = vec![(1, Pose::new(0.2, 0.0, 0.0))];
        let mut s = Sweep::new(names(), 0, cfg.clone(), cal, ARENA);
        let mut t = 0.0;
        let mut first = None;
        while first.is_none() && t < 1.0 {
            let c = s.tick(t, Some(Pose::default()), None, &ahead).command;
            first = (!c.is_stop()).then_some(c);
            t += 0.01;
        }
        assert_eq!(
            first,
            Some(WheelCommand {
                left: -50,
                right: -50
            })
        );
        // one that comes within the clearance while driving: stop and pause,
        // naming it
        let near = vec![(1, Pose::new(-0.1, 0.0, 0.0))];
        let k = s.tick(t, Some(Pose::default()), None, &near);
        assert!(k.command.is_stop());
        assert!(
            k.events.iter().any(
                |e| e.kind == EventKind::CalibratePaused && e.detail.contains("100 mm from p9")
            ),
            "{:?}",
            k.events
        );
        assert_eq!(s.stage_name(), "paused");
    }

    #[test]
    fn fast_steps_are_held_shorter_to_stay_in_the_arena() {
        // a pilot at mean 200 drives about 0.48 m/s: 3 s would be 1.4 m
        let cal = Calibration::for_kind(RobotKind::Pilot);
        let cfg = SweepConfig::default();
        let s = Sweep::new(names(), 0, cfg.clone(), cal, ARENA);
        let fast = s
            .steps()
            .iter()
            .find(|st| st.command.left == 200 && st.command.right == 200)
            .unwrap();
        let v = predict(&cal, fast.command)[0];
        assert!(
            (v * fast.hold_s - 0.9).abs() < 1e-9,
            "reach is half of 1.8 m"
        );
        // a slow ramp step keeps its hold
        assert_eq!(s.steps()[0].hold_s, cfg.startup_hold_s);
    }
}
