//! The per-tick steps of Alg. 3 (`tick`, `maintain`) and the bookkeeping
//! before and after them (`begin`: pose checks, pair windows, pop-outs;
//! `finish`: the maintenance QP, Eq. 5–8, and the report).

use super::*;

impl ConfigurationController {
    /// One control tick at time `now_s` (s, any epoch) with one pose per robot.
    pub fn tick(&mut self, now_s: f64, poses: &[Pose]) -> Result<TickOutput, ControlError> {
        let (dt, mut pairs, broken) = self.begin(now_s, poses)?;
        let n = self.robots.len();
        let prm = self.params;

        // Assemblies under the connected pairs; placement spreads through them.
        let mut comp = assemblies(n, &pairs, &self.phase);
        self.placed[self.plan.root] = true;
        self.spread_placement(&comp);
        let reassigned = self.reassign_early_latches(now_s, &mut pairs, poses, &comp);
        self.orient_towards_placed(&mut pairs);

        // Alg. 3 lines 3–4 for every goal pair: a pending pair whose robots
        // sit flush as in the goal, one of them in place, latched early and
        // is connected whatever its turn (releasing it would only undo a
        // coupling the goal wants).
        let mut completed = Vec::new();
        for k in 0..pairs.len() {
            let [a, b] = pairs[k].robots;
            if self.phase[k] == PairPhase::Pending
                && (self.placed[a] || self.placed[b])
                && self.pair_coupled(k, &pairs[k])
            {
                self.phase[k] = PairPhase::Connected;
                completed.push(k);
            }
        }
        if !completed.is_empty() {
            comp = assemblies(n, &pairs, &self.phase);
            self.spread_placement(&comp);
        }

        // 2. Completions (and pre-positioned parents reaching their pose).
        let mut stopped = vec![false; n];
        let members = assembly_sizes(&comp);
        for k in 0..pairs.len() {
            if self.phase[k] != PairPhase::Executing {
                continue;
            }
            let [parent, child] = pairs[k].robots;
            let placed_by_itself = self.placed[parent]
                && members[comp[parent]] == 1
                && self.side_on_partner(&pairs, parent).is_some();
            if placed_by_itself || !self.placed[parent] {
                // Lateral and heading errors stay with the column for good.
                // A staged column takes up an error along its axis when it
                // drives in; a head placed at its slot never does, and 2.3
                // mm short of a staggered partner it touched less than half
                // a face, so its knobs never engaged while the controller
                // counted the pair.
                // The tilt is only the way in: a head whose knobs latched on
                // the way, turning it straight, is placed as well.
                let axial = 2.0 * prm.placing.place_distance;
                let placed_within = |target: Pose, f: f64| {
                    let e = target.relative(&poses[parent]);
                    e.y.abs() < f * prm.placing.place_distance
                        && e.x.abs() < f * axial
                        && wrap_angle(e.theta).abs() < f * prm.placing.place_heading
                };
                let tilted = self.staged_target(parent, poses, self.pre_approach[k].end);
                let straight = self.staged_target_tilted(parent, poses, 0.0);
                if placed_by_itself
                    && !placed_within(tilted, DISPLACED)
                    && !placed_within(straight, DISPLACED)
                {
                    // A head not latched to anything is as light as the
                    // robot docking to it, which pushed it off its place
                    // by centimetres, and the column it then headed could
                    // not join; it places itself again, and its child
                    // waits.
                    self.placed[parent] = false;
                    self.pre_approach[k] = Approach::new(self.pre_approach[k].end);
                }
                if !self.placed[parent]
                    && (placed_within(tilted, 1.0) || placed_within(straight, 1.0))
                {
                    self.placed[parent] = true;
                    stopped[parent] = true;
                }
            }
            if self.placed[parent] && self.pair_coupled(k, &pairs[k]) {
                self.phase[k] = PairPhase::Connected;
                stopped[parent] = true;
                stopped[child] = true;
                completed.push(k);
            }
        }
        if !completed.is_empty() {
            comp = assemblies(n, &pairs, &self.phase);
            self.spread_placement(&comp);
        }

        // 3. Start pending pairs (convex first, one target per assembly).
        self.refresh_busy(&pairs);
        let mut started = Vec::new();
        let mut comp_busy = vec![false; n];
        for r in 0..n {
            if self.busy[r] {
                comp_busy[comp[r]] = true;
            }
        }
        // An assembly that only stands as the parent of executing pairs
        // (placed, none of its robots moving in) can take another docking.
        let mut comp_moves = vec![false; n];
        for (k, p) in pairs.iter().enumerate() {
            if self.phase[k] == PairPhase::Executing {
                mark_moving(&mut comp_moves, &comp, &self.placed, p.robots);
            }
        }
        for k in 0..pairs.len() {
            if self.phase[k] != PairPhase::Pending {
                continue;
            }
            if !pairs[k]
                .depends_on
                .iter()
                .all(|&q| self.phase[q] == PairPhase::Connected)
            {
                continue;
            }
            let [parent, child] = pairs[k].robots;
            let parent_free =
                !comp_busy[comp[parent]] || (self.placed[parent] && !comp_moves[comp[parent]]);
            if !parent_free || comp_busy[comp[child]] {
                continue;
            }
            if !self.placed[parent] {
                match self.side_on_partner(&pairs, parent) {
                    // Pre-positioned on its slot, a parent that later joins
                    // nose to tail would close the way into the slots
                    // between it and the structure: it waits to be docked
                    // itself.
                    None => continue,
                    // A column head places itself only beside a partner in
                    // place: placed before it, its knobs find nothing to
                    // latch to, and once its column has grown behind it the
                    // column cannot steer in sideways.
                    Some(partner) if !self.placed[partner] => continue,
                    Some(_) => {}
                }
            }
            self.phase[k] = PairPhase::Executing;
            // Come in from the side of the target away from the parent
            // unless the other side's corridor is clearer.
            let parent_seen_from_target = pairs[k].relative.inverse();
            let goal = poses[parent].compose(&pairs[k].relative);
            let default = End::of(-parent_seen_from_target.x.signum());
            let end = self.approach_end(&goal, child, Some(parent), poses, default, [0, 0]);
            self.approach[k] = Approach::new(end);
            self.pilot_moves[k] = PilotMove::START;
            let staged = self.staged_target_tilted(parent, poses, 0.0);
            let end = self.approach_end(&staged, parent, None, poses, End::Behind, [0, 0]);
            self.pre_approach[k] = Approach::new(end);
            self.busy[parent] = true;
            self.busy[child] = true;
            comp_busy[comp[parent]] = true;
            comp_busy[comp[child]] = true;
            mark_moving(&mut comp_moves, &comp, &self.placed, pairs[k].robots);
            started.push(k);
        }

        // 4. One role per robot, then each role's target input û.
        let comp_size = assembly_sizes(&comp);
        let (mut roles, leader) = self.decide_roles(&pairs, &comp, &comp_size);
        let mut target = vec![[0.0f64; 2]; n];
        let mut destination: Vec<Option<Destination>> = vec![None; n];
        let mut driven_pilots = Vec::new();
        for r in 0..n {
            match roles[r] {
                Role::PilotDocking { pair: k } => {
                    // A lone pilot drives to its slot by itself (`pilots`);
                    // the filters below leave it alone (no `destination`).
                    let p = &pairs[k];
                    let goal = poses[p.robots[0]].compose(&p.relative);
                    target[r] = self.pilot_dock(now_s, k, p, &goal, &comp, poses);
                    driven_pilots.push(r);
                }
                Role::Docking { pair: k } => {
                    let (u, to) = self.docking_target(k, &pairs[k], &comp, &comp_size, poses);
                    target[r] = u;
                    destination[r] = Some(to);
                }
                Role::Placing { pair: k } => {
                    let (u, to) = self.placing_target(k, r, &comp, poses);
                    target[r] = u;
                    destination[r] = Some(to);
                }
                Role::PilotWaiting { pair: k } => {
                    // Out of the way until its turn; `None` once it stands.
                    if let Some(u) = self.pilot_wait(now_s, k, &pairs[k], poses) {
                        target[r] = u;
                        driven_pilots.push(r);
                    }
                }
                _ => {}
            }
        }
        // Steering commands keep their path but slow to what the region allows.
        for r in 0..n {
            if self.busy[r] {
                let region = &self.robots[r].region;
                target[r] = region.fit_curvature(target[r], region.v_max);
            }
        }
        self.detour_far_field(
            now_s,
            &mut target,
            &mut destination,
            &comp_size,
            &comp,
            poses,
        );
        if prm.make_way.enabled {
            self.make_way(
                &pairs,
                poses,
                &comp_size,
                &comp,
                &mut roles,
                &mut target,
                &mut destination,
            );
        }
        let released = if prm.release.enabled {
            self.release_unplanned(
                now_s,
                &pairs,
                poses,
                &comp,
                &leader,
                &mut roles,
                &mut target,
                &mut destination,
            )
        } else {
            Vec::new()
        };
        if prm.give_way.enabled {
            self.give_way(
                &mut roles,
                &mut target,
                &destination,
                &comp_size,
                &comp,
                poses,
            );
        }
        // Alg. 3 line 10, as one twist: every member of an assembly moves
        // with its leader's (v, ω) read as the assembly's rigid motion,
        // raised to what its slowest member drives (`control::assembly`).
        for l in 0..n {
            if leader[comp[l]] != l || comp_size[comp[l]] < 2 {
                continue;
            }
            let members: Vec<usize> = (0..n).filter(|&m| comp[m] == comp[l]).collect();
            let spec: Vec<Member> = members
                .iter()
                .map(|&m| Member {
                    pose: poses[m],
                    min_speed: self.min_speed(m),
                    max_speed: self.top_speed(m),
                })
                .collect();
            let cmds = member_commands(&poses[l], target[l], &spec);
            for (&m, c) in members.iter().zip(cmds) {
                target[m] = c;
            }
        }
        let steps = Steps {
            completed,
            started,
            broken,
            released,
            reassigned,
            bias_added: false,
            driven_pilots,
            roles,
        };
        Ok(self.finish(dt, pairs, poses, target, stopped, steps))
    }

    /// Missions (`drive`, `hold`): keeps every connected pair together (Alg. 3
    /// steps 1 and 5, the connection bias of line 11 and the pilot rule)
    /// while each robot follows `targets` (v, ω); pending pairs stay pending
    /// and pairs that break are reported, not executed again (pending pairs
    /// whose robots are coupled again count as connected). The bias is
    /// added to the targets rather than blended with them, so that the
    /// assembly keeps the commanded speed.
    pub fn maintain(
        &mut self,
        now_s: f64,
        poses: &[Pose],
        targets: &[[f64; 2]],
    ) -> Result<TickOutput, ControlError> {
        let (dt, pairs, broken) = self.begin(now_s, poses)?;
        let n = self.robots.len();
        if targets.len() != n {
            self.plan.pairs = pairs;
            return Err(ControlError::WrongPoseCount {
                expected: n,
                got: targets.len(),
            });
        }
        // A pair that came apart in the poses but is together again (a
        // glitch in the poses) is maintained again.
        let mut completed = Vec::new();
        for k in 0..pairs.len() {
            if self.phase[k] == PairPhase::Pending && self.pair_coupled(k, &pairs[k]) {
                self.phase[k] = PairPhase::Connected;
                completed.push(k);
            }
        }
        let steps = Steps {
            broken,
            completed,
            bias_added: true,
            ..Steps::default()
        };
        Ok(self.finish(dt, pairs, poses, targets.to_vec(), vec![false; n], steps))
    }

    /// Δt of this tick, the goal pairs borrowed out of the plan (`finish`
    /// puts them back) and step 1: connected pairs re-identified, those that
    /// came apart dropped to pending.
    pub(super) fn begin(
        &mut self,
        now_s: f64,
        poses: &[Pose],
    ) -> Result<(f64, Vec<GoalPair>, Vec<usize>), ControlError> {
        self.check_poses(poses)?;
        let prm = self.params;
        let dt = match self.last_now {
            Some(t) if (now_s - t).is_finite() && now_s > t => {
                (now_s - t).clamp(prm.qp.dt_min, prm.qp.dt_max)
            }
            _ => prm.qp.nominal_dt,
        };
        self.last_now = Some(now_s);
        let pairs = std::mem::take(&mut self.plan.pairs);
        for (w, p) in self.windows.iter_mut().zip(&pairs) {
            let [a, b] = p.robots;
            w.push(
                now_s,
                poses[a].relative(&poses[b]),
                prm.coupling.connect_window,
            );
        }
        let mut broken = Vec::new();
        for k in 0..pairs.len() {
            if self.phase[k] == PairPhase::Connected {
                let (d, h) = self
                    .mean_errors(k, &pairs[k])
                    .unwrap_or_else(|| Self::pair_errors(&pairs[k], poses));
                if d > prm.coupling.break_distance || h.abs() > 4.0 * prm.coupling.connect_heading {
                    self.phase[k] = PairPhase::Pending;
                    broken.push(k);
                    self.pop_outs += 1;
                }
            }
        }
        Ok((dt, pairs, broken))
    }

    /// Alg. 3 lines 11–12 on the target inputs: connection bias, the pilot
    /// rule, robots in `stopped` held still, the maintenance QP; then the
    /// report. Puts `pairs` back into the plan.
    pub(super) fn finish(
        &mut self,
        dt: f64,
        pairs: Vec<GoalPair>,
        poses: &[Pose],
        mut target: Vec<[f64; 2]>,
        stopped: Vec<bool>,
        steps: Steps,
    ) -> TickOutput {
        let n = self.robots.len();
        let prm = self.params;
        let comp = assemblies(n, &pairs, &self.phase);
        // Alg. 3 line 11: connection bias on robots with connected pairs.
        let mut bias = vec![[0.0f64; 2]; n];
        let mut has_bias = vec![false; n];
        for (k, p) in pairs.iter().enumerate() {
            if self.phase[k] != PairPhase::Connected {
                continue;
            }
            let [a, b] = p.robots;
            let want_b = poses[a].compose(&p.relative);
            let want_a = poses[b].compose(&p.relative.inverse());
            for (r, want) in [(a, want_a), (b, want_b)] {
                let d = [
                    want.x - poses[r].x,
                    want.y - poses[r].y,
                    wrap_angle(want.theta - poses[r].theta),
                ];
                let u = jacobian_pinv(poses[r].theta, d);
                bias[r][0] += u[0];
                bias[r][1] += u[1];
                has_bias[r] = true;
            }
        }
        let keep = if steps.bias_added {
            1.0
        } else {
            1.0 - prm.align.k_bias
        };
        for r in 0..n {
            if has_bias[r] {
                for c in 0..2 {
                    target[r][c] = keep * target[r][c] + prm.align.k_bias * bias[r][c];
                }
            }
        }
        // The pilot rule: a pilot not coupled with a non-pilot gets no velocity.
        let mut comp_has_nonpilot = vec![false; n];
        for r in 0..n {
            if self.robots[r].kind == RobotKind::NonPilot {
                comp_has_nonpilot[comp[r]] = true;
            }
        }
        let mut locked = stopped;
        for r in 0..n {
            if self.robots[r].kind == RobotKind::Pilot
                && !comp_has_nonpilot[comp[r]]
                && !steps.driven_pilots.contains(&r)
            {
                locked[r] = true;
            }
            if locked[r] {
                target[r] = [0.0, 0.0];
            }
            // The root outside any assembly, asked to hold still, is
            // braked: a barrier row never moves it to make room (every
            // target is relative to it).
            if r == self.plan.root && !has_bias[r] && target[r] == [0.0, 0.0] {
                locked[r] = true;
            }
        }

        // 5. The maintenance QP.
        let maintained: Vec<MaintainedPair> = (0..pairs.len())
            .filter(|&k| self.phase[k] == PairPhase::Connected)
            .flat_map(|k| self.maintained_points(&pairs[k], poses))
            .collect();
        let qp_robots: Vec<QpRobot> = (0..n)
            .map(|r| QpRobot {
                pose: poses[r],
                region: self.robots[r].region,
                target: target[r],
                locked: locked[r],
            })
            .collect();
        let settings = QpSettings {
            epsilon: prm.qp.epsilon,
            weight_v: prm.qp.weight_v,
            weight_omega: prm.qp.weight_omega,
            slack_quadratic: prm.qp.slack_quadratic,
            slack_linear: prm.qp.slack_linear,
            max_iter: prm.qp.qp_max_iter,
        };
        let barriers = if prm.barrier.enabled {
            let regions: Vec<_> = self.robots.iter().map(|r| r.region).collect();
            let start_speed: Vec<f64> = (0..n).map(|r| self.min_speed(r)).collect();
            let scene = BarrierScene {
                side: self.plan.body.side,
                poses,
                regions: &regions,
                start_speed: &start_speed,
                group: &comp,
                still: &locked,
            };
            barrier_rows(&scene, &prm.barrier)
        } else {
            Vec::new()
        };
        let out: QpOutcome =
            self.qp
                .solve_with_barriers(&qp_robots, &maintained, &barriers, dt, &settings);
        if out.fallback {
            self.fallbacks += 1;
        }
        let mut commands = out.u.clone();
        for r in 0..n {
            if locked[r] {
                commands[r] = [0.0, 0.0];
            }
        }

        let reports = (0..pairs.len())
            .map(|k| {
                let (d, h) = Self::pair_errors(&pairs[k], poses);
                let (_, a) = self.mover(k, &pairs[k]);
                let executing = self.phase[k] == PairPhase::Executing;
                let target = executing.then(|| self.mover_target(k, &pairs[k], poses));
                PairReport {
                    robots: pairs[k].robots,
                    phase: self.phase[k],
                    contact_error: d,
                    heading_error: h,
                    approach: executing.then_some(a.phase),
                    retries: a.retries,
                    pilot: (self.phase[k] != PairPhase::Connected
                        && (steps.driven_pilots.contains(&pairs[k].robots[1])
                            || self.pilot_moves[k] == PilotMove::Waiting))
                        .then(|| self.pilot_moves[k].stage()),
                    target,
                }
            })
            .collect();
        self.plan.pairs = pairs;
        TickOutput {
            commands,
            report: TickReport {
                dt,
                pairs: reports,
                busy: self.busy.clone(),
                completed: steps.completed,
                started: steps.started,
                broken: steps.broken,
                released: steps.released,
                reassigned: steps.reassigned,
                qp_status: out.status,
                qp_fallback: out.fallback,
                qp_iterations: out.iterations,
                qp_solve_time_s: out.solve_time_s,
                maintained: maintained.len(),
                maintained_violations: out.pair_satisfied.iter().filter(|s| !**s).count(),
                formed: self.formed(),
                roles: steps.roles,
            },
        }
    }
}

/// Marks the assemblies executing pair `[parent, child]` moves: the child's,
/// and the parent's while the parent is not in place (it places itself).
fn mark_moving(moves: &mut [bool], comp: &[usize], placed: &[bool], [parent, child]: [usize; 2]) {
    moves[comp[child]] = true;
    if !placed[parent] {
        moves[comp[parent]] = true;
    }
}
