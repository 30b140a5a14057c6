//! How a moving robot comes into its target: the slot of a column head
//! (turned by `staging_tilt`), the side it comes in from, its pre-dock
//! pose, and routes round the others (`control::route`).

use super::*;

impl ConfigurationController {
    /// Staged target pose of `robot`: its slot relative to the root's current
    /// pose, moved back along the goal x axis by its staging level.
    ///
    /// The column is also turned by `staging_tilt` about its head robot's
    /// slot, so that travelling into place it closes the last millimetres
    /// sideways and presses its knobs in (the paper's θ_bias for
    /// side-by-side pairs), instead of sliding along the other column's
    /// face. `side` is the side its approach comes from (−1 behind: it
    /// drives forward, so it turns towards the column it will join; +1 in
    /// front: it backs in, so it turns away, and its tail leads the press).
    pub(super) fn staged_target(&self, robot: usize, poses: &[Pose], end: End) -> Pose {
        self.staged_target_tilted(robot, poses, -end.sign() * self.params.placing.staging_tilt)
    }

    /// Who moves in pair `k` (`pair`) and the approach it drives: the
    /// child docking, once the parent is placed; before that the parent,
    /// placing itself.
    pub(super) fn mover(&self, k: usize, pair: &GoalPair) -> (usize, &Approach) {
        let [parent, child] = pair.robots;
        if self.placed[parent] {
            (child, &self.approach[k])
        } else {
            (parent, &self.pre_approach[k])
        }
    }

    /// Where pair `k`'s mover (`mover`) drives to: the child's slot off
    /// its placed parent, or the parent's staging pose.
    pub(super) fn mover_target(&self, k: usize, pair: &GoalPair, poses: &[Pose]) -> Pose {
        let parent = pair.robots[0];
        if self.placed[parent] {
            poses[parent].compose(&pair.relative)
        } else {
            self.staged_target(parent, poses, self.pre_approach[k].end)
        }
    }

    /// `staged_target` with the column turned by `staging_tilt` rad.
    pub(super) fn staged_target_tilted(
        &self,
        robot: usize,
        poses: &[Pose],
        staging_tilt: f64,
    ) -> Pose {
        let plan = &self.plan;
        let root = plan.root;
        let g_root = plan.slot_poses[plan.robot_slot[root]];
        let g = plan.slot_poses[plan.robot_slot[robot]];
        let depth = plan.stage_depth[robot] as f64;
        let staged = if depth == 0.0 {
            g
        } else {
            let head = plan.slot_poses[plan.robot_slot[plan.stage_anchor[robot]]];
            let tilt = plan.stage_side[robot] * staging_tilt;
            // the head turned about its slot's centre
            let head_staged = head.compose(&Pose::new(0.0, 0.0, tilt));
            head_staged.compose(&head.relative(&g))
        };
        poses[root].compose(&g_root.relative(&staged))
    }

    /// The end of `target`'s axis from which `robot` comes into it (to couple with `partner`, whose body a
    /// corridor may not pass through): the one whose corridor (the pre-dock
    /// distance straight into the target) runs along or through other
    /// robots' bodies least by more than `SIDE_MARGIN`, else `default` (the
    /// end taken so far, once there is one). Sliding along a face passes
    /// connection points that match at the wrong offset, and a body in the
    /// corridor blocks it. Each approach from a side that ended in an
    /// unplanned coupling (`failed`: behind, in front) adds `FAILED_SIDE`.
    pub(super) fn approach_end(
        &self,
        target: &Pose,
        robot: usize,
        partner: Option<usize>,
        poses: &[Pose],
        default: End,
        failed: [u32; 2],
    ) -> End {
        let side = self.plan.body.side;
        let steps = 20;
        // Bodies whose centres are further than this from a point are more
        // than 2 mm from a body there (circumscribed circles): skipping them
        // changes no cost and keeps this O(neighbours), not O(N).
        let near = side * std::f64::consts::SQRT_2 + 0.002;
        let reach = self.params.docking.predock_distance + near;
        let candidates: Vec<(usize, &Pose)> = poses
            .iter()
            .enumerate()
            .filter(|(j, q)| *j != robot && q.distance(target) <= reach)
            .collect();
        let cost = |end: End| -> f64 {
            let mut c = 0.0;
            for k in 1..=steps {
                let t = self.params.docking.predock_distance * k as f64 / steps as f64;
                let p = target.compose(&Pose::new(end.sign() * t, 0.0, 0.0));
                for &(j, q) in &candidates {
                    if p.distance(q) > near {
                        continue;
                    }
                    let d = separation(side, &p, q);
                    if d < -0.002 && Some(j) == partner {
                        c += 1000.0; // through the partner: no way in
                    } else if d < -0.002 {
                        c += 10.0; // through a body (it may make way)
                    } else if d < 0.002 {
                        c += 1.0; // along a face
                    }
                }
            }
            c
        };
        let (back, front) = (
            cost(End::Behind) + FAILED_SIDE * failed[End::Behind.index()] as f64,
            cost(End::InFront) + FAILED_SIDE * failed[End::InFront.index()] as f64,
        );
        if back + SIDE_MARGIN < front {
            End::Behind
        } else if front + SIDE_MARGIN < back {
            End::InFront
        } else {
            default
        }
    }

    /// The way into `target` for an approach still in its far field: the
    /// end it comes in from (`approach_end`, keeping the one taken unless
    /// the other is clearly better) and how far out its pre-dock pose lies
    /// (`clear_predock`).
    pub(super) fn way_in(
        &self,
        target: &Pose,
        robot: usize,
        partner: Option<usize>,
        poses: &[Pose],
        a: &Approach,
    ) -> (End, f64) {
        let end = self.approach_end(target, robot, partner, poses, a.end, a.failed);
        (end, self.clear_predock(target, end, robot, poses))
    }

    /// How far out at `end` of `target` (m) the pre-dock pose must lie
    /// for `robot`'s body there to stand `PREDOCK_CLEARANCE` clear of every
    /// other robot: `predock_distance`, or further out when the target's
    /// axis runs beside robots (an inner slot of a mesh column), so that
    /// the robot is on the axis, with its heading, before it passes them;
    /// at most twice `predock_distance`.
    pub(super) fn clear_predock(
        &self,
        target: &Pose,
        end: End,
        robot: usize,
        poses: &[Pose],
    ) -> f64 {
        let base = self.params.docking.predock_distance;
        let l = self.plan.body.side;
        let near = 2.0 * l + 2.0 * base;
        let others: Vec<&Pose> = poses
            .iter()
            .enumerate()
            .filter(|&(j, q)| j != robot && q.distance(target) < near)
            .map(|(_, q)| q)
            .collect();
        let steps = 20;
        (0..=steps)
            .map(|k| base * (1.0 + k as f64 / steps as f64))
            .find(|&t| {
                let p = target.compose(&Pose::new(end.sign() * t, 0.0, 0.0));
                others
                    .iter()
                    .all(|q| separation(l, &p, q) >= PREDOCK_CLEARANCE)
            })
            .unwrap_or(base)
    }

    /// The robot `robot` joins the structure beside, if it joins through a
    /// cross pair (side on, the head of a staged column) rather than nose
    /// to tail.
    pub(super) fn side_on_partner(&self, pairs: &[GoalPair], robot: usize) -> Option<usize> {
        let depth = &self.plan.stage_depth;
        pairs
            .iter()
            .find(|p| p.robots[1] == robot)
            .filter(|p| depth[robot] > depth[p.robots[0]])
            .map(|p| p.robots[0])
    }

    /// Every docking approach `robot` drives in starts again from its far
    /// field (one more retry).
    pub(super) fn restart_approaches(&mut self, pairs: &[GoalPair], robot: usize) {
        for (k, p) in pairs.iter().enumerate() {
            if self.phase[k] != PairPhase::Executing {
                continue;
            }
            let [parent, child] = p.robots;
            let a = if child == robot && self.placed[parent] {
                &mut self.approach[k]
            } else if parent == robot && !self.placed[parent] {
                &mut self.pre_approach[k]
            } else {
                continue;
            };
            *a = a.after_release(MAX_AIM_SCALE);
        }
    }

    /// A lone robot in the far field of its approach whose straight way to
    /// its aim passes another robot follows a route round them instead
    /// (`control::route`): Eq. 2 alone drives it through them, often
    /// through the very robot it docks to. Its destination's aim becomes the
    /// route's carrot, for the guard.
    pub(super) fn detour_far_field(
        &mut self,
        now_s: f64,
        target: &mut [[f64; 2]],
        destination: &mut [Option<Destination>],
        comp_size: &[usize],
        comp: &[usize],
        poses: &[Pose],
    ) {
        let prm = self.params;
        let side = self.plan.body.side;
        let n = poses.len();
        for r in 0..n {
            let Some(h) = destination[r].as_mut() else {
                self.routes[r] = None;
                continue;
            };
            if !h.far || comp_size[comp[r]] != 1 {
                self.routes[r] = None;
                continue;
            }
            let others: Vec<Pose> = (0..n).filter(|&j| j != r).map(|j| poses[j]).collect();
            let Some(carrot) = self.detour(r, now_s, poses[r], h.aim, &others) else {
                continue;
            };
            h.aim = carrot;
            let local = poses[r].inverse().transform_point(carrot);
            // A carrot abeam (a turn on the spot, which the region does not
            // allow) is taken the way the approach drove when the route was
            // made, and that way is kept: taken by the sign of each tick's
            // command, a robot whose Eq. 2 asked to turn on the spot went
            // forward one tick and back the next, and rocked there for good.
            let kept = self.routes[r].as_ref().map_or(Way::Forward, |k| k.way);
            let fresh = self.routes[r].as_ref().is_none_or(|k| k.since == now_s);
            let way = if local[0] < -0.5 * side {
                Way::Backward
            } else if local[0] > 0.5 * side {
                Way::Forward
            } else if fresh && target[r][0] != 0.0 {
                Way::of(target[r][0])
            } else {
                kept
            };
            if let Some(k) = self.routes[r].as_mut() {
                k.way = way;
            }
            // a pilot's start-up speed is above the route's cap
            let slowest = 1.2 * self.min_speed(r);
            let speed = (prm.align.k_rho * dist(poses[r].position(), carrot))
                .clamp(slowest, ROUTE_SPEED.max(slowest));
            let region = &self.robots[r].region;
            target[r] = region.fit_curvature(
                pure_pursuit(&poses[r], carrot, way, speed, prm.docking.lookahead),
                region.v_max,
            );
        }
    }

    /// The side (`Approach::set_neighbour_side`) on which `target` touches
    /// robots of other assemblies than `robot`'s side on; `None` on neither
    /// or on both.
    pub(super) fn neighbour_side(
        &self,
        target: &Pose,
        robot: usize,
        comp: &[usize],
        poses: &[Pose],
    ) -> Option<Side> {
        let others = (0..poses.len())
            .filter(|&j| comp[j] != comp[robot])
            .map(|j| &poses[j]);
        match crate::geometry::sides_on(self.plan.body.side, target, others) {
            (true, false) => Some(Side::Left),
            (false, true) => Some(Side::Right),
            _ => None,
        }
    }

    /// `by` m across `target`'s axis (its frame), away from the robot of
    /// another assembly that `target` touches side on (`neighbour_side`);
    /// 0 with none, or with one on each side.
    pub(super) fn off_side_neighbour(
        &self,
        target: &Pose,
        robot: usize,
        comp: &[usize],
        poses: &[Pose],
        by: f64,
    ) -> f64 {
        self.neighbour_side(target, robot, comp, poses)
            .map_or(0.0, |side| -side.sign() * by)
    }

    /// If the straight way from `robot` at `pose` to `aim` passes too close
    /// to another robot, the point one look-ahead along a route round them.
    pub(super) fn detour(
        &mut self,
        robot: usize,
        now_s: f64,
        pose: Pose,
        aim: [f64; 2],
        obstacles: &[Pose],
    ) -> Option<[f64; 2]> {
        let side = self.plan.body.side;
        let s = RouteSettings::for_body(side);
        // A robot on a route leaves it for the straight way only once that
        // is clear by a further margin: at one threshold, a straight way
        // grazing a body was clear one tick and blocked the next, the robot
        // switched between Eq. 2 and the route each time, and it rocked on
        // the spot.
        let strict = RouteSettings {
            clearance: s.clearance + ROUTE_MARGIN,
            ..s
        };
        let check = if self.routes[robot].is_some() {
            &strict
        } else {
            &s
        };
        if segment_clear(pose.position(), aim, obstacles, check) {
            self.routes[robot] = None;
            return None;
        }
        if let Some(carrot) = self.routes[robot]
            .as_mut()
            .and_then(|kept| kept.carrot(now_s, pose.position(), aim, side))
        {
            return Some(carrot);
        }
        let way = self.routes[robot].as_ref().map_or(Way::Forward, |k| k.way);
        let kept = route(pose.position(), aim, obstacles, &s).map(|path| KeptRoute {
            path,
            aim,
            since: now_s,
            way,
        });
        self.routes[robot] = kept;
        self.routes[robot].as_ref().map(KeptRoute::first_carrot)
    }
}
