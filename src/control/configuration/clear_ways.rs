//! The filters after the approaches: idle robots make way
//! (`control::make_way`), lone movers give way (`control::give_way`),
//! unplanned couplings are pulled apart (`control::release`). Robots near
//! each other slow in the QP (`control::barrier`).

use super::*;
use crate::control::align::ApproachPhase;

impl ConfigurationController {
    /// Step 4a (`control::make_way`): every idle lone non-pilot (or child
    /// standing by for its parent) that stands in the corridor of an
    /// executing pair's mover drives straight out of it, not into a
    /// structure it touches (`make_way::choose_way`); that mover, standing
    /// on the way out and not yet inserting, waits braked meanwhile.
    #[allow(clippy::too_many_arguments)]
    pub(super) fn make_way(
        &mut self,
        pairs: &[GoalPair],
        poses: &[Pose],
        comp_size: &[usize],
        comp: &[usize],
        roles: &mut [Role],
        target: &mut [[f64; 2]],
        destination: &mut [Option<Destination>],
    ) {
        let prm = self.params;
        let side = self.plan.body.side;
        // Idle lone non-pilots, and children standing by until their parent
        // is placed; most ticks there are none, and then no corridor is
        // built.
        let idle: Vec<usize> = (0..poses.len())
            .filter(|&r| {
                matches!(roles[r], Role::Idle | Role::StandingBy { .. })
                    && comp_size[comp[r]] == 1
                    && self.robots[r].kind == RobotKind::NonPilot
            })
            .collect();
        if idle.is_empty() {
            self.make_way_dir.fill(None);
            return;
        }
        let executing: Vec<usize> = (0..pairs.len())
            .filter(|&k| self.phase[k] == PairPhase::Executing)
            .collect();
        let corridors: Vec<Corridor> = executing
            .iter()
            .map(|&k| {
                let (_, a) = self.mover(k, &pairs[k]);
                let target = self.mover_target(k, &pairs[k], poses);
                Corridor::new(&target, a.end, a.predock_distance(&prm))
            })
            .collect();
        if corridors.is_empty() {
            self.make_way_dir.fill(None);
            return;
        }
        let mut kept = vec![None; poses.len()];
        for r in idle {
            let Some(exits) = ways_out(side, &poses[r], &corridors, prm.make_way.make_way_margin)
            else {
                continue;
            };
            let speed = 1.2 * self.min_speed(r);
            // the structures (assemblies) it touches, which do not give
            // when pushed; lone robots are left out: turned round from the
            // braked lone root, a robot on its tail backed down the whole
            // corridor into the robot docking there, where pushing on
            // it, it slid off sideways
            let touching: Vec<Pose> = (0..poses.len())
                .filter(|&j| {
                    comp_size[comp[j]] > 1 && separation(side, &poses[r], &poses[j]) < TOUCH
                })
                .map(|j| poses[j])
                .collect();
            // and the robot it just pulled out of a coupling with: driving
            // back into it latches the two again
            let let_go: Vec<Pose> = self.let_go[r].iter().map(|&j| poses[j]).collect();
            let pushing = |way: Way| {
                let closing = |obstacles: &[Pose], within: f64| {
                    closing_on(
                        side,
                        &[poses[r]],
                        poses[r].theta,
                        way.sign() * speed,
                        obstacles,
                        within,
                    )
                };
                closing(&touching, TOUCH) || closing(&let_go, side)
            };
            let Some((way, d, keep)) = choose_way(exits, self.make_way_dir[r], pushing) else {
                continue;
            };
            if keep {
                kept[r] = Some(way);
            }
            target[r] = [way.sign() * speed, 0.0];
            roles[r] = Role::MakingWay;
            // The robot docking along a corridor it leaves, standing on its
            // way out, waits until it is out (unless already inserting).
            for (c, &k) in corridors.iter().zip(&executing) {
                if !c.blocked_by(side, &poses[r], prm.make_way.make_way_margin) {
                    continue;
                }
                let (mover, a) = self.mover(k, &pairs[k]);
                let e = poses[r].relative(&poses[mover]);
                let on_the_way = e.y.abs() < side && (0.0..d + side).contains(&(way.sign() * e.x));
                if on_the_way && a.phase != ApproachPhase::Insert && roles[mover] != Role::MakingWay
                {
                    target[mover] = [0.0, 0.0];
                }
            }
            let exit = poses[r].compose(&Pose::new(way.sign() * d, 0.0, 0.0));
            destination[r] = Some(Destination {
                pose: exit,
                aim: exit.position(),
                far: false,
            });
        }
        self.make_way_dir = kept;
    }

    /// Step 4b (`control::release`): finds unplanned couplings that have
    /// lasted `release_after`, starts a release for the leader of one
    /// driven side (the other side holds still while it lasts), and
    /// replaces the target of every releasing leader by its straight
    /// pull-out; a finished release restarts the leader's docking
    /// approaches. Returns the releases started.
    #[allow(clippy::too_many_arguments)]
    pub(super) fn release_unplanned(
        &mut self,
        now: f64,
        pairs: &[GoalPair],
        poses: &[Pose],
        comp: &[usize],
        leader: &[usize],
        roles: &mut [Role],
        target: &mut [[f64; 2]],
        destination: &mut [Option<Destination>],
    ) -> Vec<[usize; 2]> {
        let prm = self.params;
        let n = poses.len();
        let body = self.plan.body;
        let slot = |r: usize| &self.plan.slot_poses[self.plan.robot_slot[r]];
        for r in 0..n {
            if let Some(j) = self.let_go[r] {
                if separation(body.side, &poses[r], &poses[j]) > body.side {
                    self.let_go[r] = None;
                }
            }
        }
        // A coupling as in the goal is accepted once one of its robots is in
        // place (it latched early, into its slot); between two robots not
        // in place it is premature: coupled, they can only translate, and
        // cannot steer into their slots.
        let premature = |a: usize, b: usize| !self.placed[a] && !self.placed[b];
        // An executing pair's own two robots, flush and within a quarter
        // body of the goal's offset (a near miss, not knobs latched a half
        // body off), are left to its insert, which backs out and comes in
        // again with less side clearance (`Approach`): released instead, a
        // robot that stood 5 mm off its slot, unlatched, came back the
        // same way 27 times.
        let near_miss: std::collections::BTreeSet<[usize; 2]> = pairs
            .iter()
            .enumerate()
            .filter(|&(k, p)| {
                let [parent, child] = p.robots;
                let goal = poses[parent].compose(&p.relative);
                self.phase[k] == PairPhase::Executing
                    && self.placed[parent]
                    && goal.distance(&poses[child]) < 0.25 * body.side
            })
            .map(|(_, p)| pair_key(p.robots[0], p.robots[1]))
            .collect();
        // Unplanned touches, and how long each has lasted.
        let mut touching = std::collections::BTreeMap::new();
        for a in 0..n {
            for b in a + 1..n {
                if comp[a] == comp[b]
                    || near_miss.contains(&[a, b])
                    || engaged(&body, &poses[a], &poses[b], prm.release.release_distance).is_none()
                    || (as_in_goal(&poses[a], &poses[b], slot(a), slot(b)) && !premature(a, b))
                {
                    continue;
                }
                let since = self.touching.get(&[a, b]).copied().unwrap_or(now);
                touching.insert([a, b], since);
            }
        }
        self.touching = touching;
        let mut started = Vec::new();
        let releasing = |release: &[Option<Release>], c: usize| {
            (0..n).any(|l| comp[l] == c && release[l].is_some())
        };
        // Who drives an assembly's release: its leader, or a lone robot
        // without one (making or giving way) itself; left out, an
        // idle robot latched to an assembly half a body off was never
        // pulled out, and making way it dragged the assembly for good.
        let members = assembly_sizes(comp);
        let driver = |r: usize| match leader[comp[r]] {
            usize::MAX if members[comp[r]] == 1 => r,
            l => l,
        };
        for (&[a, b], &since) in &self.touching {
            if now - since < prm.release.release_after {
                continue;
            }
            // One side pulls out, the other holds still: two driven sides
            // that both pulled out moved their coupled pair as one and never
            // came apart (and drove off the arena that way).
            if releasing(&self.release, comp[a]) || releasing(&self.release, comp[b]) {
                continue;
            }
            // Each release that did not separate the pair is followed by a
            // harder, longer one; from the third on, the two sides take
            // turns pulling.
            let effort = self.release_tries.get(&[a, b]).copied().unwrap_or(0);
            let sides = if effort >= 2 && effort % 2 == 1 {
                [(b, a), (a, b)]
            } else {
                [(a, b), (b, a)]
            };
            for (me, other) in sides {
                let l = driver(me);
                if l == usize::MAX || target[l] == [0.0, 0.0] {
                    continue;
                }
                self.release[l] = Some(
                    Release::new(
                        &poses[l],
                        me,
                        &poses[me],
                        other,
                        &poses[other],
                        target[l][0],
                        now,
                    )
                    .escalated(effort),
                );
                self.releases += 1;
                started.push([me, other]);
                break;
            }
        }
        for l in 0..n {
            let Some(r) = self.release[l] else { continue };
            let clear = 2.0 * prm.release.release_distance;
            if driver(l) != l || r.finished(&body, poses, clear, now) {
                let key = pair_key(r.member, r.other);
                if r.separated(&body, poses, clear) {
                    self.release_tries.remove(&key);
                    self.let_go[l] = Some(r.other);
                    self.let_go[r.other] = Some(r.member);
                } else {
                    *self.release_tries.entry(key).or_insert(0) += 1;
                }
                self.release[l] = None;
                self.restart_approaches(pairs, l);
                continue;
            }
            let speed = r.speed(
                prm.release.release_speed,
                1.2 * self.min_speed(l),
                self.top_speed(l),
            );
            target[l] = r.command(speed);
            destination[l] = None;
            roles[l] = Role::Releasing { from: r.other };
            // The other side holds still (braked) while this one pulls out.
            let held = match leader[comp[r.other]] {
                usize::MAX => r.other, // idle, perhaps making way
                h => h,
            };
            if self.release[held].is_none() {
                target[held] = [0.0, 0.0];
                destination[held] = None;
                roles[held] = Role::Held { by: l };
            }
        }
        started
    }

    /// Step 4c (`control::give_way`): of two lone robots whose paths would
    /// meet, the one further from its target stands still this tick.
    pub(super) fn give_way(
        &self,
        roles: &mut [Role],
        target: &mut [[f64; 2]],
        destination: &[Option<Destination>],
        comp_size: &[usize],
        comp: &[usize],
        poses: &[Pose],
    ) {
        let (robots, movers): (Vec<usize>, Vec<Mover>) = (0..poses.len())
            .filter_map(|r| {
                let h = destination[r]?;
                let moving = comp_size[comp[r]] == 1 && target[r] != [0.0, 0.0];
                moving.then(|| {
                    let m = Mover {
                        pose: poses[r],
                        twist: target[r],
                        to_go: poses[r].distance(&h.pose),
                    };
                    (r, m)
                })
            })
            .unzip();
        let settings = GiveWaySettings {
            side: self.plan.body.side,
            horizon: self.params.give_way.give_way_horizon,
            margin: self.params.give_way.give_way_margin,
        };
        for m in who_waits(&movers, &settings) {
            target[robots[m]] = [0.0, 0.0];
            roles[robots[m]] = Role::GivingWay;
        }
    }
}
