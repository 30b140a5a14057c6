//! Start-up PWM learned online: a robot whose wheels the mocap shows not
//! turning although they are commanded at or above its M_min gets its
//! M_min raised; one that moves at the floor has it lowered again, slowly.
//!
//! The paper's Eq. 10 mapping needs M_min, the PWM below which a motor does
//! not turn (Sec. IV). It changes with battery, floor and wear, and a
//! configured value that is too low is worse than one too high: every
//! command the controller means as "as slow as possible" then leaves the
//! robot standing. `calibrate fit` measures it properly; this keeps the
//! value honest while a mission runs.
//!
//! **Per robot, every tick** (the commands actually sent and the poses of
//! this frame):
//! - the judgement window is the last `window_s`; the commands of the
//!   window and of `settle_s` before it (the motors' lag) must all drive
//!   each wheel the same way, never stop;
//! - each wheel's travel over the window is read from the mocap by Eq. 10
//!   inverted (`v ± ω·b/2` with b = k_v/k_ω, the effective track), and
//!   compared with what Eq. 10 predicts from the commands;
//! - a wheel that travelled less than `stall_fraction` of its prediction
//!   is stalled: M_min rises by `raise_step` × the configured value (at
//!   least 1) and the window starts afresh;
//! - a robot whose wheels both travel as predicted while its slower wheel
//!   is commanded at the floor (within 1 PWM, the whole window) has its
//!   M_min lowered by 1 after each `lower_after_s` of such motion;
//! - a robot within `clearance` of another robot (coupled, or perhaps
//!   pushing on it) is not judged: it may be blocked rather than stalled.
//!
//! M_min stays within `bounds` × the configured value. Pure: time and poses
//! come in as values, so a replay learns the same values.

use super::pwm::WheelCommand;
use crate::geometry::{separation, wrap_angle, Pose};
use crate::robot::Calibration;
use serde::{Deserialize, Serialize};
use std::collections::VecDeque;

/// Settings of the start-up PWM learner (`[control.startup]`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct StartupParams {
    /// Whether M_min is learned at all.
    pub enabled: bool,
    /// Length of the window over which a robot's wheels are judged, s.
    pub window_s: f64,
    /// Commands must have been held this long before the window too (the
    /// motors' lag), s.
    pub settle_s: f64,
    /// A wheel that travelled less than this fraction of what Eq. 10
    /// predicts for its commands is stalled.
    pub stall_fraction: f64,
    /// A stall raises M_min by this fraction of the configured value (at
    /// least 1 PWM).
    pub raise_step: f64,
    /// Every this many seconds of motion at the floor, M_min drops by 1.
    pub lower_after_s: f64,
    /// M_min stays within these multiples of the configured value.
    pub bounds: [f64; 2],
    /// A robot within this distance (m) of another one is not judged.
    pub clearance: f64,
}

impl Default for StartupParams {
    fn default() -> Self {
        StartupParams {
            enabled: true,
            window_s: 0.3,
            settle_s: 0.1,
            stall_fraction: 0.25,
            raise_step: 0.05,
            lower_after_s: 3.0,
            bounds: [0.5, 2.0],
            clearance: 0.004,
        }
    }
}

impl StartupParams {
    /// Checks every value; the error names the key.
    pub fn validate(&self) -> Result<(), String> {
        use crate::control::params::{check_non_negative, check_positive};
        check_positive(
            "control.startup",
            &[
                ("window_s", self.window_s),
                ("stall_fraction", self.stall_fraction),
                ("raise_step", self.raise_step),
                ("lower_after_s", self.lower_after_s),
            ],
        )?;
        check_non_negative(
            "control.startup",
            &[("settle_s", self.settle_s), ("clearance", self.clearance)],
        )?;
        let [lo, hi] = self.bounds;
        if !(lo.is_finite() && hi.is_finite() && 0.0 < lo && lo <= 1.0 && 1.0 <= hi) {
            return Err(format!(
                "control.startup.bounds = [{lo}, {hi}] must satisfy 0 < low <= 1 <= high"
            ));
        }
        if self.stall_fraction >= 1.0 {
            return Err("control.startup.stall_fraction must be below 1".into());
        }
        Ok(())
    }
}

/// What the learner changed on one tick.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct StartupChange {
    /// The robot.
    pub robot: usize,
    /// Its M_min before, PWM.
    pub from: i32,
    /// And after.
    pub to: i32,
}

#[derive(Debug, Clone, Copy)]
struct Sample {
    t: f64,
    pose: Option<Pose>,
    /// In the robot's own left/right (wiring swap undone).
    command: WheelCommand,
}

#[derive(Debug, Clone)]
struct RobotState {
    configured: i32,
    current: i32,
    samples: VecDeque<Sample>,
    at_floor_s: f64,
}

/// The learner: one M_min per robot.
#[derive(Debug, Clone)]
pub struct StartupLearner {
    params: StartupParams,
    calibrations: Vec<Calibration>,
    side: f64,
    robots: Vec<RobotState>,
    last_t: Option<f64>,
}

/// How a wheel's travel over a window compares with Eq. 10's prediction.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Wheels {
    /// A wheel travelled less than `stall_fraction` of its prediction.
    Stalled,
    /// Both travelled at least 60 % of their predictions.
    Moving,
    /// Neither.
    Unclear,
}

impl StartupLearner {
    /// A learner for robots with these configured calibrations, of body side
    /// `side` (m).
    pub fn new(params: StartupParams, calibrations: Vec<Calibration>, side: f64) -> Self {
        let robots = calibrations
            .iter()
            .map(|c| RobotState {
                configured: c.m_min,
                current: c.m_min,
                samples: VecDeque::new(),
                at_floor_s: 0.0,
            })
            .collect();
        StartupLearner {
            params,
            calibrations,
            side,
            robots,
            last_t: None,
        }
    }

    /// The current M_min of every robot, PWM.
    pub fn m_min(&self) -> Vec<i32> {
        self.robots.iter().map(|r| r.current).collect()
    }

    /// One tick at `t`: `poses` of this frame (`None`: not seen), the wire
    /// commands sent on the tick before (or this one's; what the robots
    /// hold now). Returns the changes made.
    pub fn observe(
        &mut self,
        t: f64,
        poses: &[Option<Pose>],
        sent: &[WheelCommand],
    ) -> Vec<StartupChange> {
        let dt = self
            .last_t
            .map_or(0.0, |l| (t - l).clamp(0.0, self.params.window_s));
        self.last_t = Some(t);
        if !self.params.enabled {
            return Vec::new();
        }
        let p = self.params;
        let mut changes = Vec::new();
        for k in 0..self.robots.len() {
            let (Some(&cmd), Some(&pose)) = (sent.get(k), poses.get(k)) else {
                continue;
            };
            let cal = self.calibrations[k];
            let own = if cal.swap_wheels {
                WheelCommand {
                    left: cmd.right,
                    right: cmd.left,
                }
            } else {
                cmd
            };
            let st = &mut self.robots[k];
            st.samples.push_back(Sample {
                t,
                pose,
                command: own,
            });
            // keep one sample at or before the start of window and settle
            // time: frames arrive with jitter, and without it the history
            // would always fall just short of the span a verdict needs
            while st
                .samples
                .get(1)
                .is_some_and(|s| t - s.t >= p.window_s + p.settle_s)
            {
                st.samples.pop_front();
            }
            let clear = |q: &Pose| {
                poses.iter().enumerate().all(|(j, o)| {
                    j == k || o.is_none_or(|o| separation(self.side, q, &o) >= p.clearance)
                })
            };
            let verdict = judge(&st.samples, t, &p, &cal, &clear);
            let floor = st.current;
            let [lo, hi] = bound(st.configured, &p);
            match verdict {
                Some(Wheels::Stalled) => {
                    let step = ((p.raise_step * st.configured as f64).round() as i32).max(1);
                    st.current = (st.current + step).min(hi);
                    st.samples.clear();
                    st.at_floor_s = 0.0;
                }
                Some(Wheels::Moving) => {
                    // Motion is evidence for the floor only where a wheel
                    // was driven at it: a wheel that turns at 1.2 × M_min
                    // says nothing of M_min itself.
                    let at_floor = st.samples.iter().all(|s| {
                        s.command.left.abs().min(s.command.right.abs()) <= st.current + FLOOR_BAND
                    });
                    if at_floor {
                        st.at_floor_s += dt;
                        if st.at_floor_s >= p.lower_after_s {
                            st.current = (st.current - 1).max(lo);
                            st.at_floor_s = 0.0;
                        }
                    }
                }
                _ => {}
            }
            if st.current != floor {
                changes.push(StartupChange {
                    robot: k,
                    from: floor,
                    to: st.current,
                });
            }
        }
        changes
    }
}

/// A wheel commanded within this many PWM of M_min is driven at the floor.
const FLOOR_BAND: i32 = 1;

/// `[low, high]` M_min of a robot configured with `configured`.
fn bound(configured: i32, p: &StartupParams) -> [i32; 2] {
    let lo = ((configured as f64 * p.bounds[0]).ceil() as i32).max(1);
    let hi = (configured as f64 * p.bounds[1]).floor() as i32;
    [lo, hi.max(lo)]
}

/// The verdict on a robot's wheels over the window ending at `t`, if its
/// samples allow one: the commands of the window and its settle time all
/// drive each wheel the same way, and the robot was seen, clear of others,
/// at both ends of the window.
fn judge(
    samples: &VecDeque<Sample>,
    t: f64,
    p: &StartupParams,
    cal: &Calibration,
    clear: &dyn Fn(&Pose) -> bool,
) -> Option<Wheels> {
    let first = samples.front()?;
    if t - first.t < p.window_s + p.settle_s - 1e-9 {
        return None;
    }
    let sign = |m: i32| m.signum();
    let last = samples.back()?.command;
    let (sl, sr) = (sign(last.left), sign(last.right));
    if sl == 0 || sr == 0 {
        return None;
    }
    if samples
        .iter()
        .any(|s| sign(s.command.left) != sl || sign(s.command.right) != sr)
    {
        return None;
    }
    let start = t - p.window_s;
    let a = samples
        .iter()
        .find(|s| s.t >= start - 1e-9 && s.pose.is_some())?;
    let b = samples.iter().rev().find(|s| s.pose.is_some())?;
    let (pa, pb) = (a.pose?, b.pose?);
    let span = b.t - a.t;
    if span < 0.5 * p.window_s || !clear(&pa) || !clear(&pb) {
        return None;
    }
    // mean commanded PWM per wheel over the window
    let inside: Vec<&Sample> = samples.iter().filter(|s| s.t >= a.t).collect();
    let mean = |f: fn(&WheelCommand) -> i32| {
        inside.iter().map(|s| f(&s.command) as f64).sum::<f64>() / inside.len() as f64
    };
    let predicted = [
        cal.k_v * mean(|c| c.left) * span,
        cal.k_v * mean(|c| c.right) * span,
    ];
    let heading = pa.theta + 0.5 * wrap_angle(pb.theta - pa.theta);
    let along = (pb.x - pa.x) * heading.cos() + (pb.y - pa.y) * heading.sin();
    let turn = wrap_angle(pb.theta - pa.theta);
    let half_track = 0.5 * cal.k_v / cal.k_omega;
    let travelled = [along - turn * half_track, along + turn * half_track];
    // each wheel's travel in the commanded direction, as a share of Eq. 10's
    let share: Vec<f64> = (0..2)
        .map(|w| travelled[w] * predicted[w].signum() / predicted[w].abs().max(1e-9))
        .collect();
    if share.iter().any(|&s| s < p.stall_fraction) {
        Some(Wheels::Stalled)
    } else if share.iter().all(|&s| s >= 0.6) {
        Some(Wheels::Moving)
    } else {
        Some(Wheels::Unclear)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::robot::RobotKind;

    const DT: f64 = 0.01;

    /// A robot driven with `cmd` whose wheels below `true_m_min` do not
    /// turn: plain Eq. 10 kinematics, no lag. Returns the learner's M_min
    /// after `seconds`.
    fn drive(true_m_min: i32, cmd: WheelCommand, seconds: f64, others: &[Pose]) -> Vec<i32> {
        drive_jittered(true_m_min, cmd, seconds, others, 0.0)
    }

    /// [`drive`] with frames that arrive up to `jitter` s late or early.
    fn drive_jittered(
        true_m_min: i32,
        cmd: WheelCommand,
        seconds: f64,
        others: &[Pose],
        jitter: f64,
    ) -> Vec<i32> {
        let cal = Calibration::for_kind(RobotKind::NonPilot);
        let mut learner = StartupLearner::new(StartupParams::default(), vec![cal], 0.05);
        let mut pose = Pose::new(0.0, 0.0, 0.3);
        let mut history = Vec::new();
        for k in 0..(seconds / DT) as usize {
            // a deterministic jitter, different from frame to frame
            let t = k as f64 * DT + jitter * ((k * 7919 % 13) as f64 / 6.0 - 1.0);
            let floor = learner.m_min()[0];
            // what Eq. 10's mapping sends: a wheel command below the floor
            // is raised to it
            let lift = |m: i32| m.signum() * m.abs().max(floor);
            let sent = WheelCommand {
                left: lift(cmd.left),
                right: lift(cmd.right),
            };
            let turning = |m: i32| if m.abs() >= true_m_min { m as f64 } else { 0.0 };
            let (l, r) = (turning(sent.left), turning(sent.right));
            let u = [cal.k_v * (l + r) / 2.0, cal.k_omega * (r - l)];
            let mut poses = vec![Some(pose)];
            poses.extend(others.iter().map(|o| Some(*o)));
            let mut cmds = vec![sent];
            cmds.extend(others.iter().map(|_| WheelCommand::STOP));
            learner.observe(t, &poses, &cmds);
            history.push(learner.m_min()[0]);
            pose = pose.unicycle_step(u, DT);
        }
        history
    }

    const SLOW: WheelCommand = WheelCommand {
        left: 65,
        right: 65,
    };

    #[test]
    fn a_robot_that_does_not_move_gets_its_m_min_raised_until_it_moves() {
        let h = drive(80, SLOW, 6.0, &[]);
        let last = *h.last().unwrap();
        assert!(last >= 80, "raised to where it moves: {last}");
        assert!(last <= 84, "but no further than a step past it: {last}");
        // it first rose within the first half second
        assert!(h[50] > 65, "{:?}", &h[..60]);
    }

    /// Frames of a real network arrive with jitter: the window still finds
    /// its span.
    #[test]
    fn frames_with_jitter_are_judged_too() {
        let h = drive_jittered(80, SLOW, 6.0, &[], 0.003);
        assert!(*h.last().unwrap() >= 80, "{:?}", h.last());
    }

    /// Commanded "as slow as possible": the mapping lifts each wheel to the
    /// floor.
    const FLOOR: WheelCommand = WheelCommand { left: 1, right: 1 };

    #[test]
    fn a_robot_that_moves_keeps_its_m_min_and_one_that_moves_lower_loses_some() {
        let h = drive(65, SLOW, 4.0, &[]);
        assert!(h.iter().all(|&m| m == 65 || m == 64), "{h:?}");
        // configured 65, moves from 40: after 20 s at the floor it is lower,
        // by one every 3 s
        let h = drive(40, FLOOR, 20.0, &[]);
        let last = *h.last().unwrap();
        assert!((58..=60).contains(&last), "{last}");
    }

    /// Motion above the floor is no evidence for the floor: a robot whose
    /// wheels start at 70 and are driven at 78 (within 20 % of its M_min of
    /// 65) keeps 65, though at 65 they would not turn.
    #[test]
    fn motion_above_the_floor_does_not_lower_it() {
        let cmd = WheelCommand {
            left: 78,
            right: 78,
        };
        let h = drive(70, cmd, 20.0, &[]);
        assert!(h.iter().all(|&m| m == 65), "{:?}", h.last());
    }

    #[test]
    fn a_robot_touching_another_is_not_judged() {
        // a braked robot 1 mm ahead of it: not stalled, perhaps blocked
        let ahead = Pose::new(0.051 * 0.3f64.cos(), 0.051 * 0.3f64.sin(), 0.3);
        let h = drive(80, SLOW, 3.0, &[ahead]);
        assert!(h.iter().all(|&m| m == 65), "{h:?}");
    }

    #[test]
    fn one_stalled_wheel_counts_as_a_stall() {
        // the right wheel is commanded at 65, the left at 90: the right stalls
        let cmd = WheelCommand {
            left: 90,
            right: 65,
        };
        let h = drive(80, cmd, 3.0, &[]);
        assert!(*h.last().unwrap() >= 80, "{:?}", h.last());
    }

    #[test]
    fn bounds_and_bad_settings() {
        assert_eq!(bound(40, &StartupParams::default()), [20, 80]);
        let h = drive(250, SLOW, 30.0, &[]);
        assert_eq!(*h.last().unwrap(), 130, "capped at twice the configured");
        let bad = StartupParams {
            bounds: [1.2, 2.0],
            ..StartupParams::default()
        };
        assert!(bad.validate().unwrap_err().contains("bounds"));
        StartupParams::default().validate().unwrap();
    }
}
