//! The pilot rule as this lab applies it (issue #24): about precision, not
//! motion. A lone pilot that must dock nose to tail to an assembly it
//! cannot be brought to drives there itself: before its pair's turn, out
//! of the others' way to a waiting pose far out on its slot's axis; at its
//! turn, a coarse path to a pre-dock pose on that axis
//! (`control::pilot_path`), then the last straight stretch along the axis
//! at its start-up speed, where the knobs' chamfer does the rest.

use super::*;
use crate::control::pilot_path::{in_the_way, plan, Follow, Follower, Workspace};

/// Stages a pilot may pass through in one tick (`pilot_drive`).
const MAX_STAGES_PER_TICK: usize = 6;

/// A pilot on its last stretch that has not come `settle_distance` nearer
/// its slot for this many times `retry_after` starts again from a path.
const FINAL_STALL: f64 = 2.0;

/// Where a pilot docking by itself is, per goal pair.
#[derive(Debug, Clone, PartialEq)]
pub(super) enum PilotMove {
    /// Looking for a path; none was clear at `failed_at` (s), `failures`
    /// times in a row.
    Planning {
        /// When the last search found no clear path.
        failed_at: Option<f64>,
        /// Searches in a row that found none.
        failures: u32,
    },
    /// No path of its own: waiting to be put at `pose` by hand (or for a
    /// clear path, searched for again every `retry_after` from `tried`).
    Placing {
        /// Where the operator is asked to put it (world frame).
        pose: Pose,
        /// When a path was last searched for, s.
        tried: f64,
    },
    /// On the coarse path to the pre-dock pose; since when (s) it has
    /// waited for a robot in its way, if it is waiting.
    Coarse(Follower, Option<f64>),
    /// On the slot's axis: the last straight stretch; the nearest it has
    /// come to its slot along the axis (m) and when (s).
    Final {
        /// The smallest distance to the slot along the axis so far, m.
        best: f64,
        /// When it last came `settle_distance` nearer, s.
        since: f64,
    },
    /// Before its pair's turn: standing at its waiting pose.
    Waiting,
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
    /// Out of the way on its slot's axis until its pair's turn.
    Waiting,
    /// No path of its own: to be put at its pose by hand.
    Placing,
}

impl PilotMove {
    /// A first search for a path.
    pub(super) const START: PilotMove = PilotMove::Planning {
        failed_at: None,
        failures: 0,
    };

    /// The last stretch, from its start.
    pub(super) const FINAL: PilotMove = PilotMove::Final {
        best: f64::INFINITY,
        since: 0.0,
    };

    pub(super) fn stage(&self) -> PilotStage {
        match self {
            PilotMove::Planning { .. } => PilotStage::Planning,
            PilotMove::Coarse(..) => PilotStage::Coarse,
            PilotMove::Final { .. } => PilotStage::Final,
            PilotMove::Waiting => PilotStage::Waiting,
            PilotMove::Placing { .. } => PilotStage::Placing,
        }
    }
}

/// A pilot the operator is asked to put in place by hand (issue #24's
/// `place` step): it found no path of its own.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Placement {
    /// The pilot.
    pub robot: usize,
    /// Where to put it (world frame, m and rad).
    pub pose: Pose,
    /// Within this distance of `pose` (m) ...
    pub tolerance_m: f64,
    /// ... and this heading error (rad) the pilot counts as placed.
    pub tolerance_rad: f64,
}

impl ConfigurationController {
    /// Pilots waiting to be put in place by hand, and where.
    pub fn placements(&self) -> Vec<Placement> {
        let prm = self.params.pilot;
        self.plan
            .pairs
            .iter()
            .zip(&self.pilot_moves)
            .filter_map(|(p, m)| match m {
                PilotMove::Placing { pose, .. } => Some(Placement {
                    robot: p.robots[1],
                    pose: *pose,
                    tolerance_m: prm.arrive,
                    tolerance_rad: prm.arrive_heading,
                }),
                _ => None,
            })
            .collect()
    }

    /// The operator says the pilots asked for are in place (`ctl resume`):
    /// each drives its last stretch from where it stands (and asks again
    /// if it stands off its slot's axis with no path).
    pub fn placed_by_hand(&mut self) {
        for m in &mut self.pilot_moves {
            if matches!(m, PilotMove::Placing { .. }) {
                *m = PilotMove::FINAL;
            }
        }
    }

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

    /// Where the slot of goal pair `p`'s child is (world frame), from the
    /// root, which never moves, and the goal's slots.
    pub(super) fn slot_from_root(&self, p: &GoalPair, poses: &[Pose]) -> Pose {
        let plan = &self.plan;
        let root_slot = plan.slot_poses[plan.robot_slot[plan.root]];
        poses[plan.root].compose(&root_slot.relative(&plan.slot_poses[p.slots[1]]))
    }

    /// Before its pair's turn, the lone pilot of goal pair `k` drives out
    /// of the others' way to a waiting pose `wait_standoff` out along its
    /// slot's axis and stands there; `None` once it stands (braked by the
    /// pilot rule).
    pub(super) fn pilot_wait(
        &mut self,
        now_s: f64,
        k: usize,
        p: &GoalPair,
        poses: &[Pose],
    ) -> Option<[f64; 2]> {
        if self.pilot_moves[k] == PilotMove::Waiting {
            return None;
        }
        let slot = self.slot_from_root(p, poses);
        let out = self.params.pilot.wait_standoff;
        let u = self.pilot_drive(now_s, k, p, &slot, out, 0.0, poses);
        if matches!(self.pilot_moves[k], PilotMove::Final { .. }) {
            self.pilot_moves[k] = PilotMove::Waiting;
            return None;
        }
        Some(u)
    }

    /// The command (v, ω) of the lone pilot of goal pair `k` docking into
    /// `goal`, its slot (world frame), at `now_s`.
    pub(super) fn pilot_dock(
        &mut self,
        now_s: f64,
        k: usize,
        p: &GoalPair,
        goal: &Pose,
        comp: &[usize],
        poses: &[Pose],
    ) -> [f64; 2] {
        if self.pilot_moves[k] == PilotMove::Waiting {
            self.pilot_moves[k] = PilotMove::START;
        }
        let out = self.params.pilot.standoff;
        // Nose to tail beside a neighbour, the last stretch keeps one
        // placing tolerance (`place_distance`) off the neighbour's face.
        // (`pilot_docks`: a pilot docking by itself docks nose to tail)
        let by = self.params.placing.place_distance;
        let aim = self.off_side_neighbour(goal, p.robots[1], comp, poses, by);
        self.pilot_drive(now_s, k, p, goal, out, aim, poses)
    }

    /// The path to the pose `out` (m) along `goal`'s axis on the pilot's
    /// side, then the last stretch into `goal`, `aim` m across its axis
    /// (goal frame).
    #[allow(clippy::too_many_arguments)]
    fn pilot_drive(
        &mut self,
        now_s: f64,
        k: usize,
        p: &GoalPair,
        goal: &Pose,
        out: f64,
        aim: f64,
        poses: &[Pose],
    ) -> [f64; 2] {
        let prm = self.params.pilot;
        let child = p.robots[1];
        let end = Self::pilot_end(p);
        let pre_dock = goal.compose(&Pose::new(end.sign() * out, 0.0, 0.0));
        let pose = poses[child];
        // The path at the top speed, where the pilot turns tightest.
        let speed = self.top_speed(child);
        let settings = prm.path_settings(&self.robots[child], speed);
        let others: Vec<Pose> = (0..poses.len())
            .filter(|&r| r != child)
            .map(|r| poses[r])
            .collect();
        let space = Workspace {
            arena: self.arena,
            side: self.plan.body.side,
            obstacles: &others,
        };
        // A few changes of stage per tick at most (plan → follow → last
        // stretch); a tick never spins.
        for _ in 0..MAX_STAGES_PER_TICK {
            match &mut self.pilot_moves[k] {
                PilotMove::Placing { pose: at, tried } => {
                    let e = at.relative(&pose);
                    if e.x.hypot(e.y) < prm.arrive && wrap_angle(e.theta).abs() < prm.arrive_heading
                    {
                        self.pilot_moves[k] = PilotMove::FINAL;
                        continue;
                    }
                    *at = pre_dock;
                    if now_s - *tried < prm.retry_after {
                        return [0.0, 0.0];
                    }
                    *tried = now_s;
                    let Some(path) = plan(pose, pre_dock, &settings, &space) else {
                        return [0.0, 0.0];
                    };
                    self.pilot_moves[k] = PilotMove::Coarse(Follower::new(path), None);
                }
                PilotMove::Planning {
                    failed_at,
                    failures,
                } => {
                    if failed_at.is_some_and(|t| now_s - t < prm.retry_after) {
                        return [0.0, 0.0];
                    }
                    let failures = *failures + 1;
                    if let Some(path) = plan(pose, pre_dock, &settings, &space) {
                        self.pilot_moves[k] = PilotMove::Coarse(Follower::new(path), None);
                        continue;
                    }
                    self.pilot_moves[k] = if failures >= prm.place_after {
                        PilotMove::Placing {
                            pose: pre_dock,
                            tried: now_s,
                        }
                    } else {
                        PilotMove::Planning {
                            failed_at: Some(now_s),
                            failures,
                        }
                    };
                    return [0.0, 0.0];
                }
                PilotMove::Coarse(follower, waiting) => {
                    // A robot in the way ahead: wait (braked, an obstacle
                    // the others' barrier rows keep clear of) and, after a
                    // while, plan round it.
                    let ahead = follower.ahead(&pose, prm.yield_ahead, 0.01);
                    if in_the_way(&pose, &ahead, &space, prm.yield_gap) {
                        let since = *waiting.get_or_insert(now_s);
                        if now_s - since > 3.0 * prm.retry_after {
                            self.pilot_moves[k] = PilotMove::START;
                        }
                        return [0.0, 0.0];
                    }
                    *waiting = None;
                    match follower.command(&pose, speed, &prm.follow_settings()) {
                        Follow::Drive(u) => return u,
                        Follow::Arrived => self.pilot_moves[k] = PilotMove::FINAL,
                        Follow::OffPath => self.pilot_moves[k] = PilotMove::START,
                    }
                }
                PilotMove::Final { best, since } => {
                    // The pilot in its slot's frame: x along the axis (the
                    // slot at 0, the pre-dock pose at ±standoff), y across.
                    let e = goal.inverse().compose(&pose);
                    let along = end.sign() * e.x;
                    // Driving without coming nearer its slot, it pushes
                    // what it docks to (or sits at its slot unlatched):
                    // it backs out and comes in again. Left driving, a
                    // pilot latched half a body off pushed a whole assembly
                    // across the arena for 60 s.
                    if along < *best - self.params.docking.settle_distance {
                        (*best, *since) = (along, now_s);
                    }
                    let stalled = now_s - *since > FINAL_STALL * prm.retry_after;
                    if stalled
                        || e.y.abs() > prm.off_path
                        || wrap_angle(e.theta).abs() > 4.0 * prm.arrive_heading
                        || along > out + prm.off_path
                    {
                        self.pilot_moves[k] = PilotMove::START;
                        continue;
                    }
                    // The carrot a lookahead further in, `aim` off the
                    // axis: on the axis itself, a pilot 0.3 mm towards a
                    // side neighbour that ends half way along its slot
                    // pushed that neighbour's corner, and the whole
                    // assembly with it, for 15 s.
                    let x = e.x - end.sign() * prm.lookahead;
                    let carrot = goal.transform_point([x, aim]);
                    let way = end.way_in();
                    let slow = self.min_speed(child);
                    return pure_pursuit(&pose, carrot, way, slow, prm.lookahead);
                }
                PilotMove::Waiting => return [0.0, 0.0],
            }
        }
        [0.0, 0.0]
    }
}
