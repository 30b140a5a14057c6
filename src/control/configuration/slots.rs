//! Who holds which slot: early latches trade slots (`control::reassign`),
//! pairs turn towards a placed robot, placement spreads through assemblies.

use super::*;

impl ConfigurationController {
    /// Step 0 (`control::reassign`): a lone robot that has sat flush for
    /// `connect_window` in the goal slot of another lone, unplaced robot of
    /// its kind, as seen from a robot in place beside it, trades slots
    /// with that robot: it is in place, and the pairs of both slots start
    /// again from pending (the early-latch rule connects those it already
    /// sits in). Returns the trades `[robot, robot it traded with]`.
    pub(super) fn reassign_early_latches(
        &mut self,
        now: f64,
        pairs: &mut Vec<GoalPair>,
        poses: &[Pose],
        comp: &[usize],
    ) -> Vec<[usize; 2]> {
        let n = poses.len();
        let prm = self.params;
        let body = self.plan.body;
        let sizes = assembly_sizes(comp);
        let lone = |r: usize| sizes[comp[r]] == 1;
        let remaining: Vec<[usize; 2]> = (0..pairs.len())
            .filter(|&k| self.phase[k] != PairPhase::Connected)
            .map(|k| pairs[k].slots)
            .collect();
        let mut filled_now = vec![false; n];
        for x in (0..n).filter(|&x| self.placed[x]) {
            filled_now[self.plan.robot_slot[x]] = true;
        }
        let mut fits = std::collections::BTreeMap::new();
        for r in (0..n).filter(|&r| !self.placed[r] && lone(r)) {
            for q in (0..n).filter(|&q| q != r && self.placed[q]) {
                if engaged(&body, &poses[q], &poses[r], prm.release.release_distance).is_none() {
                    continue;
                }
                let Some(t) = reassign::slot_taken(
                    &self.plan,
                    poses,
                    r,
                    q,
                    2.0 * prm.coupling.connect_distance,
                    2.0 * prm.coupling.connect_heading,
                ) else {
                    continue;
                };
                let u = self.plan.slot_robot[t];
                let fillable = || {
                    let mut filled = filled_now.clone();
                    filled[t] = true;
                    reassign::fill_order_reachable(
                        &self.plan,
                        &filled,
                        &remaining,
                        prm.docking.predock_distance,
                    )
                };
                if u != self.plan.root
                    && !self.placed[u]
                    && lone(u)
                    && self.robots[u].kind == self.robots[r].kind
                    && fillable()
                {
                    let since = self.fits.get(&[r, u]).copied().unwrap_or(now);
                    fits.insert([r, u], since);
                }
            }
        }
        self.fits = fits;
        // One trade a tick: the fill-order check above saw the slots as
        // they were before any trade.
        let due = self
            .fits
            .iter()
            .find(|(_, &since)| now - since >= prm.coupling.connect_window)
            .map(|(&k, _)| k);
        let mut traded = Vec::new();
        if let Some([r, u]) = due {
            self.plan.pairs = std::mem::take(pairs);
            let swapped = self.plan.swap_robots(r, u);
            *pairs = std::mem::take(&mut self.plan.pairs);
            if !swapped {
                return traded;
            }
            for (k, p) in pairs.iter().enumerate() {
                if !(p.robots.contains(&r) || p.robots.contains(&u)) {
                    continue;
                }
                if self.phase[k] == PairPhase::Executing {
                    self.phase[k] = PairPhase::Pending;
                }
                self.restart_pair(k);
            }
            self.refresh_busy(pairs);
            for x in [r, u] {
                self.release[x] = None;
                self.routes[x] = None;
            }
            self.placed[r] = true;
            self.release_tries
                .retain(|k, _| !(k.contains(&r) || k.contains(&u)));
            self.touching
                .retain(|k, _| !(k.contains(&r) || k.contains(&u)));
            self.fits.retain(|k, _| !(k.contains(&r) || k.contains(&u)));
            traded.push([r, u]);
        }
        traded
    }

    /// Busy: a robot of an executing pair (Alg. 3 lines 5–8). A placed
    /// parent may be in several at once, docked to at different sides.
    pub(super) fn refresh_busy(&mut self, pairs: &[GoalPair]) {
        self.busy.fill(false);
        for (k, p) in pairs.iter().enumerate() {
            if self.phase[k] == PairPhase::Executing {
                for r in p.robots {
                    self.busy[r] = true;
                }
            }
        }
    }

    /// Goal pair `k`'s approaches and its window of relative poses start
    /// afresh (its robots or its orientation changed).
    pub(super) fn restart_pair(&mut self, k: usize) {
        self.approach[k] = Approach::new(self.approach[k].end);
        self.pre_approach[k] = Approach::new(self.pre_approach[k].end);
        self.windows[k].clear();
    }

    /// A pair not yet connected whose child is in place and whose parent
    /// is not (its child took a slot early, `reassign_early_latches`, or
    /// joined the structure through another pair) turns round
    /// (`GoalPair::flipped`): the parent docks to it, as to any robot in
    /// place, instead of placing itself beside it; its approaches start
    /// again.
    pub(super) fn orient_towards_placed(&mut self, pairs: &mut [GoalPair]) {
        for (k, p) in pairs.iter_mut().enumerate() {
            let [parent, child] = p.robots;
            if self.phase[k] != PairPhase::Connected && self.placed[child] && !self.placed[parent] {
                *p = p.flipped();
                self.restart_pair(k);
            }
        }
    }

    pub(super) fn spread_placement(&mut self, comp: &[usize]) {
        let n = comp.len();
        let mut comp_placed = vec![false; n];
        for r in 0..n {
            if self.placed[r] {
                comp_placed[comp[r]] = true;
            }
        }
        for r in 0..n {
            if comp_placed[comp[r]] {
                self.placed[r] = true;
            }
        }
    }
}
