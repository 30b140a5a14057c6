//! Planning, once per stage: goal shapes, Alg. 1 (spanning-tree connection
//! pairs) and Alg. 2 (centre alignment and assignment of robots to slots).
//!
//! [`make_plan`] turns a goal and the robots' current poses into a [`Plan`]:
//! which robot takes which slot, and the goal connection pairs in execution
//! order, each oriented from the robot that waits (parent) to the robot that
//! moves in to couple (child).

pub mod assign;
pub mod goal;
pub mod heads;
pub mod leaves;
pub mod pairs;

pub use goal::{Goal, GoalSlot, PilotPins};

use crate::geometry::{side_on, sides_on, Pose, RobotBody, Vec2};
use crate::robot::RobotKind;
use serde::{Deserialize, Serialize};
use thiserror::Error;

/// Errors of the planning layer.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum PlanError {
    /// The goal text or file could not be understood.
    #[error("bad goal: {0}")]
    BadGoalSpec(String),
    /// Some goal robots would not be coupled (paper Sec. II) or would overlap.
    #[error("goal is not a coupled configuration: {0}")]
    NotCoupled(String),
    /// The goal's kind pins cannot be met by the roster.
    #[error("goal pins cannot be satisfied: {0}")]
    UnsatisfiablePins(String),
    /// Goal and roster sizes differ.
    #[error("the goal has {slots} slot(s) but there are {robots} robot(s)")]
    SizeMismatch {
        /// Slots in the goal.
        slots: usize,
        /// Robots given.
        robots: usize,
    },
    /// A robot pose is unusable.
    #[error("bad robot poses: {0}")]
    BadPoses(String),
    /// The assignment solver failed.
    #[error("assignment failed: {0}")]
    Assignment(String),
}

/// How the goal frame is turned before centre alignment (Eq. 9 itself only
/// translates). Serialised as a number (rad) or the string `"auto"`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum GoalHeading {
    /// The goal's +x (its front) points along this world heading, rad.
    Fixed(f64),
    /// The goal's +x points along the circular mean of the robots' headings,
    /// which makes the plan equivariant under any rigid motion of the robots.
    Auto(AutoHeading),
}

/// The literal `"auto"`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum AutoHeading {
    /// See [`GoalHeading::Auto`].
    Auto,
}

impl Default for GoalHeading {
    fn default() -> Self {
        GoalHeading::Fixed(0.0)
    }
}

impl std::str::FromStr for GoalHeading {
    type Err = PlanError;
    fn from_str(s: &str) -> Result<Self, PlanError> {
        if s == "auto" {
            return Ok(GoalHeading::Auto(AutoHeading::Auto));
        }
        s.parse::<f64>()
            .ok()
            .filter(|h| h.is_finite())
            .map(GoalHeading::Fixed)
            .ok_or_else(|| {
                PlanError::BadGoalSpec(format!(
                    "heading `{s}` is neither a number (rad) nor `auto`"
                ))
            })
    }
}

/// One goal connection pair, oriented for execution.
#[derive(Debug, Clone, PartialEq)]
pub struct GoalPair {
    /// `[parent, child]` robot indices: the parent is nearer the plan's root
    /// along the goal tree and waits; the child (and its assembly) moves in.
    pub robots: [usize; 2],
    /// The slots the two robots take.
    pub slots: [usize; 2],
    /// Connection point index on each robot (Alg. 1 line 5).
    pub points: [usize; 2],
    /// Connection point positions in each robot's own frame, m.
    pub point_offsets: [Vec2; 2],
    /// Distance between the two slot centres in the goal, m (the sort key).
    pub goal_distance: f64,
    /// Goal pose of the child in the parent's frame.
    pub relative: Pose,
    /// Indices (into [`Plan::pairs`]) of the pairs that must be connected
    /// first: the shorter ones ("convex first", paper Sec. III-C) and those
    /// that dock the inner-column slots between two columns that its
    /// child's slot stands beside (`inner_columns_first`).
    pub depends_on: Vec<usize>,
}

/// The result of Alg. 2 for one goal and one set of robot poses.
#[derive(Debug, Clone, PartialEq)]
pub struct Plan {
    /// Body geometry used throughout.
    pub body: RobotBody,
    /// Pose of the goal frame in the world after Eq. 9.
    pub goal_frame: Pose,
    /// Slot poses in the goal frame.
    pub slot_poses: Vec<Pose>,
    /// Centre-aligned slot poses p'_g in the world (Eq. 9).
    pub aligned: Vec<Pose>,
    /// `robot_slot[robot] = slot`.
    pub robot_slot: Vec<usize>,
    /// `slot_robot[slot] = robot`.
    pub slot_robot: Vec<usize>,
    /// Goal pairs in execution order (sorted by goal distance).
    pub pairs: Vec<GoalPair>,
    /// The robot the formation grows from: it never moves during formation.
    pub root: usize,
    /// Per robot: how many non-shortest ("cross") pairs lie between it and
    /// the root along the goal tree. A robot is pre-positioned that many
    /// staging distances behind its slot so that its assembly can join by
    /// driving straight ahead (assemblies cannot turn).
    pub stage_depth: Vec<usize>,
    /// Per robot: the robot at the head of its staged column (the child of
    /// the mesh pair through which the column joins), itself for the root's
    /// assembly.
    pub stage_anchor: Vec<usize>,
    /// Per robot: on which side (+1 left, −1 right, in its own frame) the
    /// column it joins lies; 0 for the root's assembly.
    pub stage_side: Vec<f64>,
}

impl GoalPair {
    /// The same pair oriented the other way: the child waits and the parent
    /// moves in (for a pair whose child is already in place).
    pub fn flipped(&self) -> GoalPair {
        let mut p = self.clone();
        p.robots.reverse();
        p.slots.reverse();
        p.points.reverse();
        p.point_offsets.reverse();
        p.relative = self.relative.inverse();
        p
    }
}

impl Plan {
    /// Robots `a` and `b` trade slots (Alg. 2's assignment changed after
    /// the fact, when `a` latched into `b`'s slot): the slot tree, the pair
    /// order and every slot's staging stay as they are; only which robot
    /// stands where changes. Neither may be the root, whose slot anchors
    /// the goal; returns false (and changes nothing) if one is.
    pub fn swap_robots(&mut self, a: usize, b: usize) -> bool {
        let n = self.robot_slot.len();
        if a == b || a >= n || b >= n || a == self.root || b == self.root {
            return false;
        }
        let (sa, sb) = (self.robot_slot[a], self.robot_slot[b]);
        self.robot_slot.swap(a, b);
        self.slot_robot[sa] = b;
        self.slot_robot[sb] = a;
        let other = |r: usize| match r {
            r if r == a => b,
            r if r == b => a,
            r => r,
        };
        for p in &mut self.pairs {
            p.robots = p.robots.map(other);
        }
        self.stage_depth.swap(a, b);
        self.stage_side.swap(a, b);
        self.stage_anchor.swap(a, b);
        for anchor in &mut self.stage_anchor {
            *anchor = other(*anchor);
        }
        true
    }
}

/// Builds the plan: validates the goal, aligns it (Eq. 9), finds its
/// connection pairs (Alg. 1), assigns robots to slots (Alg. 2), sorts the
/// pairs and orients them away from the root.
///
/// The root is a pilot when there is one (pinned slots first, front before
/// back), because a pilot may not move before it is coupled (paper Sec. V-B);
/// otherwise the robot in the slot nearest the goal's centre.
pub fn make_plan(
    goal: &Goal,
    kinds: &[RobotKind],
    poses: &[Pose],
    body: &RobotBody,
    heading: GoalHeading,
) -> Result<Plan, PlanError> {
    if goal.len() != poses.len() || kinds.len() != poses.len() {
        return Err(PlanError::SizeMismatch {
            slots: goal.len(),
            robots: poses.len(),
        });
    }
    goal.validate(body)?;
    if let Some(k) = poses
        .iter()
        .position(|p| !(p.x.is_finite() && p.y.is_finite() && p.theta.is_finite()))
    {
        return Err(PlanError::BadPoses(format!(
            "robot {k} has a non-finite pose"
        )));
    }
    let slot_poses = goal.poses();
    let heading = match heading {
        GoalHeading::Fixed(h) => h,
        GoalHeading::Auto(_) => assign::mean_heading(poses),
    };
    let (aligned, goal_frame) = assign::align_center(&slot_poses, poses, heading);
    let pins: Vec<Option<RobotKind>> = goal.slots.iter().map(|s| s.kind).collect();
    let slot_robot = assign::assign_slots(&aligned, &pins, poses, kinds)?;
    let n = poses.len();
    let mut robot_slot = vec![0; n];
    for (s, &r) in slot_robot.iter().enumerate() {
        robot_slot[r] = s;
    }

    // Root slot.
    let pilot_slots: Vec<usize> = {
        let mut pinned: Vec<usize> = [goal.front_slot(), goal.back_slot()]
            .into_iter()
            .flatten()
            .filter(|&s| pins[s] == Some(RobotKind::Pilot))
            .collect();
        pinned.extend((0..n).filter(|&s| pins[s] == Some(RobotKind::Pilot)));
        pinned.extend((0..n).filter(|&s| kinds[slot_robot[s]] == RobotKind::Pilot));
        pinned
    };
    let root_slot = pilot_slots.first().copied().unwrap_or_else(|| {
        let (cx, cy) = (
            slot_poses.iter().map(|p| p.x).sum::<f64>() / n as f64,
            slot_poses.iter().map(|p| p.y).sum::<f64>() / n as f64,
        );
        let centre = Pose::new(cx, cy, 0.0);
        (0..n)
            .min_by(|&a, &b| {
                let da = slot_poses[a].distance(&centre);
                let db = slot_poses[b].distance(&centre);
                da.partial_cmp(&db).unwrap().then(a.cmp(&b))
            })
            .unwrap_or(0)
    });

    // Alg. 1 on the goal; sort by goal distance (stable: ties keep tree order).
    let tree = pairs::find_exist_pairs(body, &slot_poses);
    let mut edges: Vec<heads::TreeEdge> = tree
        .iter()
        .map(|p| {
            (
                p.robots,
                p.points,
                slot_poses[p.robots[0]].distance(&slot_poses[p.robots[1]]),
            )
        })
        .collect();
    edges.sort_by(|a, b| a.2.partial_cmp(&b.2).unwrap());
    let tol = 1e-6 * body.side.max(1e-3);
    let shortest = edges.first().map_or(0.0, |e| e.2);
    heads::prefer_end_heads(&slot_poses, body, &mut edges, root_slot, shortest, tol);
    let mut other_pilots: Vec<usize> = pilot_slots
        .into_iter()
        .filter(|&s| s != root_slot)
        .collect();
    other_pilots.sort_unstable();
    other_pilots.dedup();
    let touch = 1.25f64.sqrt() * body.side;
    leaves::pilots_as_leaves(&slot_poses, body, &mut edges, &other_pilots, touch, tol);

    // Orient the tree away from the root: BFS over slots.
    let mut adjacency = vec![Vec::new(); n];
    for (k, e) in edges.iter().enumerate() {
        adjacency[e.0[0]].push(k);
        adjacency[e.0[1]].push(k);
    }
    let mut depth = vec![usize::MAX; n];
    let mut anchor = (0..n).collect::<Vec<usize>>(); // slots
    let mut side = vec![0.0f64; n];
    let mut parent_of_edge = vec![usize::MAX; edges.len()];
    depth[root_slot] = 0;
    let mut queue = std::collections::VecDeque::from([root_slot]);
    while let Some(s) = queue.pop_front() {
        for &k in &adjacency[s] {
            let e = &edges[k];
            let other = if e.0[0] == s { e.0[1] } else { e.0[0] };
            if depth[other] == usize::MAX {
                let cross = usize::from(e.2 > shortest + tol);
                depth[other] = depth[s] + cross;
                if cross == 1 {
                    // the parent's side, seen from the child
                    let y = slot_poses[other].relative(&slot_poses[s]).y;
                    anchor[other] = other;
                    side[other] = if y >= 0.0 { 1.0 } else { -1.0 };
                } else {
                    anchor[other] = anchor[s];
                    side[other] = side[s];
                }
                parent_of_edge[k] = s;
                queue.push_back(other);
            }
        }
    }

    let points = body.connection_points();
    let mut goal_pairs: Vec<GoalPair> = edges
        .iter()
        .enumerate()
        .map(|(k, (slots, pts, d))| {
            let (ps, cs, pp, cp) = if parent_of_edge[k] == slots[0] {
                (slots[0], slots[1], pts[0], pts[1])
            } else {
                (slots[1], slots[0], pts[1], pts[0])
            };
            GoalPair {
                robots: [slot_robot[ps], slot_robot[cs]],
                slots: [ps, cs],
                points: [pp, cp],
                point_offsets: [points[pp], points[cp]],
                goal_distance: *d,
                relative: slot_poses[ps].relative(&slot_poses[cs]),
                depends_on: Vec::new(),
            }
        })
        .collect();

    // Convex first: a pair depends on the strictly shorter pairs in the
    // components (under shorter pairs) of its two robots.
    for k in 0..goal_pairs.len() {
        let d = goal_pairs[k].goal_distance;
        let mut comp = crate::stats::DisjointSets::new(n);
        let shorter: Vec<usize> = (0..goal_pairs.len())
            .filter(|&q| goal_pairs[q].goal_distance < d - tol)
            .collect();
        for &q in &shorter {
            let [a, b] = goal_pairs[q].slots;
            comp.union(a, b);
        }
        let [a, b] = goal_pairs[k].slots;
        let (ra, rb) = (comp.find(a), comp.find(b));
        goal_pairs[k].depends_on = shorter
            .into_iter()
            .filter(|&q| {
                let r = comp.find(goal_pairs[q].slots[0]);
                r == ra || r == rb
            })
            .collect();
    }

    inner_columns_first(&mut goal_pairs, &slot_poses, &depth, body);
    heads::flanked_heads_first(
        &mut goal_pairs,
        &slot_poses,
        body,
        shortest,
        tol,
        &other_pilots,
    );

    let stage_depth = (0..n).map(|r| depth[robot_slot[r]]).collect();
    let stage_anchor = (0..n).map(|r| slot_robot[anchor[robot_slot[r]]]).collect();
    let stage_side = (0..n).map(|r| side[robot_slot[r]]).collect();
    let root = slot_robot[root_slot];
    Ok(Plan {
        body: *body,
        goal_frame,
        slot_poses,
        aligned,
        robot_slot,
        slot_robot,
        pairs: goal_pairs,
        root,
        stage_depth,
        stage_anchor,
        stage_side,
    })
}

/// Inner columns first (our addition to Alg. 2): a pair whose child's slot
/// stands side on beside a slot of a column staged nearer the root (smaller
/// `depth`, per slot) that has side neighbours on both sides also depends
/// on the pair that docks that slot. Docked last between two finished
/// columns, such a slot is a pocket: the robot comes in along one
/// neighbour's face with the other's a body width away, its knobs meet the
/// neighbours' at the wrong offset on the way, and it latched there and was
/// released for good (e.g. the middle column's front slot of a
/// `mesh:3,3,3`, between the root's column and the outer one). A
/// slot with neighbours on one side only is no pocket, and its neighbours
/// go on growing with it. Depth only grows along these dependencies, so
/// they make no cycle.
fn inner_columns_first(
    pairs: &mut [GoalPair],
    slot_poses: &[Pose],
    depth: &[usize],
    body: &RobotBody,
) {
    let n = slot_poses.len();
    let docking: Vec<Option<usize>> = (0..n)
        .map(|s| pairs.iter().position(|p| p.slots[1] == s))
        .collect();
    let between: Vec<bool> = slot_poses
        .iter()
        .map(|p| sides_on(body.side, p, slot_poses) == (true, true))
        .collect();
    for k in 0..pairs.len() {
        let [parent, child] = pairs[k].slots;
        for (s, pose) in slot_poses.iter().enumerate() {
            if s == parent
                || !between[s]
                || depth[s] >= depth[child]
                || side_on(body.side, &slot_poses[child], pose).is_none()
            {
                continue;
            }
            if let Some(q) = docking[s].filter(|q| !pairs[k].depends_on.contains(q)) {
                pairs[k].depends_on.push(q);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::wrap_angle;
    use rand::{Rng, SeedableRng};
    use rand_pcg::Pcg64;

    /// `n` robot poses spread over a 0.4 m square, headings in (−3, 3) rad.
    fn random_poses(rng: &mut Pcg64, n: usize) -> Vec<Pose> {
        (0..n)
            .map(|_| {
                Pose::new(
                    rng.random_range(-0.2..0.2),
                    rng.random_range(-0.2..0.2),
                    rng.random_range(-3.0..3.0),
                )
            })
            .collect()
    }

    /// mesh:2,2 planned for four non-pilots spread along x, and its body.
    fn mesh22() -> (Plan, RobotBody) {
        let body = RobotBody::default();
        let goal = Goal::parse("mesh:2,2", &body).unwrap();
        let poses: Vec<Pose> = (0..4)
            .map(|k| Pose::new(0.1 * k as f64, 0.05 * (k % 2) as f64, 0.3 * k as f64))
            .collect();
        let plan = make_plan(&goal, &kinds(4, 0), &poses, &body, GoalHeading::default()).unwrap();
        (plan, body)
    }

    fn kinds(n: usize, pilots: usize) -> Vec<RobotKind> {
        (0..n)
            .map(|k| {
                if k < pilots {
                    RobotKind::Pilot
                } else {
                    RobotKind::NonPilot
                }
            })
            .collect()
    }

    /// Two robots trading slots: each pair keeps its slots and its order,
    /// and names the robot now standing in each; staging goes with the slot.
    #[test]
    fn swapped_robots_trade_slots_and_nothing_else() {
        let (plan, _) = mesh22();
        let mut others = (0..4).filter(|&r| r != plan.root);
        let (a, b) = (others.next().unwrap(), others.next().unwrap());
        let mut swapped = plan.clone();
        assert!(swapped.swap_robots(a, b));
        assert!(!swapped.clone().swap_robots(a, plan.root), "the root stays");
        assert_eq!(swapped.robot_slot[a], plan.robot_slot[b]);
        assert_eq!(swapped.slot_robot[plan.robot_slot[a]], b);
        for (p, q) in plan.pairs.iter().zip(&swapped.pairs) {
            assert_eq!(p.slots, q.slots);
            for k in 0..2 {
                assert_eq!(swapped.slot_robot[q.slots[k]], q.robots[k]);
            }
        }
        for r in 0..4 {
            let s = swapped.robot_slot[r];
            let before = plan.slot_robot[s];
            assert_eq!(swapped.stage_depth[r], plan.stage_depth[before]);
            assert_eq!(
                swapped.robot_slot[swapped.stage_anchor[r]],
                plan.robot_slot[plan.stage_anchor[before]]
            );
        }
        swapped.swap_robots(a, b);
        assert_eq!(swapped, plan, "swapping back restores the plan");
        let p = &plan.pairs[0];
        let f = p.flipped();
        assert_eq!(f.robots, [p.robots[1], p.robots[0]]);
        let back = plan.slot_poses[f.slots[0]].compose(&f.relative);
        assert!(back.distance(&plan.slot_poses[f.slots[1]]) < 1e-12);
        assert_eq!(&f.flipped(), p);
    }

    #[test]
    fn mesh_pairs_are_sorted_and_cross_pairs_depend_on_columns() {
        let (plan, body) = mesh22();
        assert_eq!(plan.pairs.len(), 3);
        let l = body.side;
        assert!((plan.pairs[0].goal_distance - l).abs() < 1e-12);
        assert!((plan.pairs[1].goal_distance - l).abs() < 1e-12);
        assert!((plan.pairs[2].goal_distance - 1.25f64.sqrt() * l).abs() < 1e-12);
        assert_eq!(plan.pairs[2].depends_on, vec![0, 1]);
        assert!(plan.pairs[0].depends_on.is_empty());
        // the root is never a child
        assert!(plan.pairs.iter().all(|p| p.robots[1] != plan.root));
        // exactly one column is staged behind the other
        let staged = plan.stage_depth.iter().filter(|&&d| d == 1).count();
        assert_eq!(staged, 2);
    }

    #[test]
    fn pinned_pilot_takes_the_front_and_is_root() {
        let body = RobotBody::default();
        let mut goal = Goal::parse("line:4", &body).unwrap();
        goal.pin_pilots("front".parse().unwrap()).unwrap();
        let poses: Vec<Pose> = (0..4)
            .map(|k| Pose::new(-0.1 * k as f64, 0.0, 0.0))
            .collect();
        // robot 3 (the rearmost) is the pilot: it must still get slot 0
        let mut k = kinds(4, 0);
        k[3] = RobotKind::Pilot;
        let plan = make_plan(&goal, &k, &poses, &body, GoalHeading::default()).unwrap();
        assert_eq!(plan.slot_robot[0], 3);
        assert_eq!(plan.root, 3);
    }

    /// With a front and a back pilot, mesh:2,2's back pilot is a leaf
    /// behind the other column's head, which stands beside both slots of
    /// the root's column: the slot behind the root is docked only after the
    /// pilot's pair, so that the head comes in past an empty slot.
    #[test]
    fn a_head_beside_two_slots_comes_in_before_the_second() {
        let body = RobotBody::default();
        let mut rng = Pcg64::seed_from_u64(3);
        for _ in 0..10 {
            let mut goal = Goal::parse("mesh:2,2", &body).unwrap();
            goal.pin_pilots("front,back".parse().unwrap()).unwrap();
            let poses = random_poses(&mut rng, 4);
            let plan =
                make_plan(&goal, &kinds(4, 2), &poses, &body, GoalHeading::default()).unwrap();
            let pairs = &plan.pairs;
            let root_slot = plan.robot_slot[plan.root];
            let shortest = pairs[0].goal_distance;
            let cross = pairs
                .iter()
                .position(|p| p.goal_distance > shortest + 1e-9)
                .unwrap();
            let [parent, head] = pairs[cross].slots;
            assert_eq!(
                parent, root_slot,
                "the head joins the root's column at the root"
            );
            let pilot_pair = pairs.iter().position(|p| p.slots[0] == head).unwrap();
            let pilot = plan.slot_robot[pairs[pilot_pair].slots[1]];
            assert_eq!(
                kinds(4, 2)[pilot],
                RobotKind::Pilot,
                "the pilot hangs on the head"
            );
            let behind_root = pairs
                .iter()
                .position(|p| p.slots[0] == root_slot && p.slots[1] != head)
                .unwrap();
            assert!(
                side_on(
                    body.side,
                    &plan.slot_poses[head],
                    &plan.slot_poses[pairs[behind_root].slots[1]]
                )
                .is_some(),
                "the head stands beside the slot behind the root"
            );
            assert!(
                heads::depends(pairs, behind_root, pilot_pair),
                "the slot behind the root waits for the head's column"
            );
            assert!(!heads::depends(pairs, pilot_pair, behind_root));
        }
    }

    /// Applying a rigid motion G to every robot (and turning the goal heading
    /// with it) leaves the assignment and pairs unchanged and moves the
    /// aligned goal by G.
    #[test]
    fn plan_is_se2_equivariant() {
        let body = RobotBody::default();
        let mut rng = Pcg64::seed_from_u64(3);
        for spec in ["line:3", "mesh:2,2", "mesh:3,3", "mesh:2,3,2"] {
            for _ in 0..10 {
                let goal = Goal::parse(spec, &body).unwrap();
                let n = goal.len();
                let poses = random_poses(&mut rng, n);
                let g = Pose::new(
                    rng.random_range(-2.0..2.0),
                    rng.random_range(-2.0..2.0),
                    rng.random_range(-3.0..3.0),
                );
                let h = rng.random_range(-3.0..3.0);
                let k = kinds(n, 1);
                let moved: Vec<Pose> = poses.iter().map(|p| g.compose(p)).collect();
                let a = make_plan(&goal, &k, &poses, &body, GoalHeading::Fixed(h)).unwrap();
                let b =
                    make_plan(&goal, &k, &moved, &body, GoalHeading::Fixed(h + g.theta)).unwrap();
                assert_eq!(a.slot_robot, b.slot_robot);
                assert_eq!(a.root, b.root);
                assert_eq!(a.pairs, b.pairs);
                for (pa, pb) in a.aligned.iter().zip(&b.aligned) {
                    let ga = g.compose(pa);
                    assert!(ga.distance(pb) < 1e-9);
                    assert!(wrap_angle(ga.theta - pb.theta).abs() < 1e-9);
                }
                // auto heading is equivariant without being told G
                let c = make_plan(&goal, &k, &poses, &body, "auto".parse().unwrap()).unwrap();
                let d = make_plan(&goal, &k, &moved, &body, "auto".parse().unwrap()).unwrap();
                assert_eq!(c.slot_robot, d.slot_robot);
            }
        }
    }

    /// No nose-to-tail slot is left to be docked last between two columns
    /// (a pocket): of the side neighbours on its two sides, those on one side
    /// are all docked after it (by dependency), unless that side has none.
    #[test]
    fn no_slot_is_docked_between_two_finished_columns() {
        let body = RobotBody::default();
        let mut rng = Pcg64::seed_from_u64(5);
        for spec in ["mesh:3,3,3", "mesh:2,3,2", "mesh:4,4,4,4"] {
            for pilots in [0, 1] {
                let goal = Goal::parse(spec, &body).unwrap();
                let n = goal.len();
                let poses = random_poses(&mut rng, n);
                let plan = make_plan(
                    &goal,
                    &kinds(n, pilots),
                    &poses,
                    &body,
                    GoalHeading::default(),
                )
                .unwrap();
                let pairs = &plan.pairs;
                // whether pair q depends on pair k, directly or not
                let after = |k: usize, q: usize| q != k && heads::depends(pairs, q, k);
                let shortest = pairs[0].goal_distance;
                for (k, p) in pairs.iter().enumerate() {
                    if p.goal_distance > shortest + 1e-9 {
                        continue; // a column head joins beside: placed, not docked
                    }
                    let child = p.slots[1];
                    let mut open = [true, true]; // right, left: docked after it
                    let mut any = [false, false];
                    for s in 0..n {
                        let Some(side) =
                            side_on(body.side, &plan.slot_poses[child], &plan.slot_poses[s])
                        else {
                            continue;
                        };
                        let i = usize::from(side == crate::geometry::Side::Left);
                        any[i] = true;
                        let later = pairs
                            .iter()
                            .position(|q| q.slots[1] == s)
                            .is_some_and(|q| after(k, q));
                        open[i] &= later;
                    }
                    assert!(
                        !(any[0] && any[1]) || open[0] || open[1],
                        "{spec}/{pilots}: pair {k} docks slot {child} between two columns"
                    );
                }
            }
        }
    }
}
