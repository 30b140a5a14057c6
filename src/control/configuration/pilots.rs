//! The pilot rule as this lab applies it (issue #24): about precision, not
//! motion. A lone pilot that must dock nose to tail to an assembly it
//! cannot be brought to drives there itself: a coarse path to a pre-dock
//! pose on its slot's axis (`control::pilot_path`), then the last straight
//! stretch along the axis at its start-up speed, where the knobs' chamfer
//! does the rest.

use super::*;
use crate::control::pilot_path::{plan, Follow, Follower, Workspace};

/// Where a pilot docking by itself is, per goal pair.
#[derive(Debug, Clone, PartialEq)]
pub(super) enum PilotMove {
    /// Looking for a path; none was clear at `failed_at` (s).
    Planning {
        /// When the last search found no clear path.
        failed_at: Option<f64>,
    },
    /// On the coarse path to the pre-dock pose.
    Coarse(Follower),
    /// On the slot's axis: the last straight stretch.
    Final,
}

/// What a pilot docking by itself is doing, for the tick report.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum PilotStage {
    /// No clear path yet: standing.
    Planning,
    /// Driving its coarse path to the pre-dock pose.
    Coarse,
    /// On the slot's axis, driving in.
    Final,
}

impl PilotMove {
    pub(super) fn stage(&self) -> PilotStage {
        match self {
            PilotMove::Planning { .. } => PilotStage::Planning,
            PilotMove::Coarse(_) => PilotStage::Coarse,
            PilotMove::Final => PilotStage::Final,
        }
    }
}

impl ConfigurationController {
    /// Whether the child of goal pair `p` is a lone pilot that docks by
    /// itself (nose to tail: along its own axis).
    pub(super) fn pilot_docks(&self, p: &GoalPair, alone: bool) -> bool {
        let child = p.robots[1];
        alone
            && self.robots[child].kind == RobotKind::Pilot
            && p.relative.x.abs() > p.relative.y.abs()
    }

    /// The end of its slot's axis a pilot docking by itself comes in from:
    /// the one away from its parent.
    pub(super) fn pilot_end(p: &GoalPair) -> End {
        End::of(-p.relative.inverse().x)
    }

    /// The command (v, ω) of the lone pilot of goal pair `k` docking into
    /// `goal`, its slot (world frame), at `now_s`.
    pub(super) fn pilot_dock(
        &mut self,
        now_s: f64,
        k: usize,
        p: &GoalPair,
        goal: &Pose,
        poses: &[Pose],
    ) -> [f64; 2] {
        let prm = self.params.pilot;
        let child = p.robots[1];
        let end = Self::pilot_end(p);
        let pre_dock = goal.compose(&Pose::new(end.sign() * prm.standoff, 0.0, 0.0));
        let pose = poses[child];
        // The path at the top speed, where the pilot turns tightest.
        let speed = self.top_speed(child);
        loop {
            match &mut self.pilot_moves[k] {
                PilotMove::Planning { failed_at } => {
                    if failed_at.is_some_and(|t| now_s - t < prm.retry_after) {
                        return [0.0, 0.0];
                    }
                    let others: Vec<Pose> = (0..poses.len())
                        .filter(|&r| r != child)
                        .map(|r| poses[r])
                        .collect();
                    let space = Workspace {
                        arena: self.arena,
                        side: self.plan.body.side,
                        obstacles: &others,
                    };
                    let settings = prm.path_settings(&self.robots[child], speed);
                    match plan(pose, pre_dock, &settings, &space) {
                        Some(path) => {
                            self.pilot_paths += 1;
                            self.pilot_moves[k] = PilotMove::Coarse(Follower::new(path));
                        }
                        None => {
                            self.pilot_moves[k] = PilotMove::Planning {
                                failed_at: Some(now_s),
                            };
                            return [0.0, 0.0];
                        }
                    }
                }
                PilotMove::Coarse(follower) => {
                    match follower.command(&pose, speed, &prm.follow_settings()) {
                        Follow::Drive(u) => return u,
                        Follow::Arrived => self.pilot_moves[k] = PilotMove::Final,
                        Follow::OffPath => {
                            self.pilot_moves[k] = PilotMove::Planning { failed_at: None }
                        }
                    }
                }
                PilotMove::Final => {
                    // The pilot in its slot's frame: x along the axis (the
                    // slot at 0, the pre-dock pose at ±standoff), y across.
                    let e = goal.inverse().compose(&pose);
                    let out = end.sign() * e.x;
                    if e.y.abs() > prm.off_path
                        || wrap_angle(e.theta).abs() > 4.0 * prm.arrive_heading
                        || out > prm.standoff + prm.off_path
                    {
                        self.pilot_moves[k] = PilotMove::Planning { failed_at: None };
                        continue;
                    }
                    // The carrot on the axis, a lookahead further in.
                    let carrot = goal.transform_point([e.x - end.sign() * prm.lookahead, 0.0]);
                    let way = end.way_in();
                    let slow = self.min_speed(child);
                    return pure_pursuit(&pose, carrot, way, slow, prm.lookahead);
                }
            }
        }
    }
}
