//! Step 4: one role per robot (`control::role`), decided from the pair
//! phases and the assemblies before any command is computed, and the
//! targets of the two roles that drive an approach (docking, placing).

use super::*;

impl ConfigurationController {
    /// The role of every robot this tick and, per assembly, its leader: the
    /// busy robot whose target the assembly moves with (`usize::MAX`: none).
    ///
    /// - The child of an executing pair whose parent is in place docks; a
    ///   lone pilot docking nose to tail does so by itself.
    /// - The parent of an executing pair not in place places itself; its
    ///   child stands by.
    /// - A lone pilot whose pair waits (its turn, or its parent's
    ///   placement) drives to its waiting pose.
    /// - Every other member of an assembly with a leader follows it.
    /// - The rest are in place (the root, placed robots) or idle.
    pub(super) fn decide_roles(
        &self,
        pairs: &[GoalPair],
        comp: &[usize],
        comp_size: &[usize],
    ) -> (Vec<Role>, Vec<usize>) {
        let n = comp.len();
        let mut roles: Vec<Role> = (0..n)
            .map(|r| {
                if self.placed[r] {
                    Role::InPlace
                } else {
                    Role::Idle
                }
            })
            .collect();
        let mut leader = vec![usize::MAX; n];
        for (k, p) in pairs.iter().enumerate() {
            if self.phase[k] != PairPhase::Executing {
                continue;
            }
            let [parent, child] = p.robots;
            if !self.placed[parent] {
                roles[parent] = Role::Placing { pair: k };
                roles[child] = Role::StandingBy { pair: k };
            } else if self.pilot_docks(p, comp_size[comp[child]] == 1) {
                roles[child] = Role::PilotDocking { pair: k };
            } else {
                roles[child] = Role::Docking { pair: k };
            }
            leader[comp[parent]] = parent;
            leader[comp[child]] = child;
        }
        for (k, p) in pairs.iter().enumerate() {
            let [parent, child] = p.robots;
            let waits = match self.phase[k] {
                PairPhase::Pending => true,
                PairPhase::Executing => !self.placed[parent],
                PairPhase::Connected => false,
            };
            if waits && self.pilot_docks(p, comp_size[comp[child]] == 1) {
                roles[child] = Role::PilotWaiting { pair: k };
            }
        }
        for r in 0..n {
            let l = leader[comp[r]];
            if comp_size[comp[r]] > 1 && l != usize::MAX && l != r {
                roles[r] = Role::Follower { leader: l };
            }
        }
        (roles, leader)
    }
}

impl ConfigurationController {
    /// A docking robot's target input (Eq. 2 and the approach,
    /// `control::align`) for executing pair `k` = `p`, and where it is
    /// going, for the filters after it.
    pub(super) fn docking_target(
        &mut self,
        k: usize,
        p: &GoalPair,
        comp: &[usize],
        comp_size: &[usize],
        poses: &[Pose],
    ) -> ([f64; 2], Destination) {
        let prm = self.params;
        let [parent, child] = p.robots;
        let goal = poses[parent].compose(&p.relative);
        let can_steer = comp_size[comp[child]] == 1;
        let min_speed = self.min_speed(child);
        if self.approach[k].far_field() {
            let a = self.approach[k];
            let (end, predock) = self.way_in(&goal, child, Some(parent), poses, &a);
            self.approach[k].set_end(end);
            self.approach[k].set_predock(predock);
        }
        let side = if can_steer {
            self.neighbour_side(&goal, child, comp, poses)
        } else {
            None
        };
        self.approach[k].set_neighbour_side(side);
        // Nose to tail: keep clear of the side neighbour's face while
        // sliding past it, closing onto the axis over the last stretch,
        // since the slot itself is flush with that face (`AIM_TAPER_BODIES`).
        let nose_to_tail = p.relative.x.abs() > p.relative.y.abs();
        let aim = match side {
            Some(side) if nose_to_tail => -side.sign() * prm.docking.neighbour_clearance,
            _ => 0.0,
        };
        let taper = AIM_TAPER_BODIES * self.plan.body.side;
        self.approach[k].set_lateral_aim(aim, taper);
        let u = self.approach[k].command(&poses[child], &goal, can_steer, min_speed, &prm);
        (u, Destination::of(goal, &self.approach[k]))
    }

    /// A column head's target input on its way to its staging pose beside
    /// the structure (executing pair `k`, whose parent it is), and where
    /// it is going.
    pub(super) fn placing_target(
        &mut self,
        k: usize,
        parent: usize,
        comp: &[usize],
        poses: &[Pose],
    ) -> ([f64; 2], Destination) {
        let prm = self.params;
        let min_speed = self.min_speed(parent);
        if self.pre_approach[k].far_field() {
            let straight = self.staged_target_tilted(parent, poses, 0.0);
            let a = self.pre_approach[k];
            let (end, predock) = self.way_in(&straight, parent, None, poses, &a);
            self.pre_approach[k].set_end(end);
            self.pre_approach[k].set_predock(predock);
        }
        let tp = self.staged_target(parent, poses, self.pre_approach[k].end);
        // No side press here: a placement must end in its pose.
        self.pre_approach[k].set_neighbour_side(None);
        // After a failed try from this end, one placing tolerance off the
        // face of the column it joins; more once its tries ended latched
        // short of its slot (each unplanned coupling doubles the share,
        // up to twice; a stall halves it, but not below one tolerance).
        let a = &self.pre_approach[k];
        let aim = if a.failed[a.end.index()] > 0 {
            let scale = a.aim_scale.max(1.0);
            self.off_side_neighbour(&tp, parent, comp, poses, scale * prm.placing.place_distance)
        } else {
            0.0
        };
        self.pre_approach[k].set_fixed_aim(aim, HEAD_AIM_TAPER_BODIES * self.plan.body.side);
        let u = self.pre_approach[k].command(&poses[parent], &tp, true, min_speed, &prm);
        (u, Destination::of(tp, &self.pre_approach[k]))
    }
}
