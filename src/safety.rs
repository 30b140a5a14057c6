//! Safety rules between the controller and the robots, pure (time comes in
//! as a value), shared by the in-process simulation and the daemon.
//!
//! The firmware holds its last command for ever, so the ground station must
//! send explicit stops:
//! - a robot whose pose is older than `stale_after` is stopped, and so is
//!   every robot coupled to it or executing a pair with it, until it is seen
//!   again;
//! - a robot outside the arena (if one is set) is stopped, with its partners;
//! - when no frame has arrived for `stale_after`, every robot is stopped, and
//!   the stop is repeated every `repeat_stop` while the stream is gone (UDP
//!   loses datagrams);
//! - an operator stop holds every robot until resumed.

use crate::drive::WheelCommand;
use crate::geometry::Pose;
use serde::{Deserialize, Serialize};

/// Safety thresholds.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SafetyParams {
    /// A pose older than this is stale, s.
    pub stale_after: f64,
    /// While the mocap stream is gone, stops are repeated this often, s.
    pub repeat_stop: f64,
    /// Optional arena `[[x_min, y_min], [x_max, y_max]]` (m): a robot whose
    /// centre leaves it is stopped.
    pub arena: Option<[[f64; 2]; 2]>,
    /// A robot that has not answered a command for this long (s) is taken
    /// as out of reach and held, with its partners.
    pub link_timeout: f64,
    /// A tick longer than this fraction of the frame period is counted and
    /// warned about (the station then ticks only on the newest frame).
    pub tick_budget: f64,
}

impl Default for SafetyParams {
    fn default() -> Self {
        SafetyParams {
            stale_after: 0.15,
            repeat_stop: 0.2,
            arena: None,
            link_timeout: 0.5,
            tick_budget: 0.5,
        }
    }
}

/// Why a robot is held at `0,0`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum HoldReason {
    /// Never seen, or not seen for `stale_after`.
    Stale,
    /// Outside the arena.
    OutOfArena,
    /// Coupled to, or executing a pair with, a held robot.
    Partner,
    /// Its link is silent: no answer for `link_timeout`.
    LinkLost,
    /// Operator stop.
    Operator,
}

/// Tracks pose ages and decides which robots must be held.
#[derive(Debug, Clone)]
pub struct Supervisor {
    params: SafetyParams,
    last_seen: Vec<Option<f64>>,
    last_pose: Vec<Pose>,
    last_frame: Option<f64>,
    last_blackout_stop: Option<f64>,
    operator_stop: bool,
    first_command: Option<f64>,
    last_answer: Vec<Option<f64>>,
}

impl Supervisor {
    /// A supervisor for `n` robots whose last known poses start at `initial`.
    pub fn new(params: SafetyParams, initial: Vec<Pose>) -> Self {
        let n = initial.len();
        Supervisor {
            params,
            last_seen: vec![None; n],
            last_pose: initial,
            last_frame: None,
            last_blackout_stop: None,
            operator_stop: false,
            first_command: None,
            last_answer: vec![None; n],
        }
    }

    /// Records a frame captured at `now` (s): `None` for an occluded robot.
    pub fn observe(&mut self, now: f64, poses: &[Option<Pose>]) {
        for (k, p) in poses.iter().enumerate().take(self.last_pose.len()) {
            if let Some(p) = p {
                self.last_pose[k] = *p;
                self.last_seen[k] = Some(now);
            }
        }
        self.last_frame = Some(now);
        self.last_blackout_stop = None;
    }

    /// Records that commands went out at `now` (starts the link clocks).
    pub fn commands_sent(&mut self, now: f64) {
        self.first_command.get_or_insert(now);
    }

    /// Records an answer from `robot` at `now`.
    pub fn answered(&mut self, robot: usize, now: f64) {
        if let Some(a) = self.last_answer.get_mut(robot) {
            *a = Some(now);
        }
    }

    /// Whether `robot`'s link has been silent for `link_timeout` at `now`.
    pub fn link_lost(&self, robot: usize, now: f64) -> bool {
        let Some(t0) = self.first_command else {
            return false;
        };
        let since = self.last_answer[robot].unwrap_or(t0);
        now - since > self.params.link_timeout
    }

    /// The last known pose of every robot (what the controller ticks on).
    pub fn poses(&self) -> &[Pose] {
        &self.last_pose
    }

    /// Seconds since `robot` was last seen at `now` (infinite if never).
    pub fn age(&self, robot: usize, now: f64) -> f64 {
        self.last_seen[robot].map_or(f64::INFINITY, |t| now - t)
    }

    /// Sets or clears the operator stop.
    pub fn set_operator_stop(&mut self, stop: bool) {
        self.operator_stop = stop;
    }

    /// Whether the operator stop is set.
    pub fn operator_stop(&self) -> bool {
        self.operator_stop
    }

    /// Which robots must be held at `now`. `links` are the robot pairs that
    /// are coupled or executing a pair: a held robot holds its partners
    /// (transitively, since a coupled assembly moves as one).
    pub fn holds(&self, now: f64, links: &[[usize; 2]]) -> Vec<Option<HoldReason>> {
        let n = self.last_pose.len();
        let mut hold: Vec<Option<HoldReason>> = (0..n)
            .map(|k| {
                if self.operator_stop {
                    return Some(HoldReason::Operator);
                }
                if self.age(k, now) > self.params.stale_after {
                    return Some(HoldReason::Stale);
                }
                if self.link_lost(k, now) {
                    return Some(HoldReason::LinkLost);
                }
                let p = self.last_pose[k];
                match self.params.arena {
                    Some([lo, hi]) if p.x < lo[0] || p.y < lo[1] || p.x > hi[0] || p.y > hi[1] => {
                        Some(HoldReason::OutOfArena)
                    }
                    _ => None,
                }
            })
            .collect();
        loop {
            let mut changed = false;
            for &[a, b] in links {
                if a >= n || b >= n {
                    continue;
                }
                if hold[a].is_some() && hold[b].is_none() {
                    hold[b] = Some(HoldReason::Partner);
                    changed = true;
                } else if hold[b].is_some() && hold[a].is_none() {
                    hold[a] = Some(HoldReason::Partner);
                    changed = true;
                }
            }
            if !changed {
                break;
            }
        }
        hold
    }

    /// Replaces the command of every held robot by the stop.
    pub fn apply(holds: &[Option<HoldReason>], commands: &mut [WheelCommand]) {
        for (c, h) in commands.iter_mut().zip(holds) {
            if h.is_some() {
                *c = WheelCommand::STOP;
            }
        }
    }

    /// Call between frames: `true` when no frame has arrived for
    /// `stale_after` and a (repeated) stop to every robot is due now.
    pub fn blackout_stop_due(&mut self, now: f64) -> bool {
        let silent = self
            .last_frame
            .is_none_or(|t| now - t > self.params.stale_after);
        if !silent {
            return false;
        }
        let due = self
            .last_blackout_stop
            .is_none_or(|t| now - t >= self.params.repeat_stop);
        if due {
            self.last_blackout_stop = Some(now);
        }
        due
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sup(n: usize) -> Supervisor {
        Supervisor::new(SafetyParams::default(), vec![Pose::default(); n])
    }

    #[test]
    fn stale_robots_hold_their_partners() {
        let mut s = sup(4);
        let all = vec![Some(Pose::new(0.1, 0.0, 0.0)); 4];
        s.observe(0.0, &all);
        assert!(s.holds(0.1, &[[0, 1]]).iter().all(|h| h.is_none()));
        // robot 1 occluded from t = 0.1; robots 0 and 1 are coupled, 1 and 2 executing
        for k in 1..=3 {
            let t = 0.1 * k as f64;
            s.observe(t, &[all[0], None, all[2], all[3]]);
        }
        let h = s.holds(0.3, &[[0, 1], [1, 2]]);
        assert_eq!(
            h,
            vec![
                Some(HoldReason::Partner),
                Some(HoldReason::Stale),
                Some(HoldReason::Partner),
                None
            ]
        );
        assert!((s.age(1, 0.3) - 0.3).abs() < 1e-12);
        // seen again: released
        s.observe(0.4, &all);
        assert!(s.holds(0.4, &[[0, 1], [1, 2]]).iter().all(|h| h.is_none()));
        let mut cmds = vec![
            WheelCommand {
                left: 90,
                right: 90
            };
            4
        ];
        Supervisor::apply(&h, &mut cmds);
        assert_eq!(
            cmds[3],
            WheelCommand {
                left: 90,
                right: 90
            }
        );
        assert!(cmds[..3].iter().all(|c| c.is_stop()));
    }

    #[test]
    fn never_seen_arena_and_operator() {
        let mut s = Supervisor::new(
            SafetyParams {
                arena: Some([[-1.0, -1.0], [1.0, 1.0]]),
                ..Default::default()
            },
            vec![Pose::default(); 2],
        );
        assert!(s
            .holds(0.0, &[])
            .iter()
            .all(|h| *h == Some(HoldReason::Stale)));
        s.observe(
            0.0,
            &[
                Some(Pose::new(0.5, 0.0, 0.0)),
                Some(Pose::new(1.5, 0.0, 0.0)),
            ],
        );
        assert_eq!(s.holds(0.0, &[]), vec![None, Some(HoldReason::OutOfArena)]);
        s.set_operator_stop(true);
        assert!(s
            .holds(0.0, &[])
            .iter()
            .all(|h| *h == Some(HoldReason::Operator)));
    }

    #[test]
    fn a_silent_link_holds_the_robot_and_its_partners() {
        let mut s = sup(3);
        let all = vec![Some(Pose::default()); 3];
        s.observe(0.0, &all);
        s.commands_sent(0.0);
        for k in 0..3 {
            s.answered(k, 0.1);
        }
        s.observe(0.7, &all);
        s.answered(0, 0.65);
        s.answered(2, 0.65);
        // robot 1 last answered at 0.1: silent for 0.6 s > 0.5 s
        assert_eq!(
            s.holds(0.7, &[[0, 1]]),
            vec![Some(HoldReason::Partner), Some(HoldReason::LinkLost), None]
        );
        s.answered(1, 0.7);
        assert!(s.holds(0.7, &[[0, 1]]).iter().all(|h| h.is_none()));
    }

    #[test]
    fn blackout_stops_repeat_while_the_stream_is_gone() {
        let mut s = sup(1);
        s.observe(0.0, &[Some(Pose::default())]);
        assert!(!s.blackout_stop_due(0.1));
        assert!(s.blackout_stop_due(0.16));
        assert!(!s.blackout_stop_due(0.2));
        assert!(s.blackout_stop_due(0.37));
        s.observe(0.4, &[Some(Pose::default())]);
        assert!(!s.blackout_stop_due(0.45));
    }
}
