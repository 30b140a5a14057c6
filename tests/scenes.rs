//! Hand-built scenes: two or three robots placed by hand, a few ticks of
//! the controller, an assertion about a pair's phase or a command. Each
//! pins one mechanism (`docs/architecture.md`), independent of any seed of
//! a simulation.

use puzzleswarm::control::barrier::BarrierParams;
use puzzleswarm::control::{ConfigurationController, ControlParams, PairPhase, Role};
use puzzleswarm::geometry::{separation, Pose, RobotBody};
use puzzleswarm::plan::Goal;
use puzzleswarm::robot::RobotKind;

#[path = "support/controller.rs"]
mod support;

const DT: f64 = 0.01;

fn controller(spec: &str, start: &[Pose]) -> ConfigurationController {
    controller_with(spec, start, ControlParams::default())
}

fn controller_with(spec: &str, start: &[Pose], params: ControlParams) -> ConfigurationController {
    let kinds = vec![RobotKind::NonPilot; start.len()];
    support::controller(spec, &kinds, start, params)
}

/// mesh:2,2: the pair that joins a column head to the root waits while the
/// head places itself. The head, pushed flush against the root as the goal
/// puts it (its knobs latched early), is connected at once, and nothing
/// is pulled out of it.
#[test]
fn a_goal_pair_that_latched_before_its_turn_is_accepted() {
    let start = mesh22_start();
    let mut c = controller("mesh:2,2", &start);
    let root = c.plan().root;
    c.tick(0.0, &start).unwrap();
    let waiting = (0..c.plan().pairs.len())
        .find(|&k| c.phases()[k] == PairPhase::Pending && c.plan().pairs[k].robots.contains(&root))
        .expect("the root's pair with the column head waits");
    let pair = c.plan().pairs[waiting].clone();
    let other = pair.robots[0] + pair.robots[1] - root;
    let mut poses = start.to_vec();
    let mut t = DT;
    for _ in 0..5 {
        c.tick(t, &poses).unwrap();
        t += DT;
    }
    assert_eq!(c.phases()[waiting], PairPhase::Pending);
    // the head now sits flush where the goal puts it beside the root
    let want = if pair.robots[0] == root {
        poses[root].compose(&pair.relative)
    } else {
        poses[root].compose(&pair.relative.inverse())
    };
    poses[other] = want;
    let mut released = 0;
    for _ in 0..30 {
        released += c.tick(t, &poses).unwrap().report.released.len();
        t += DT;
    }
    assert_eq!(c.phases()[waiting], PairPhase::Connected);
    assert_eq!(released, 0);
}

/// line:3 around a root in the middle slot: the root stands, so robots
/// dock to both its sides at once; mesh:2,2: a column head that places
/// itself (it moves) takes no docking until it is placed.
#[test]
fn a_standing_assembly_is_docked_to_at_several_sides_at_once() {
    let start = [
        Pose::new(0.0, 0.0, 0.0),
        Pose::new(-0.3, 0.02, 0.0),
        Pose::new(0.3, 0.15, 1.0),
    ];
    let mut c = controller("line:3", &start);
    let root = c.plan().root;
    let out = c.tick(0.0, &start).unwrap();
    assert!(c.phases().iter().all(|p| *p == PairPhase::Executing));
    for (k, p) in c.plan().pairs.iter().enumerate() {
        let child = p.robots[0] + p.robots[1] - root;
        assert_eq!(out.report.roles[child], Role::Docking { pair: k });
    }
    let start = mesh22_start();
    let mut c = controller("mesh:2,2", &start);
    let out = c.tick(0.0, &start).unwrap();
    let head = (0..4)
        .find(|&r| matches!(out.report.roles[r], Role::Placing { .. }))
        .expect("a head places itself");
    for (k, p) in c.plan().pairs.iter().enumerate() {
        if p.robots[1] == head {
            assert_eq!(c.phases()[k], PairPhase::Pending, "{p:?}");
        }
    }
}

/// line:2: the docking robot touches the root side by side, aligned, as
/// engaged knobs hold robots, which the goal does not want. Its knobs do
/// not let go (the poses stay as they are, whatever it is commanded): each
/// release that times out is followed by a faster one.
#[test]
fn a_release_that_does_not_let_go_escalates() {
    let start = [Pose::new(0.0, 0.0, 0.0), Pose::new(0.3, 0.2, 2.0)];
    let mut c = controller("line:2", &start);
    let root = c.plan().root;
    let mover = 1 - root;
    let mut poses = start.to_vec();
    poses[mover] = poses[root].compose(&Pose::new(0.0, 0.05, 0.0));
    let (mut t, mut started) = (0.0, Vec::new());
    let mut fastest: Vec<f64> = Vec::new();
    for _ in 0..1200 {
        let out = c.tick(t, &poses).unwrap();
        if !out.report.released.is_empty() {
            started.push(t);
            fastest.push(0.0);
            assert_eq!(out.report.roles[mover], Role::Releasing { from: root });
            assert_eq!(out.report.roles[root], Role::Held { by: mover });
        }
        if let Some(f) = fastest.last_mut() {
            *f = f.max(out.commands[mover][0].abs());
        }
        t += DT;
    }
    assert!(started.len() >= 3, "releases started at {started:?}");
    assert!(
        fastest.windows(2).take(2).all(|w| w[1] > w[0] * 1.2),
        "each pull faster: {fastest:?}"
    );
    assert!(
        started[2] - started[1] > started[1] - started[0],
        "and longer: {started:?}"
    );
}

/// line:2: the docking robot stands flush at its slot but 4.5 mm to the
/// side, its knobs not engaged (a near miss). Engaged-looking as the
/// poses are, it is not released: its insert backs out and comes in again,
/// and nothing is pulled. Half a body to the side (knobs latched at the
/// wrong offset), the same robot is released.
#[test]
fn a_near_miss_at_the_slot_is_retried_not_released() {
    let run = |lateral: f64| {
        let start = [Pose::new(0.0, 0.0, 0.0), Pose::new(0.3, 0.2, 2.0)];
        let mut c = controller("line:2", &start);
        let root = c.plan().root;
        let mover = 1 - root;
        let first = c.tick(0.0, &start).unwrap();
        let slot = first.report.pairs[0].target.unwrap();
        let mut poses = start.to_vec();
        poses[mover] = slot.compose(&Pose::new(0.0005, lateral, 0.0));
        let (mut released, mut retries) = (0, 0);
        for step in 1..=600 {
            let out = c.tick(step as f64 * DT, &poses).unwrap();
            released += out.report.released.len();
            retries = out.report.pairs[0].retries;
        }
        (released, retries)
    };
    let (released, retries) = run(0.0045);
    assert_eq!(released, 0, "a near miss was released");
    assert!(retries > 0, "the insert never backed out");
    let (released, _) = run(0.025);
    assert!(released > 0, "a latch half a body off was not released");
}

/// Four non-pilots for a line:4 whose first tick executes one pair, a robot
/// docking to the root, while one robot waits idle.
fn line4_start() -> [Pose; 4] {
    [
        Pose::new(0.0, 0.0, 0.0),
        Pose::new(-0.3, 0.02, 0.0),
        Pose::new(0.3, 0.15, 1.0),
        Pose::new(0.35, -0.12, 1.0),
    ]
}

/// line:4 from `line4_start`, ticked once.
struct Line4 {
    c: ConfigurationController,
    root: usize,
    /// The pair executing: a robot docking to the root.
    k: usize,
    /// Its docking robot.
    mover: usize,
    /// The robot waiting idle.
    idle: usize,
    /// Every robot's role on the first tick.
    roles: Vec<Role>,
}

fn line4_scene() -> Line4 {
    let start = line4_start();
    let mut c = controller("line:4", &start);
    let root = c.plan().root;
    let first = c.tick(0.0, &start).unwrap();
    let k = (0..c.plan().pairs.len())
        .find(|&k| c.phases()[k] == PairPhase::Executing)
        .expect("a pair executes");
    let robots = c.plan().pairs[k].robots;
    assert!(robots.contains(&root), "{robots:?}");
    let roles = first.report.roles.clone();
    let idle = (0..4)
        .find(|&r| roles[r] == Role::Idle)
        .expect("one robot waits, idle");
    Line4 {
        c,
        root,
        k,
        mover: robots[0] + robots[1] - root,
        idle,
        roles,
    }
}

/// The slot the robot docking to the root in `line4_scene` docks into.
fn slot_of_mover(c: &ConfigurationController, start: &[Pose]) -> Pose {
    let root = c.plan().root;
    let k = (0..c.plan().pairs.len())
        .find(|&k| c.phases()[k] == PairPhase::Executing)
        .expect("a pair executes");
    let pair = &c.plan().pairs[k];
    if pair.robots[0] == root {
        start[root].compose(&pair.relative)
    } else {
        start[root].compose(&pair.relative.inverse())
    }
}

/// line:4: an idle robot stands flush at the slot another robot docks
/// into, half a body to the side, its knobs latched to the root's (the
/// poses stay as they are, whatever it is commanded). It has no leader to
/// pull it out, so it pulls itself out: making way, it would drag the
/// root, and everything docked to it, along.
#[test]
fn an_idle_robot_latched_half_a_body_off_pulls_itself_out() {
    let start = line4_start();
    let Line4 {
        mut c, root, idle, ..
    } = line4_scene();
    let slot = slot_of_mover(&c, &start);
    let mut poses = start.to_vec();
    poses[idle] = slot.compose(&Pose::new(0.0, 0.5 * RobotBody::default().side, 0.0));
    let mut pulled = None;
    for step in 1..=300 {
        let out = c.tick(step as f64 * DT, &poses).unwrap();
        if out.report.released.contains(&[idle, root]) {
            pulled = Some(out.report.roles[idle]);
            assert_eq!(out.report.roles[root], Role::Held { by: idle });
            break;
        }
    }
    assert_eq!(pulled, Some(Role::Releasing { from: root }));
}

/// line:3 around a root in the middle slot: a robot that is not yet in
/// place stands flush in the other end slot, the one another robot far
/// away is assigned to. The two trade slots: the pair it sits in is
/// connected and nothing is released; the other robot now has its slot.
#[test]
fn an_early_latch_into_another_slot_trades_slots() {
    let start = [
        Pose::new(0.0, 0.0, 0.0),
        Pose::new(-0.3, 0.2, 2.0),
        Pose::new(0.3, -0.25, -1.0),
    ];
    let mut c = controller("line:3", &start);
    let plan = c.plan().clone();
    let root = plan.root;
    assert_eq!(plan.robot_slot[root], 1, "the root takes the middle slot");
    let mut others = (0..3).filter(|&r| r != root);
    let (mover, owner) = (others.next().unwrap(), others.next().unwrap());
    let mut poses = start.to_vec();
    let owner_slot = plan.robot_slot[owner];
    let mover_slot = plan.robot_slot[mover];
    poses[mover] = poses[root]
        .compose(&plan.slot_poses[plan.robot_slot[root]].relative(&plan.slot_poses[owner_slot]));
    let (mut t, mut traded, mut released) = (0.0, Vec::new(), 0);
    for _ in 0..40 {
        let out = c.tick(t, &poses).unwrap();
        traded.extend(out.report.reassigned.iter().copied());
        released += out.report.released.len();
        t += DT;
    }
    assert_eq!(traded, vec![[mover, owner]]);
    assert_eq!(released, 0);
    assert_eq!(c.plan().robot_slot[mover], owner_slot);
    assert_eq!(c.plan().robot_slot[owner], mover_slot);
    let k = (0..c.plan().pairs.len())
        .find(|&k| {
            let p = &c.plan().pairs[k].robots;
            p.contains(&root) && p.contains(&mover)
        })
        .expect("the mover's pair with the root");
    assert_eq!(c.phases()[k], PairPhase::Connected);
}

/// line:4 from four robots packed 1–3 cm apart (six packings: the same
/// places, headings turned), driven by their own commands (plain
/// kinematics) for 6 s each. With the barrier rows, every
/// command of every tick closes no two robots of different assemblies
/// faster than the barrier allows, `max(γ·(gap − margin), c)`; without
/// it the same scene closes some pair faster (so the check can fail).
#[test]
fn barrier_rows_bound_how_fast_robots_close_on_each_other() {
    let packing = |turn: f64| {
        [
            Pose::new(0.0, 0.0, turn),
            Pose::new(0.075, 0.01, 3.0 + turn),
            Pose::new(0.02, 0.07, -1.2 - turn),
            Pose::new(-0.07, 0.03, 0.4 + 2.0 * turn),
        ]
    };
    let side = RobotBody::default().side;
    let worst_excess = |enabled: bool, start: [Pose; 4]| {
        let b = BarrierParams {
            enabled,
            ..BarrierParams::default()
        };
        let params = ControlParams {
            barrier: b,
            ..ControlParams::default()
        };
        let mut c = controller_with("line:4", &start, params);
        let mut poses = start.to_vec();
        let mut worst = f64::NEG_INFINITY;
        for k in 0..600 {
            let out = c.tick(k as f64 * DT, &poses).unwrap();
            let connected: Vec<[usize; 2]> = c
                .plan()
                .pairs
                .iter()
                .zip(c.phases())
                .filter(|(_, ph)| **ph == PairPhase::Connected)
                .map(|(p, _)| p.robots)
                .collect();
            let next: Vec<Pose> = poses
                .iter()
                .zip(&out.commands)
                .map(|(p, u)| p.unicycle_step(*u, 1e-4))
                .collect();
            for i in 0..4 {
                for j in i + 1..4 {
                    if connected.contains(&[i, j]) || connected.contains(&[j, i]) {
                        continue;
                    }
                    let gap = separation(side, &poses[i], &poses[j]);
                    let closing = (gap - separation(side, &next[i], &next[j])) / 1e-4;
                    let floor = b.contact_speed.max(0.05); // non-pilot start-up ≈ 0.047 m/s
                    let allowed = (b.gamma * (gap - b.margin)).max(floor);
                    worst = worst.max(closing - allowed);
                }
            }
            poses = out
                .commands
                .iter()
                .zip(&poses)
                .map(|(u, p)| p.unicycle_step(*u, DT))
                .collect();
        }
        worst
    };
    let turns = [0.0, 0.5, 1.0, 1.5, 2.0, 2.5];
    let with = turns
        .iter()
        .map(|t| worst_excess(true, packing(*t)))
        .fold(f64::NEG_INFINITY, f64::max);
    assert!(with < 1e-3, "closing faster than allowed by {with} m/s");
    let without = turns
        .iter()
        .map(|t| worst_excess(false, packing(*t)))
        .fold(f64::NEG_INFINITY, f64::max);
    assert!(without > 0.01, "the scenes never close fast: {without}");
}

/// `line:2` of two pilots pinned front and back, starting at `start`, in
/// `arena`.
fn two_pilots(
    start: &[Pose],
    params: ControlParams,
    arena: [[f64; 2]; 2],
) -> ConfigurationController {
    pilots_front_and_back("line:2", &[RobotKind::Pilot; 2], start, params, arena)
}

/// `spec` of robots of `kinds` (two pilots) with the pilots pinned front
/// and back, starting at `start`, in `arena`.
fn pilots_front_and_back(
    spec: &str,
    kinds: &[RobotKind],
    start: &[Pose],
    params: ControlParams,
    arena: [[f64; 2]; 2],
) -> ConfigurationController {
    let mut goal = Goal::parse(spec, &RobotBody::default()).unwrap();
    goal.pin_pilots("front,back".parse().unwrap()).unwrap();
    let mut c = support::controller_for(&goal, kinds, start, params);
    c.set_arena(Some(arena));
    c
}

/// Two pilots, `line:2` pinned front and back, in a 2 m arena: the back
/// pilot stands 0.3 m off, facing away. It plans its own path to the
/// pre-dock pose on the front pilot's axis (`control::pilot_path`),
/// follows it, and then drives in along the axis: plain unicycles
/// integrated with the commands end with it on the axis, short of the
/// slot by less than the body, heading as the goal wants. The front pilot
/// (the root) never moves.
#[test]
fn a_back_pilot_drives_to_its_slot_by_itself() {
    use puzzleswarm::control::PilotStage;
    let start = [Pose::new(0.0, 0.0, 0.0), Pose::new(-0.1, 0.3, 2.5)];
    let arena = [[-1.0, -1.0], [1.0, 1.0]];
    let mut c = two_pilots(&start, ControlParams::default(), arena);
    assert!(
        c.stranded_pilots().is_empty(),
        "the back pilot docks itself"
    );
    let root = c.plan().root;
    let pilot = 1 - root;
    let pair = c.plan().pairs[0].clone();
    let mut poses = start.to_vec();
    let mut stages = Vec::new();
    let mut t = 0.0;
    let slot = |poses: &[Pose]| poses[root].compose(&pair.relative);
    while t < 90.0 {
        let out = c.tick(t, &poses).unwrap();
        let stage = out.report.pairs[0].pilot;
        if stages.last() != Some(&stage) {
            stages.push(stage);
        }
        assert_eq!(out.commands[root], [0.0, 0.0], "the root stays put");
        assert_eq!(out.report.roles[pilot], Role::PilotDocking { pair: 0 });
        poses[pilot] = poses[pilot].unicycle_step(out.commands[pilot], DT);
        t += DT;
        // In the slot's frame: stop once it is within 5 mm of the slot.
        let e = slot(&poses).inverse().compose(&poses[pilot]);
        if stage == Some(PilotStage::Final) && e.x.abs() < 0.005 {
            break;
        }
    }
    let e = slot(&poses).inverse().compose(&poses[pilot]);
    assert!(
        stages.contains(&Some(PilotStage::Coarse)) && stages.contains(&Some(PilotStage::Final)),
        "{stages:?}"
    );
    assert!(
        e.x.abs() < 0.005 && e.y.abs() < 0.003,
        "{e:?} after {t:.1} s"
    );
    assert!(e.theta.abs() < 0.05, "{e:?}");
    assert_eq!(poses[root], start[root]);
}

/// The same two pilots: once the back pilot, on its last stretch, has
/// come within 2 mm of its slot, the root gives way in front of it (the
/// pilot pushes it, its knobs not latching), so it comes no nearer. Within
/// `FINAL_STALL` × `retry_after` (2 s) of that it leaves its last stretch
/// and plans again, instead of pushing the root on for good.
#[test]
fn a_pilot_that_pushes_what_it_docks_to_backs_out() {
    use puzzleswarm::control::PilotStage;
    let start = [Pose::new(0.0, 0.0, 0.0), Pose::new(-0.1, 0.3, 2.5)];
    let arena = [[-1.0, -1.0], [1.0, 1.0]];
    let mut c = two_pilots(&start, ControlParams::default(), arena);
    let root = c.plan().root;
    let pilot = 1 - root;
    let pair = c.plan().pairs[0].clone();
    let mut poses = start.to_vec();
    let slot = |poses: &[Pose]| poses[root].compose(&pair.relative);
    let mut pushed_since = None;
    let mut t = 0.0;
    while t < 90.0 {
        let out = c.tick(t, &poses).unwrap();
        let stage = out.report.pairs[0].pilot;
        if let Some(since) = pushed_since {
            if stage != Some(PilotStage::Final) {
                let pushed: f64 = t - since;
                assert!(pushed < 2.5, "it pushed for {pushed:.1} s");
                return;
            }
        }
        let before = poses[pilot];
        poses[pilot] = poses[pilot].unicycle_step(out.commands[pilot], DT);
        let e = slot(&poses).inverse().compose(&poses[pilot]);
        if stage == Some(PilotStage::Final) && e.x.abs() < 0.002 {
            // the root moves on with the pilot: pushed, not docked to
            pushed_since.get_or_insert(t);
            poses[root].x += poses[pilot].x - before.x;
            poses[root].y += poses[pilot].y - before.y;
        }
        t += DT;
    }
    panic!("never pushed (reached {pushed_since:?}) or never stopped pushing");
}

/// The same two pilots in an arena too small for any of the back pilot's
/// turns (0.9 m × 0.6 m, arcs of 1.3 m): after `place_after` searches it
/// asks to be put at its pre-dock pose by hand, braked meanwhile; put
/// there, it goes on by itself and drives in along the slot's axis.
#[test]
fn a_pilot_with_no_path_asks_to_be_placed_and_goes_on_once_it_is() {
    use puzzleswarm::control::PilotStage;
    let start = [Pose::new(0.0, 0.0, 0.0), Pose::new(-0.1, 0.2, 2.5)];
    let mut params = ControlParams::default();
    params.pilot.place_after = 2;
    params.pilot.retry_after = 0.5;
    let mut c = two_pilots(&start, params, [[-0.6, -0.3], [0.3, 0.3]]);
    let root = c.plan().root;
    let pilot = 1 - root;
    let pair = c.plan().pairs[0].clone();
    let mut poses = start.to_vec();
    let mut t = 0.0;
    while c.placements().is_empty() {
        assert!(t < 5.0, "never asked to be placed");
        let out = c.tick(t, &poses).unwrap();
        assert_eq!(out.commands[pilot], [0.0, 0.0], "no path: it stands");
        t += DT;
    }
    let asked = c.placements()[0];
    assert_eq!(asked.robot, pilot);
    let slot = poses[root].compose(&pair.relative);
    let pre_dock = slot.compose(&Pose::new(-params.pilot.standoff, 0.0, 0.0));
    assert!(
        asked.pose.distance(&pre_dock) < 1e-9,
        "{asked:?} vs {pre_dock:?}"
    );
    // Still where it was: still asked for, still standing.
    let out = c.tick(t, &poses).unwrap();
    assert_eq!(out.report.pairs[0].pilot, Some(PilotStage::Placing));
    assert_eq!(out.commands[pilot], [0.0, 0.0]);
    // Put there by hand (5 mm and 1° off): it drives in along the axis.
    t += DT;
    poses[pilot] = pre_dock.compose(&Pose::new(0.005, 0.0, 0.017));
    let out = c.tick(t, &poses).unwrap();
    assert!(c.placements().is_empty());
    assert_eq!(out.report.pairs[0].pilot, Some(PilotStage::Final));
    assert!(out.commands[pilot][0] > 0.0, "{:?}", out.commands[pilot]);
}

/// mesh:2,2 with pilots pinned front and back in a 2 m arena: the back
/// pilot hangs on the other column's head, which first places itself
/// beside the root. Meanwhile the pilot does not stand: it drives to its
/// waiting pose `wait_standoff` out on its slot's axis, so that its own
/// coarse path is done before the head is in place.
#[test]
fn a_pilot_drives_to_its_waiting_pose_while_its_parent_places_itself() {
    use puzzleswarm::control::PilotStage;
    let start = [
        Pose::new(0.0, 0.0, 0.0),
        Pose::new(-0.6, -0.5, 0.3),
        Pose::new(-0.05, 0.3, -0.4),
        Pose::new(0.05, -0.3, 0.2),
    ];
    let kinds = [
        RobotKind::Pilot,
        RobotKind::Pilot,
        RobotKind::NonPilot,
        RobotKind::NonPilot,
    ];
    let params = ControlParams::default();
    let arena = [[-1.0, -1.0], [1.0, 1.0]];
    let mut c = pilots_front_and_back("mesh:2,2", &kinds, &start, params, arena);
    let root = c.plan().root;
    let pilot = 1 - root;
    let k = c
        .plan()
        .pairs
        .iter()
        .position(|p| p.robots[1] == pilot)
        .unwrap();
    let pair = c.plan().pairs[k].clone();
    let head = pair.robots[0];
    assert_eq!(kinds[head], RobotKind::NonPilot);
    let mut poses = start.to_vec();
    let mut t = 0.0;
    let out = c.tick(t, &poses).unwrap();
    assert_eq!(out.report.pairs[k].phase, PairPhase::Executing);
    assert_ne!(out.commands[head], [0.0, 0.0], "the head places itself");
    assert_ne!(out.commands[pilot], [0.0, 0.0], "the pilot does not stand");
    assert_eq!(out.report.roles[head], Role::Placing { pair: k });
    assert_eq!(out.report.roles[pilot], Role::PilotWaiting { pair: k });
    // Only the pilot moves (plain unicycle): it ends at its waiting pose.
    loop {
        t += DT;
        let out = c.tick(t, &poses).unwrap();
        if out.report.pairs[k].pilot == Some(PilotStage::Waiting) {
            break;
        }
        assert!(t < 60.0, "never reached its waiting pose");
        poses[pilot] = poses[pilot].unicycle_step(out.commands[pilot], DT);
    }
    let root_slot = c.plan().slot_poses[c.plan().robot_slot[root]];
    let slot = poses[root].compose(&root_slot.relative(&c.plan().slot_poses[pair.slots[1]]));
    let e = slot.inverse().compose(&poses[pilot]);
    assert!(
        (e.x.abs() - params.pilot.wait_standoff).abs() < 0.03 && e.y.abs() < 0.02,
        "{e:?} after {t:.1} s"
    );
}

/// line:4 around a root in an inner slot: while robots dock to both its
/// sides, the robot whose pair waits (its parent is not in place yet) is
/// put across one docking pair's corridor (the slot's axis, beyond the slot
/// on the side away from the root). It makes way: straight out, forward or
/// backward, with no turn, and integrated with its own commands it ends
/// clear of the axis.
#[test]
fn an_idle_robot_in_a_docking_corridor_drives_straight_out() {
    let start = line4_start();
    let Line4 {
        mut c,
        root,
        k: executing,
        mover,
        idle,
        roles,
    } = line4_scene();
    assert_eq!(roles[root], Role::InPlace);
    assert_eq!(roles[mover], Role::Docking { pair: executing });
    assert_eq!(roles[idle], Role::Idle);
    let slot = slot_of_mover(&c, &start);
    // out along the slot's axis, away from the root, turned across it
    let away = if slot.relative(&start[root]).x > 0.0 {
        -1.0
    } else {
        1.0
    };
    let mut poses = start.to_vec();
    poses[idle] = slot.compose(&Pose::new(away * 0.07, 0.003, 1.5));
    let mut t = DT;
    let mut moved = false;
    for _ in 0..300 {
        let out = c.tick(t, &poses).unwrap();
        let [v, w] = out.commands[idle];
        if v != 0.0 {
            moved = true;
            assert!(w.abs() < 1e-9, "a turn: {:?}", out.commands[idle]);
            assert_eq!(out.report.roles[idle], Role::MakingWay);
        }
        poses[idle] = poses[idle].unicycle_step(out.commands[idle], DT);
        t += DT;
    }
    assert!(moved, "it never made way");
    let off_axis = slot.relative(&poses[idle]).y.abs();
    assert!(
        off_axis > 0.05,
        "still {off_axis:.3} m from the slot's axis"
    );
}

/// Four non-pilots around a mesh:2,2 whose first tick executes two pairs
/// at once: a robot docking to the root and a column head placing itself
/// (its child standing by).
fn mesh22_start() -> [Pose; 4] {
    [
        Pose::new(0.0, 0.0, 0.0),
        Pose::new(-0.2, 0.2, 0.5),
        Pose::new(0.25, -0.2, 2.0),
        Pose::new(-0.25, -0.25, -1.0),
    ]
}

/// mesh:2,2 of non-pilots: the head of the column that joins beside the
/// root's places itself first, at its staging pose (its slot, turned by
/// `staging_tilt` towards the root's column), while the robot that is to
/// dock to it waits. Integrated as plain unicycles, the head reaches that
/// pose within the placing tolerances; only then does the waiting robot
/// move.
#[test]
fn a_column_head_places_itself_and_its_child_waits() {
    let start = mesh22_start();
    let mut c = controller("mesh:2,2", &start);
    let root = c.plan().root;
    let prm = *c.params();
    let out = c.tick(0.0, &start).unwrap();
    let k = (0..c.plan().pairs.len())
        .find(|&k| {
            let p = &c.plan().pairs[k];
            out.report.pairs[k].phase == PairPhase::Executing && p.robots[0] != root
        })
        .expect("a head places itself");
    let [head, child] = c.plan().pairs[k].robots;
    let staging = out.report.pairs[k].target.expect("its staging pose");
    assert_eq!(out.report.roles[root], Role::InPlace);
    assert_eq!(out.report.roles[head], Role::Placing { pair: k });
    assert_eq!(out.report.roles[child], Role::StandingBy { pair: k });
    let mut poses = start.to_vec();
    let mut t = 0.0;
    let placed_at = loop {
        t += DT;
        assert!(t < 40.0, "the head never counted as placed");
        let out = c.tick(t, &poses).unwrap();
        let target = out.report.pairs[k].target.expect("executing");
        if target.distance(&staging) > 1e-3 {
            break poses[head]; // now the child's slot: the head is placed
        }
        assert_eq!(out.commands[child], [0.0, 0.0], "the child waits");
        for (pose, u) in poses.iter_mut().zip(&out.commands) {
            *pose = pose.unicycle_step(*u, DT);
        }
    };
    let e = staging.relative(&placed_at);
    assert!(
        e.y.abs() < prm.placing.place_distance
            && e.x.abs() < 2.0 * prm.placing.place_distance
            && e.theta.abs() < prm.placing.place_heading,
        "placed {e:?} off its staging pose after {t:.1} s"
    );
    // the goal's slots all share the root's heading; the head's is turned
    let turned = puzzleswarm::geometry::wrap_angle(staging.theta - start[root].theta);
    assert!(
        (turned.abs() - prm.placing.staging_tilt).abs() < 1e-6,
        "turned by {turned} rad, not staging_tilt"
    );
}

/// mesh:2,2 of non-pilots while two pairs execute at once: one robot docks
/// to the root, a column head places itself. The two are put face to
/// face, 5 cm apart, each with its way through the other. With give way,
/// the one further from its target stands (`giving_way`) while the other
/// drives on; integrated as plain unicycles, they never touch. Without
/// it, both drive on, through each other.
#[test]
fn of_two_movers_whose_paths_meet_the_one_further_from_its_target_waits() {
    let start = mesh22_start();
    let run = |give_way: bool| {
        let mut params = ControlParams::default();
        params.give_way.enabled = give_way;
        let mut c = controller_with("mesh:2,2", &start, params);
        let first = c.tick(0.0, &start).unwrap();
        let role = |r: usize| first.report.roles[r];
        let docking = (0..4).find(|&r| matches!(role(r), Role::Docking { .. }));
        let placing = (0..4).find(|&r| matches!(role(r), Role::Placing { .. }));
        let (Some(d), Some(h)) = (docking, placing) else {
            panic!("one docks, one places: {:?}", first.report.roles);
        };
        let to_go = |r: usize, poses: &[Pose]| {
            let k = role(r).pair().unwrap();
            poses[r].distance(&first.report.pairs[k].target.unwrap())
        };
        let mut poses = start.to_vec();
        // face to face about (0.2, -0.4), the head heading 135°
        let dir = 0.75 * std::f64::consts::PI;
        let (cos, sin) = (0.05 * dir.cos(), 0.05 * dir.sin());
        poses[h] = Pose::new(0.2 - cos, -0.4 - sin, dir);
        poses[d] = Pose::new(0.2 + cos, -0.4 + sin, dir - std::f64::consts::PI);
        assert!(to_go(h, &poses) > to_go(d, &poses));
        let side = RobotBody::default().side;
        let mut closest = f64::INFINITY;
        let mut roles = Vec::new();
        for step in 1..=100 {
            let out = c.tick(step as f64 * DT, &poses).unwrap();
            roles.push([out.report.roles[h], out.report.roles[d]]);
            for r in [h, d] {
                poses[r] = poses[r].unicycle_step(out.commands[r], DT);
            }
            closest = closest.min(separation(side, &poses[h], &poses[d]));
        }
        (roles, closest)
    };
    let (with, closest_with) = run(true);
    assert!(
        matches!(with[0], [Role::GivingWay, Role::Docking { .. }]),
        "the head waits, the docking robot goes: {:?}",
        with[0]
    );
    assert!(closest_with > 0.0, "they touched: {closest_with}");
    let (without, closest_without) = run(false);
    assert!(
        without.iter().all(|r| !r.contains(&Role::GivingWay)),
        "{:?}",
        without[0]
    );
    assert!(
        closest_without < 0.0,
        "without it they drive into each other: {closest_without}"
    );
}

/// mesh:2,2 of non-pilots: the robot standing by for its column head
/// stands across the corridor of the robot docking to the root, nose on to
/// the head's face, half a body off (knobs engaged, unplanned). Its shorter
/// way out is forward, into the head. It pulls out of the coupling (a
/// release), and then makes way backward, away from the robot it let go
/// of, not forward into it again: integrated as a plain unicycle once the
/// release starts (held by its knobs before; the others stand still), it
/// never touches the head again and ends clear of the corridor.
#[test]
fn a_robot_that_let_go_makes_way_away_from_what_it_let_go_of() {
    // the head and the robot standing by swapped, so that the robot standing
    // by is the lower index and pulls out itself
    let mut start = mesh22_start();
    start.swap(0, 1);
    let mut c = controller("mesh:2,2", &start);
    let first = c.tick(0.0, &start).unwrap();
    let role = |r: usize| first.report.roles[r];
    let find = |f: &dyn Fn(Role) -> bool| (0..4).find(|&r| f(role(r))).unwrap();
    let docking = find(&|r| matches!(r, Role::Docking { .. }));
    let standing = find(&|r| matches!(r, Role::StandingBy { .. }));
    let head = find(&|r| matches!(r, Role::Placing { .. }));
    let k = role(docking).pair().unwrap();
    let slot = first.report.pairs[k].target.unwrap();
    let root = c.plan().root;
    let away = if slot.relative(&start[root]).x > 0.0 {
        -1.0
    } else {
        1.0
    };
    let mut poses = start.to_vec();
    // across the corridor 7 cm out, 2 cm behind its axis: forward is the
    // shorter way out; the head sits nose on ahead of it, half a body off
    let across = std::f64::consts::FRAC_PI_2;
    poses[standing] = slot.compose(&Pose::new(away * 0.07, 0.02, across));
    poses[head] = poses[standing].compose(&Pose::new(0.05, 0.025, 0.0));
    let side = RobotBody::default().side;
    let (mut pulling, mut apart) = (false, false);
    let mut closest_after = f64::INFINITY;
    for step in 1..=400 {
        let out = c.tick(step as f64 * DT, &poses).unwrap();
        let releasing = out.report.roles[standing] == (Role::Releasing { from: head });
        pulling |= releasing;
        apart |= pulling && !releasing;
        if pulling {
            poses[standing] = poses[standing].unicycle_step(out.commands[standing], DT);
        }
        if apart {
            closest_after = closest_after.min(separation(side, &poses[standing], &poses[head]));
        }
    }
    assert!(pulling, "no release");
    assert!(apart, "the release never ended");
    assert!(
        closest_after > 0.005,
        "back into the robot it let go of: {closest_after:.4} m"
    );
    let off_axis = slot.relative(&poses[standing]).y.abs();
    assert!(
        off_axis > 0.05,
        "still {off_axis:.3} m from the slot's axis"
    );
}

/// mesh:3,3 with pilots front and back, every other robot at its slot:
/// the back pilot docks nose to tail into the last slot, beside a robot
/// of the other column that ends half way along that slot. On the axis
/// itself, its leading corner met that robot's rear corner and pushed the
/// whole assembly (the randomized bench, mesh:3,3/2 seed 29: 15 s, and a
/// hard collision). Its last stretch now runs one placing tolerance
/// (`place_distance`) off the axis, away from the neighbour: integrated
/// as a plain unicycle from its pre-dock pose, it stays clear of the
/// neighbour while its nose passes the neighbour's end, and ends at its
/// slot within that tolerance. With a tolerance of 1 µm it touches the
/// neighbour on the way.
#[test]
fn a_pilot_docking_beside_a_neighbour_keeps_clear_of_its_corner() {
    use puzzleswarm::control::PilotStage;
    let arena = [[-1.0, -1.0], [1.0, 1.0]];
    let mut kinds = vec![RobotKind::NonPilot; 6];
    kinds[0] = RobotKind::Pilot;
    kinds[5] = RobotKind::Pilot;
    let rough: Vec<Pose> = (0..6)
        .map(|i| Pose::new(0.2 * i as f64 - 0.5, 0.4, 0.0))
        .collect();
    let probe = pilots_front_and_back("mesh:3,3", &kinds, &rough, ControlParams::default(), arena);
    let plan = probe.plan().clone();
    let slot_of = |r: usize| plan.slot_poses[plan.robot_slot[r]];
    // the pilot that docks by itself, and its pair
    let k = (0..plan.pairs.len())
        .find(|&k| kinds[plan.pairs[k].robots[1]] == RobotKind::Pilot)
        .expect("a pilot docks");
    let [parent, pilot] = plan.pairs[k].robots;
    let side = RobotBody::default().side;
    let slot = slot_of(pilot);
    let neighbour = (0..6)
        .find(|&r| {
            r != pilot
                && r != parent
                && puzzleswarm::geometry::side_on(side, &slot, &slot_of(r)).is_some()
        })
        .expect("a side neighbour");
    let half_along = slot.relative(&slot_of(neighbour)).x.abs();
    let towards = slot.relative(&slot_of(neighbour)).y.signum();
    assert!((half_along - 0.5 * side).abs() < 1e-9, "{half_along}");
    let run = |tolerance: f64| {
        let mut params = ControlParams::default();
        params.placing.place_distance = tolerance;
        let mut start: Vec<Pose> = (0..6).map(slot_of).collect();
        // on the slot's axis, a stand-off out, away from its parent
        let out = if slot.relative(&slot_of(parent)).x > 0.0 {
            -params.pilot.standoff
        } else {
            params.pilot.standoff
        };
        start[pilot] = slot.compose(&Pose::new(out, 0.0, 0.0));
        let mut c = pilots_front_and_back("mesh:3,3", &kinds, &start, params, arena);
        assert_eq!(c.plan().robot_slot, plan.robot_slot);
        let mut poses = start.clone();
        let mut away_at_corner = None;
        let mut finals = 0;
        for step in 0..3000 {
            let out = c.tick(step as f64 * DT, &poses).unwrap();
            if out.report.pairs[k].phase == PairPhase::Connected {
                break;
            }
            finals += usize::from(out.report.pairs[k].pilot == Some(PilotStage::Final));
            poses[pilot] = poses[pilot].unicycle_step(out.commands[pilot], DT);
            // how far across, away from the neighbour, when its nose
            // reaches the neighbour's end
            let e = slot.relative(&poses[pilot]);
            if e.x.abs() <= 0.5 * side && away_at_corner.is_none() {
                away_at_corner = Some(-towards * e.y);
            }
            if e.x.abs() < 0.001 {
                break;
            }
        }
        let away = away_at_corner.expect("the nose reached the neighbour's end");
        (away, finals, slot.relative(&poses[pilot]))
    };
    let tolerance = ControlParams::default().placing.place_distance;
    let (clear, finals, end) = run(tolerance);
    assert!(finals > 0, "the pilot's last stretch never ran");
    assert!(
        clear > 0.5 * tolerance,
        "{clear:.5} m off the neighbour's face line"
    );
    assert!(
        end.x.abs() < 0.002 && end.y.abs() < 1.5 * tolerance,
        "ended {end:?} off its slot"
    );
    let (touching, _, _) = run(1e-6);
    assert!(
        touching < 0.1 * tolerance,
        "with a tolerance of 1 µm: {touching:.5} m"
    );
}

/// mesh:2,2 from `mesh22_start`, ticked once: the controller, the pair a
/// column head places itself for, and that head.
fn mesh22_head() -> (ConfigurationController, usize, usize) {
    let start = mesh22_start();
    let mut c = controller("mesh:2,2", &start);
    let root = c.plan().root;
    let first = c.tick(0.0, &start).unwrap();
    let k = (0..c.plan().pairs.len())
        .find(|&k| {
            first.report.pairs[k].phase == PairPhase::Executing
                && c.plan().pairs[k].robots[0] != root
        })
        .expect("a head places itself");
    let head = c.plan().pairs[k].robots[0];
    (c, k, head)
}

/// How far (m) a head at `e` in the frame of its staging pose `target`
/// stands across that pose's axis, positive away from the partner it
/// joins beside.
fn away_from_partner(head: usize, e: &Pose, target: &Pose, poses: &[Pose]) -> f64 {
    let side = RobotBody::default().side;
    let partner = (0..poses.len())
        .filter(|&r| r != head)
        .find_map(|r| puzzleswarm::geometry::side_on(side, target, &poses[r]))
        .expect("the staging pose is beside its partner");
    -partner.sign() * e.y
}

/// mesh:2,2 of non-pilots: a column head placing itself comes in from
/// an end of its staging pose's axis whose insert already stalled one
/// placing tolerance off the axis, away from the partner it joins beside
/// (on the randomized bench, on the axis its leading corner met the
/// partner's and stalled, and the other end led it past every face of
/// the partner's column). Inserts are held where they stand to make them
/// stall. Integrated as a plain unicycle: an insert that did not stall
/// ends on the axis; the second try comes from the other end, on the axis;
/// the third, from the first end again, ends off the axis away from the
/// partner.
#[test]
fn a_head_comes_in_off_the_face_from_an_end_that_stalled() {
    use puzzleswarm::control::align::ApproachPhase;
    let start = mesh22_start();
    let side = RobotBody::default().side;
    let tolerance = ControlParams::default().placing.place_distance;
    let run = |stalls: usize| {
        let (mut c, k, head) = mesh22_head();
        let mut poses = start.to_vec();
        let mut inserts = 0;
        let mut previous = None;
        // the head in its staging pose's frame, and that pose, in its last insert
        let mut last: Option<(Pose, Pose)> = None;
        let mut end: Option<(Pose, Pose)> = None;
        for step in 1..6000 {
            let out = c.tick(step as f64 * DT, &poses).unwrap();
            if out.report.roles[head] != (Role::Placing { pair: k }) {
                break; // placed: the pair now docks the child
            }
            let report = &out.report.pairs[k];
            let phase = report.approach;
            let insert = phase == Some(ApproachPhase::Insert);
            if insert && previous != phase {
                inserts += 1;
            }
            previous = phase;
            let held = inserts <= stalls && insert;
            if !held {
                poses[head] = poses[head].unicycle_step(out.commands[head], DT);
            }
            // where its knobs would meet the partner's face centre to face
            // centre: half a body or more before its slot
            if let (true, Some(target)) = (insert, report.target) {
                let e = target.relative(&poses[head]);
                if e.x.abs() >= 0.5 * side {
                    last = Some((e, target));
                }
                end = Some((e, target));
            }
        }
        let (e, target) = last.expect("an insert");
        let (at_slot, slot) = end.expect("an insert");
        (
            inserts,
            away_from_partner(head, &e, &target, &poses),
            away_from_partner(head, &at_slot, &slot, &poses),
        )
    };
    let (once, on_axis, _) = run(0);
    assert_eq!(once, 1, "one insert places the head");
    assert!(on_axis.abs() < 0.2 * tolerance, "{on_axis:.5} m off");
    // the second try comes from the other end, which has not failed yet
    let (_, other_end, _) = run(1);
    assert!(other_end.abs() < 0.2 * tolerance, "{other_end:.5} m off");
    let (thrice, away, at_slot) = run(2);
    assert!(thrice >= 3, "a stalled insert never gave up");
    assert!(away > 0.3 * tolerance, "{away:.5} m away from the partner");
    // and turns onto the axis over the last quarter body
    assert!(
        at_slot < away - 0.05 * tolerance,
        "{at_slot:.5} m off at its slot"
    );
}

/// mesh:2,2 of non-pilots: a column head whose inserts from both ends of
/// its staging pose's axis ended latched half a body short of its slot
/// (its knobs caught the partner's on the way along its face; held there
/// until released) comes in on its third insert further off the face
/// than one placing tolerance: each unplanned coupling doubles the
/// approach's share of its off-face aim, as for the docking side
/// clearance, up to twice.
#[test]
fn a_head_that_latched_short_of_its_slot_comes_in_further_off_the_face() {
    use puzzleswarm::control::align::ApproachPhase;
    let start = mesh22_start();
    let side = RobotBody::default().side;
    let tolerance = ControlParams::default().placing.place_distance;
    let (mut c, k, head) = mesh22_head();
    let mut poses = start.to_vec();
    let (mut inserts, mut releases) = (0, 0);
    let mut previous = None;
    let mut latched: Option<Pose> = None;
    // the head in its staging pose's frame, and that pose, in the third insert
    let mut third: Option<(Pose, Pose)> = None;
    for step in 1..12000 {
        let out = c.tick(step as f64 * DT, &poses).unwrap();
        let role = out.report.roles[head];
        if matches!(role, Role::Releasing { .. }) {
            if latched.take().is_some() {
                releases += 1;
            }
        } else if role != (Role::Placing { pair: k }) || inserts > 3 {
            break;
        }
        let report = &out.report.pairs[k];
        let phase = report.approach;
        let insert = phase == Some(ApproachPhase::Insert);
        if insert && previous != phase {
            inserts += 1;
            if inserts <= 2 {
                // flush beside the partner, face centre to face centre
                let target = report.target.expect("a staging pose");
                let partner = (0..4)
                    .filter(|&r| r != head)
                    .min_by(|&a, &b| {
                        let d = |r: usize| target.distance(&poses[r]);
                        d(a).total_cmp(&d(b))
                    })
                    .expect("a partner");
                let towards = target.relative(&poses[partner]).x.signum();
                latched = Some(target.compose(&Pose::new(towards * 0.5 * side, 0.0, 0.0)));
            }
        }
        previous = phase;
        match latched {
            Some(p) => poses[head] = p,
            None => poses[head] = poses[head].unicycle_step(out.commands[head], DT),
        }
        if let (true, 3, Some(target)) = (insert, inserts, report.target) {
            let e = target.relative(&poses[head]);
            if e.x.abs() >= 0.5 * side {
                third = Some((e, target));
            }
        }
    }
    assert_eq!(releases, 2, "both latches released");
    let (e, target) = third.expect("a third insert");
    let away = away_from_partner(head, &e, &target, &poses);
    assert!(away > 1.5 * tolerance, "{away:.5} m away from the partner");
}

/// line:4: an idle robot stands in the corridor of the robot docking to
/// the root, along its axis, half a body to the side, facing out: it makes
/// way forward, out past the corridor's end. The docking robot, 1 cm short
/// of its pre-dock pose on that way out (nearer its target than the idle
/// robot is to its way out, so giving way alone would stop the idle robot
/// and let it drive in), waits braked instead (on the randomized bench the
/// two latched nose to tail, half a body off, and the idle robot was
/// pulled back and forth between it and the root: seed 27, every line
/// case). Off that way, it drives on.
#[test]
fn a_docking_robot_on_an_idle_robots_way_out_waits() {
    let start = line4_start();
    let side = RobotBody::default().side;
    let run = |mover_off_the_way: f64| {
        let Line4 {
            mut c,
            root,
            mover,
            idle,
            ..
        } = line4_scene();
        let slot = slot_of_mover(&c, &start);
        // out along the slot's axis, away from the root
        let out = -slot.relative(&start[root]).x.signum();
        let facing_out = if out > 0.0 { 0.0 } else { std::f64::consts::PI };
        let mut poses = start.to_vec();
        poses[idle] = slot.compose(&Pose::new(out * 0.03, 0.5 * side, facing_out));
        poses[mover] = slot.compose(&Pose::new(
            out * 0.11,
            mover_off_the_way,
            facing_out + std::f64::consts::PI,
        ));
        let out = c.tick(DT, &poses).unwrap();
        assert_eq!(out.report.roles[idle], Role::MakingWay);
        assert!(out.commands[idle][0] > 0.0, "it makes way forward, out");
        out.commands[mover]
    };
    let [v, w] = run(0.0);
    assert!(v == 0.0 && w == 0.0, "on the way out it drove: {v} {w}");
    let [v, w] = run(0.3);
    assert!(v != 0.0 || w != 0.0, "off the way out it waited");
}
