//! Closed loop in plain kinematics: the controller's (v, ω) integrated as a
//! unicycle (paper Eq. 1) inside the test, no simulator.

use puzzleswarm::control::{ConfigurationController, ControlParams, PairPhase};
use puzzleswarm::geometry::{wrap_angle, Pose};
use puzzleswarm::robot::RobotKind;

#[path = "support/controller.rs"]
mod support;
use support::controller;

const DT: f64 = 0.01;

struct Run {
    poses: Vec<Pose>,
    formed_at: Option<f64>,
    controller: ConfigurationController,
    max_violations: usize,
}

fn run(spec: &str, kinds: &[RobotKind], start: Vec<Pose>, limit_s: f64) -> Run {
    // Plain kinematics has no knobs: nothing latches on the way, and
    // nothing takes up the last millimetres across the axis as the knobs
    // do. Grazing a neighbour's face (`graze_speed`) and keeping clear of
    // it (`neighbour_clearance`) rely on them for that: here they leave
    // mesh:2,2's last robot millimetres off, never flush, retrying for good.
    // Nor does anything pull a pair flush as latching knobs do, so a pair
    // counts as connected within the looser 3 mm and 0.04 rad here.
    let mut params = ControlParams::default();
    params.docking.graze = false;
    params.docking.neighbour_clearance = 0.0;
    params.coupling.connect_distance = 0.003;
    params.coupling.connect_heading = 0.04;
    let mut c = controller(spec, kinds, &start, params);
    let mut poses = start;
    let mut t = 0.0;
    let mut formed_at = None;
    let mut max_violations = 0;
    while t < limit_s {
        let out = c.tick(t, &poses).unwrap();
        assert!(
            out.report.qp_status.is_usable(),
            "QP {:?} at t={t}",
            out.report.qp_status
        );
        if out.report.formed {
            formed_at = Some(t);
            break;
        }
        max_violations = max_violations.max(out.report.maintained_violations);
        poses = poses
            .iter()
            .zip(&out.commands)
            .map(|(p, u)| p.unicycle_step(*u, DT))
            .collect();
        t += DT;
    }
    Run {
        poses,
        formed_at,
        controller: c,
        max_violations,
    }
}

/// Relative poses of the final shape match the goal's, up to SE(2).
fn assert_shape(run: &Run, tol_m: f64) {
    let plan = run.controller.plan();
    for pair in &plan.pairs {
        let [a, b] = pair.robots;
        let rel = run.poses[a].relative(&run.poses[b]);
        let want = pair.relative;
        assert!(
            (rel.x - want.x).abs() < tol_m && (rel.y - want.y).abs() < tol_m,
            "pair {a}-{b}: {rel:?} vs {want:?}"
        );
        assert!(wrap_angle(rel.theta - want.theta).abs() < 0.05);
    }
}

#[test]
fn two_robots_align_one_pair_from_an_unaligned_start() {
    let start = vec![Pose::new(0.0, 0.0, 0.4), Pose::new(-0.2, 0.12, -0.9)];
    let r = run("line:2", &[RobotKind::NonPilot; 2], start, 60.0);
    let t = r.formed_at.expect("the pair never connected");
    assert!(t > 0.5, "formed suspiciously fast: {t}");
    let pair = &r.controller.plan().pairs[0];
    let [a, b] = pair.robots;
    let ca = r.poses[a].transform_point(pair.point_offsets[0]);
    let cb = r.poses[b].transform_point(pair.point_offsets[1]);
    let d = (ca[0] - cb[0]).hypot(ca[1] - cb[1]);
    assert!(
        d < ControlParams::default().coupling.connect_distance,
        "contact error {d}"
    );
    assert_eq!(r.controller.phases(), &[PairPhase::Connected]);
}

#[test]
fn the_root_robot_never_moves_while_its_partner_docks() {
    let start = vec![Pose::new(0.0, 0.0, 0.4), Pose::new(0.15, -0.1, 2.0)];
    let r = run("line:2", &[RobotKind::NonPilot; 2], start.clone(), 60.0);
    assert!(r.formed_at.is_some());
    let root = r.controller.plan().root;
    let moved = r.poses[root].distance(&start[root]);
    assert!(moved < 1e-12, "root moved {moved} m");
}

#[test]
fn mesh_2x2_forms_all_three_tree_pairs() {
    let start = vec![
        Pose::new(0.05, 0.1, 0.3),
        Pose::new(-0.15, 0.05, 1.2),
        Pose::new(0.1, -0.12, -0.7),
        Pose::new(-0.1, -0.15, 2.4),
    ];
    let r = run("mesh:2,2", &[RobotKind::NonPilot; 4], start, 120.0);
    assert!(
        r.formed_at.is_some(),
        "phases at the end: {:?}",
        r.controller.phases()
    );
    assert_eq!(r.controller.plan().pairs.len(), 3);
    assert_shape(&r, 0.004);
    assert_eq!(r.max_violations, 0);
}

#[test]
fn mesh_2x2_with_a_pilot_forms_and_the_pilot_waits_until_coupled() {
    let start = vec![
        Pose::new(0.0, 0.0, 0.2),
        Pose::new(-0.18, 0.1, -1.0),
        Pose::new(0.15, -0.1, 2.0),
        Pose::new(-0.1, -0.2, 0.6),
    ];
    let mut kinds = [RobotKind::NonPilot; 4];
    kinds[0] = RobotKind::Pilot;
    let r = run("mesh:2,2", &kinds, start, 120.0);
    assert!(
        r.formed_at.is_some(),
        "phases at the end: {:?}",
        r.controller.phases()
    );
    assert_eq!(r.controller.plan().root, 0);
    assert_shape(&r, 0.004);
}

/// Two robots that should couple nose to tail stand side by side, touching
/// and aligned, as engaged knobs would hold them: an unplanned coupling.
/// After `release_after` the driven one pulls straight out
/// (`control::release`), and with releasing off nothing of the kind happens.
#[test]
fn a_side_by_side_touch_that_the_goal_does_not_want_is_pulled_apart() {
    let start = vec![Pose::new(0.0, 0.0, 0.0), Pose::new(0.0, 0.05, 0.0)];
    let kinds = [RobotKind::NonPilot; 2];
    let mut c = controller("line:2", &kinds, &start, ControlParams::default());
    let first = c.tick(0.0, &start).unwrap();
    assert!(first.report.released.is_empty(), "not before release_after");
    let out = c.tick(0.4, &start).unwrap();
    assert_eq!(out.report.released.len(), 1, "{:?}", out.report);
    let [driven, other] = out.report.released[0];
    assert_ne!(driven, other);
    let u = out.commands[driven];
    assert!(
        u[0].abs() > 0.03 && u[1].abs() < 1e-6,
        "a straight pull: {u:?}"
    );
    assert_eq!(c.releases, 1);

    let mut off_params = ControlParams::default();
    off_params.release.enabled = false;
    let mut off = controller("line:2", &kinds, &start, off_params);
    off.tick(0.0, &start).unwrap();
    assert!(off.tick(0.4, &start).unwrap().report.released.is_empty());
}

/// Two movers of different pairs touch side by side, unplanned, both driven:
/// only one of them pulls out and the other holds still meanwhile (when both
/// pulled out, their coupled pair moved as one and never came apart).
#[test]
fn of_two_driven_robots_touching_unplanned_one_pulls_out_and_the_other_holds() {
    // robots 1 and 3 touch nose to face, turned by 90° (knobs engage so, no
    // goal slots relate so); the plan runs a pair for each of them at once:
    // 1 docks to the root (2), 3 places itself beside the root as the
    // other column's head
    let one = Pose::new(6.0 * 0.05, -4.0 * 0.05, 0.3);
    let three = one.compose(&Pose::new(0.05, 0.0, std::f64::consts::FRAC_PI_2));
    let start = vec![
        Pose::new(0.0, 0.0, 0.0),
        one,
        Pose::new(0.3, -0.4, 2.0),
        three,
    ];
    let kinds = [RobotKind::NonPilot; 4];
    // giving way would stop one of them before the release has to choose
    let mut params = ControlParams::default();
    params.give_way.enabled = false;
    let mut c = controller("mesh:2,2", &kinds, &start, params);
    // (with a pilot as the root, the head's partner is the root's column
    // mate, which the head now waits for: only one robot would be driven)
    let roles: Vec<[usize; 2]> = c.plan().pairs.iter().map(|p| p.robots).collect();
    assert_eq!(roles, [[2, 1], [3, 0], [2, 3]]);
    let first = c.tick(0.0, &start).unwrap();
    assert!(
        first.commands[1] != [0.0, 0.0] && first.commands[3] != [0.0, 0.0],
        "both driven: {:?} {:?}",
        first.commands,
        c.plan().pairs
    );
    let out = c.tick(0.4, &start).unwrap();
    assert_eq!(out.report.released.len(), 1, "{:?}", out.report);
    let [driven, other] = out.report.released[0];
    assert_eq!([driven.min(other), driven.max(other)], [1, 3]);
    assert!(out.commands[driven][0].abs() > 0.03, "{:?}", out.commands);
    assert_eq!(out.commands[other], [0.0, 0.0], "the other side holds");
    // while the release lasts, no second one starts and the other still holds
    let again = c.tick(0.5, &start).unwrap();
    assert!(again.report.released.is_empty(), "{:?}", again.report);
    assert_eq!(again.commands[other], [0.0, 0.0]);
    assert!(again.commands[driven][0].abs() > 0.03);
    assert_eq!(c.releases, 1);
}

/// A column head standing straight in its slot beside the root's assembly
/// (as latched knobs leave it) is placed: it stops and its column's next
/// robot starts docking, although its placement pose is tilted by
/// `staging_tilt`.
#[test]
fn a_column_head_standing_straight_in_its_slot_is_placed() {
    // mesh:2,2 slots: (0, 0), (−L, 0) | (L/2, L), (−L/2, L); the head is
    // 1.5 mm short of its slot along its axis: placed (within 2 mm)
    let start = vec![
        Pose::new(0.0, 0.0, 0.0),
        Pose::new(-0.05, 0.0, 0.0),
        Pose::new(0.025 - 0.0015, 0.05, 0.0),
        Pose::new(-0.3, 0.3, 1.0),
    ];
    let mut kinds = [RobotKind::NonPilot; 4];
    kinds[0] = RobotKind::Pilot;
    let mut c = controller("mesh:2,2", &kinds, &start, ControlParams::default());
    assert!(ControlParams::default().placing.staging_tilt > 0.02);
    let head_pair = c
        .plan()
        .pairs
        .iter()
        .position(|p| p.robots == [2, 3])
        .expect("robot 2 heads the column robot 3 docks to");
    c.tick(0.0, &start).unwrap(); // starts the column's pair
    let out = c.tick(0.01, &start).unwrap();
    // within 3 mm its pair with the root counts as coupled too, and Alg. 3
    // holds it there: at most a creep, not its placing approach
    assert!(
        out.commands[2][0].abs() < 0.005 && out.commands[2][1].abs() < 0.05,
        "the head stays: {:?} {:?}",
        out.commands[2],
        out.report
    );
    assert_ne!(out.commands[3], [0.0, 0.0], "its column's next robot docks");
    assert_eq!(c.phases()[head_pair], PairPhase::Executing);
}

/// A column head that backs into its slot beside the root's assembly turns
/// its placement pose the other way from one that drives in: travelling
/// tail first, its tail must lead the press into the neighbour's side.
#[test]
fn a_head_backing_into_its_slot_leads_with_its_tail_into_the_neighbour() {
    // mesh:2,2 slots: (0, 0), (−L, 0) | (L/2, L), (−L/2, L). The head (2)
    // starts 8 cm in front of its slot on its axis, so it backs in; the
    // root (0) is on its right (−y).
    let start = vec![
        Pose::new(0.0, 0.0, 0.0),
        Pose::new(-0.052, 0.0, 0.0),
        Pose::new(0.025 + 0.08, 0.05, 0.0),
        Pose::new(-0.3, 0.3, 1.0),
    ];
    let mut kinds = [RobotKind::NonPilot; 4];
    kinds[0] = RobotKind::Pilot;
    let tilt = ControlParams::default().placing.staging_tilt;
    assert!(tilt > 0.02);
    let mut c = controller("mesh:2,2", &kinds, &start, ControlParams::default());
    let mut poses = start;
    let mut backed = false;
    let mut placed_at = None;
    for k in 0..1000 {
        let out = c.tick(k as f64 * DT, &poses).unwrap();
        backed |= out.commands[2][0] < 0.0;
        if backed && out.commands[2] == [0.0, 0.0] {
            placed_at = Some(poses[2]);
            break;
        }
        poses = poses
            .iter()
            .zip(&out.commands)
            .map(|(p, u)| p.unicycle_step(*u, DT))
            .collect();
    }
    let head = placed_at.expect("the head backed in and stopped in place");
    // backing up it moves along −(cos θ, sin θ): towards −y for θ > 0
    assert!(
        (head.theta - tilt).abs() < 0.015,
        "turned {:.3} rad, not {tilt} towards its tail-first press",
        head.theta
    );
    assert!(
        (head.y - 0.05).abs() < 0.002 && (head.x - 0.025).abs() < 0.004,
        "{head:?}"
    );
}

/// A child standing by for its column head to place itself is not idle,
/// but it is as much in the way: standing in the corridor the head comes
/// in along, it drives out of it (`control::make_way`) rather than wait to
/// be pushed and latched to (mesh:2,2 with a pilot, seed 27, traced).
#[test]
fn a_child_standing_by_in_a_corridor_makes_way() {
    let l = 0.05;
    let start = vec![
        Pose::new(0.0, 0.0, 0.0),
        Pose::new(-l, 0.0, 0.0),
        Pose::new(-0.13, -0.06, std::f64::consts::FRAC_PI_2),
        Pose::new(-0.3, -0.1, 0.0),
    ];
    let mut kinds = [RobotKind::NonPilot; 4];
    kinds[0] = RobotKind::Pilot;
    let mut c = controller("mesh:2,2", &kinds, &start, ControlParams::default());
    let roles: Vec<[usize; 2]> = c.plan().pairs.iter().map(|p| p.robots).collect();
    // 1 is docked to the root already; 3 heads the other column beside 1
    // and 2 docks to it once it is in place
    assert_eq!(roles, [[3, 2], [0, 1], [1, 3]], "{:?}", c.plan());
    let mut out = c.tick(0.0, &start).unwrap();
    for k in 1..5 {
        out = c.tick(0.01 * k as f64, &start).unwrap();
    }
    assert_eq!(c.phases()[1], PairPhase::Connected);
    assert_eq!(
        c.phases()[0],
        PairPhase::Executing,
        "the head places itself"
    );
    assert!(out.commands[3] != [0.0, 0.0]);
    assert!(
        out.commands[2][0].abs() > 0.03,
        "the child in the head's way drives out: {:?}",
        out.commands
    );
}
