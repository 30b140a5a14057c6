//! Tests of `control::align`.

use super::*;
use nalgebra::Matrix3x2;

/// J⁺ in closed form equals the Moore–Penrose pseudo-inverse of Eq. 1's J.
#[test]
fn closed_form_pinv_matches_svd() {
    for k in 0..24 {
        let theta = -3.0 + 0.26 * k as f64;
        let j = Matrix3x2::new(theta.cos(), 0.0, theta.sin(), 0.0, 0.0, 1.0);
        let pinv = j.pseudo_inverse(1e-12).unwrap();
        let d = nalgebra::Vector3::new(0.3, -0.7, 0.2);
        let u = pinv * d;
        let ours = jacobian_pinv(theta, [d[0], d[1], d[2]]);
        assert!((u[0] - ours[0]).abs() < 1e-12 && (u[1] - ours[1]).abs() < 1e-12);
    }
}

fn gains() -> AlignGains {
    AlignGains {
        k_rho: 1.0,
        k_alpha: 3.0,
        k_beta: -1.0,
    }
}

/// A target near ±π/2 off the heading, jittering across it: Eq. 2's
/// wrap flips between driving and backing up, and ω flips sign with it;
/// keeping the way, the robot turns one way throughout, and it does
/// switch once the target is well behind it.
#[test]
fn a_target_abeam_does_not_flip_the_way_of_travel() {
    let target = Pose::new(0.0, 0.1, 0.0);
    let jitter = [0.01, -0.01, 0.02, -0.02, 0.005];
    let robots: Vec<Pose> = jitter.iter().map(|&j| Pose::new(0.0, 0.0, j)).collect();
    let plain: Vec<f64> = robots
        .iter()
        .map(|r| align_to_pose(r, &target, &gains())[1].signum())
        .collect();
    assert!(plain.contains(&1.0) && plain.contains(&-1.0), "{plain:?}");
    let mut way = Way::Forward;
    let kept: Vec<f64> = robots
        .iter()
        .map(|r| align_keeping_way(r, &target, &gains(), &mut way)[1].signum())
        .collect();
    assert!(kept.iter().all(|&w| w == kept[0]), "{kept:?}");
    assert_eq!(way, Way::Forward);
    // well behind (π/2 + 0.3 rad off the heading): it backs up
    let u = align_keeping_way(&Pose::new(0.0, 0.0, -0.3), &target, &gains(), &mut way);
    assert_eq!(way, Way::Backward);
    assert!(u[0] < 0.0, "{u:?}");
}

#[test]
fn a_carrot_straight_behind_keeps_the_turn_it_started() {
    // driving forward from the origin, facing +x; the carrot straight
    // behind, a millimetre to either side as the mocap's noise puts it
    let robot = Pose::new(0.0, 0.0, 0.0);
    let (left, right) = ([-0.05, 0.001], [-0.05, -0.001]);
    let mut turn = None;
    let first = pursuit(&robot, left, Way::Forward, 0.05, 0.03, &mut turn);
    assert!(first[1] > 0.0, "turns towards the carrot's side: {first:?}");
    let kept = pursuit(&robot, right, Way::Forward, 0.05, 0.03, &mut turn);
    assert_eq!(kept, first, "the same turn while the carrot stays behind");
    let fresh = pure_pursuit(&robot, right, Way::Forward, 0.05, 0.03);
    assert!(fresh[1] < 0.0, "without the memory it flips: {fresh:?}");
    // once the carrot is ahead, the memory goes
    let ahead = pursuit(&robot, [0.05, -0.001], Way::Forward, 0.05, 0.03, &mut turn);
    assert!(ahead[1] < 0.0 && turn.is_none(), "{ahead:?} {turn:?}");
    let again = pursuit(&robot, right, Way::Forward, 0.05, 0.03, &mut turn);
    assert!(again[1] < 0.0, "{again:?}");
}

#[test]
fn backs_up_to_a_target_behind() {
    let robot = Pose::new(0.0, 0.0, 0.0);
    let target = Pose::new(-0.1, 0.0, 0.0);
    let u = align_to_pose(&robot, &target, &gains());
    assert!(u[0] < 0.0);
    assert!(u[1].abs() < 1e-12);
}

#[test]
fn no_bias_on_the_target_axis_and_oversteer_beside_it() {
    let target = Pose::new(0.0, 0.0, 0.0);
    let behind = Pose::new(-0.2, 0.0, 0.0);
    assert!(theta_bias(&behind, &target, &gains()).abs() < 1e-12);
    // target ahead-left, target heading 0: the direction is left of the
    // heading, so the robot over-steers further left first.
    let right_of_line = Pose::new(-0.2, -0.05, 0.0);
    let b = theta_bias(&right_of_line, &target, &gains());
    assert!(b > 0.0, "{b}");
}

fn approach_gains() -> ControlParams {
    let mut g = ControlParams::default();
    g.align.k_rho = 1.0;
    g.align.k_alpha = 3.0;
    g.align.k_beta = -1.0;
    g.docking.settle_ticks = 50;
    g
}

/// Plain unicycle integration inside the feasibility region: the
/// approach ends at the target pose, heading included.
#[test]
fn approach_reaches_the_pose_inside_the_region() {
    use crate::robot::{FeasibilityRegion, RobotKind};
    let region = FeasibilityRegion::for_kind(RobotKind::NonPilot);
    let target = Pose::new(0.0, 0.0, 0.3);
    for start in [
        Pose::new(-0.3, 0.1, 0.5),
        Pose::new(-0.2, -0.15, -1.0),
        Pose::new(0.2, 0.1, 0.0),
        Pose::new(-0.1, 0.2, 2.5),
        Pose::new(-0.05, 0.001, 0.31),
    ] {
        let mut p = start;
        let mut a = Approach::new(End::Behind);
        let dt = 0.01;
        for _ in 0..6000 {
            // what the controller's completion check would do
            if p.distance(&target) < 1e-3 && wrap_angle(p.theta - target.theta).abs() < 0.02 {
                break;
            }
            let u = a.command(&p, &target, true, 0.0, &approach_gains());
            // crude projection into the forward/backward half of the region
            let s = if u[0] < 0.0 { -1.0 } else { 1.0 };
            let v = u[0].clamp(-region.b_v, region.b_v);
            let wmax = (region.slope_start() * v.abs())
                .min(region.slope_end() * (region.b_v - v.abs()))
                .min(region.omega_max);
            let w = u[1].clamp(-wmax, wmax);
            assert!(region.contains(s, 1.0, v, w, 1e-9));
            p = p.unicycle_step([v, w], dt);
        }
        assert!(p.distance(&target) < 1e-3, "{start:?} -> {p:?} {a:?}");
        assert!(
            wrap_angle(p.theta - target.theta).abs() < 0.02,
            "{start:?} -> {p:?}"
        );
    }
}

/// Plain unicycle integration: the law reaches the pose from the side.
#[test]
fn converges_to_the_target_pose() {
    let target = Pose::new(0.0, 0.0, 0.0);
    for start in [
        Pose::new(-0.3, 0.1, 0.5),
        Pose::new(-0.2, -0.15, -1.0),
        Pose::new(0.2, 0.1, 0.0),
        Pose::new(-0.1, 0.2, 2.5),
    ] {
        let mut p = start;
        let dt = 0.01;
        for _ in 0..3000 {
            let u = align_to_pose(&p, &target, &gains());
            let v = u[0].clamp(-0.2, 0.2);
            let w = u[1].clamp(-1.5, 1.5);
            p = p.unicycle_step([v, w], dt);
        }
        assert!(p.distance(&target) < 2e-3, "{start:?} -> {p:?}");
        assert!(wrap_half(p.theta).abs() < 0.05, "{start:?} -> {p:?}");
    }
}

/// An insert held short of its target (its nose on a tail at an angle
/// the knobs cannot take) makes no progress: after `settle_ticks` it
/// backs out and tries again, as it does sitting at the target.
#[test]
fn a_blocked_insert_backs_out_and_retries() {
    let g = approach_gains();
    let target = Pose::new(0.0, 0.0, 0.0);
    let blocked = Pose::new(-0.003, 0.003, -0.13); // 3 mm short, 7.5°
    let mut a = Approach::new(End::Behind);
    // at the pre-dock pose: onto the axis, then inserting
    let predock = Pose::new(-g.docking.predock_distance, 0.0, 0.0);
    a.command(&predock, &target, true, 0.04, &g);
    a.command(&predock, &target, true, 0.04, &g);
    assert_eq!(a.phase, ApproachPhase::Insert, "{a:?}");
    // arriving there is progress; then settle_ticks + 1 without any
    for _ in 0..g.docking.settle_ticks + 2 {
        a.command(&blocked, &target, true, 0.04, &g);
    }
    assert_eq!(a.phase, ApproachPhase::FarField, "{a:?}");
    assert_eq!(a.retries, 1);
    assert_eq!(a.failed, [1, 0], "the stall counts against its side");
    assert_eq!(a.aim_scale, 0.5, "and halves the lateral aim");
    a.set_lateral_aim(0.003, 0.0);
    assert!((a.lateral_aim - 0.0015).abs() < 1e-12);
}

/// An insert that leaves its corridor (swung out across the axis, or past
/// the target) counts a retry against its side, but keeps its lateral aim:
/// the aim did not hold it off its partner, its own steering lost the line.
#[test]
fn a_lost_insert_keeps_its_lateral_aim() {
    let g = approach_gains();
    let target = Pose::new(0.0, 0.0, 0.0);
    let mut a = Approach::new(End::Behind);
    let predock = Pose::new(-g.docking.predock_distance, 0.0, 0.0);
    a.command(&predock, &target, true, 0.04, &g);
    a.command(&predock, &target, true, 0.04, &g);
    assert_eq!(a.phase, ApproachPhase::Insert, "{a:?}");
    // swung out: half way in, turned twice the corridor's heading off
    let swung = Pose::new(-0.05, 0.0, 2.5 * g.docking.corridor_heading);
    a.command(&swung, &target, true, 0.04, &g);
    assert_eq!(a.phase, ApproachPhase::FarField, "{a:?}");
    assert_eq!((a.retries, a.failed), (1, [1, 0]));
    assert_eq!(a.aim_scale, 1.0, "{a:?}");
}

/// After a release, a robot left on the axis inside the insert corridor,
/// short of its pre-dock pose, goes on in from there (on its lateral aim);
/// one left outside the corridor goes back out to its pre-dock pose.
#[test]
fn a_resumed_approach_goes_on_in_from_inside_its_corridor() {
    let g = approach_gains();
    let target = Pose::new(0.0, 0.0, 0.0);
    let half_way = Pose::new(-0.5 * g.docking.predock_distance, 0.001, 0.0);
    let mut a = Approach::new(End::Behind).resume();
    a.set_lateral_aim(-0.003, 0.0);
    let u = a.command(&half_way, &target, true, 0.04, &g);
    assert_ne!(a.phase, ApproachPhase::FarField, "{a:?}");
    assert!(
        u[0] > 0.0 && u[1] < 0.0,
        "on in, turning onto its aim: {u:?}"
    );
    // not resumed: the far field takes it out to its pre-dock pose
    let mut fresh = Approach::new(End::Behind);
    fresh.command(&half_way, &target, true, 0.04, &g);
    assert_eq!(fresh.phase, ApproachPhase::FarField, "{fresh:?}");
    // resumed, but turned across the axis: the far field as well, and the
    // resume is spent on that first tick
    let mut across = Approach::new(End::Behind).resume();
    let turned = Pose::new(half_way.x, half_way.y, 1.0);
    across.command(&turned, &target, true, 0.04, &g);
    assert_eq!(across.phase, ApproachPhase::FarField, "{across:?}");
    across.command(&half_way, &target, true, 0.04, &g);
    assert_eq!(across.phase, ApproachPhase::FarField, "{across:?}");
}

/// After its first release an approach goes on in from inside its
/// corridor; after a second one from the same end it goes back out to its
/// pre-dock pose, each release counted and doubling its aim's share.
#[test]
fn a_second_release_from_the_same_end_goes_back_out() {
    let g = approach_gains();
    let target = Pose::new(0.0, 0.0, 0.0);
    let half_way = Pose::new(-0.5 * g.docking.predock_distance, 0.001, 0.0);
    let mut once = Approach::new(End::Behind).after_release(2.0);
    assert_eq!(
        (once.retries, once.failed, once.aim_scale),
        (1, [1, 0], 2.0)
    );
    let mut twice = once.after_release(2.0);
    once.command(&half_way, &target, true, 0.04, &g);
    assert_ne!(once.phase, ApproachPhase::FarField, "{once:?}");
    assert_eq!(
        (twice.retries, twice.failed, twice.aim_scale),
        (2, [2, 0], 2.0)
    );
    twice.command(&half_way, &target, true, 0.04, &g);
    assert_eq!(twice.phase, ApproachPhase::FarField, "{twice:?}");
}

/// A far field that makes no progress towards its pre-dock point (a robot
/// circling next to it, facing the wrong way) moves the point further
/// out, and counts a retry.
#[test]
fn a_stalled_far_field_moves_the_pre_dock_pose_out() {
    let g = approach_gains();
    let target = Pose::new(0.0, 0.0, 0.0);
    let mut a = Approach::new(End::Behind);
    let stuck = Pose::new(-0.13, 0.03, 1.6); // 3 cm off the point, abeam
    let before = a.predock_distance(&g);
    for _ in 0..FAR_STALL * g.docking.settle_ticks + 2 {
        a.command(&stuck, &target, true, 0.04, &g);
    }
    assert_eq!(a.retries, 1);
    assert!((a.predock_distance(&g) - REACH_GROWTH * before).abs() < 1e-12);
    // progress keeps it where it is
    let mut b = Approach::new(End::Behind);
    for k in 0..FAR_STALL * g.docking.settle_ticks + 2 {
        let moving = Pose::new(-0.5 + 0.001 * k as f64, 0.0, 0.0);
        b.command(&moving, &target, true, 0.04, &g);
    }
    assert_eq!(b.retries, 0);
    assert_eq!(b.predock_distance(&g), before);
}

/// A pre-dock pose moved out for room to turn leaves the insert where it
/// was: from the moved-out point the pursuit follows the axis in, and the
/// insert starts at the configured pre-dock distance.
#[test]
fn a_moved_out_pre_dock_pose_leaves_the_insert_where_it_was() {
    let g = approach_gains();
    let target = Pose::new(0.0, 0.0, 0.0);
    let mut a = Approach::new(End::Behind);
    let before = a.predock_distance(&g);
    let stuck = Pose::new(-0.13, 0.03, 1.6);
    for _ in 0..FAR_STALL * g.docking.settle_ticks + 2 {
        a.command(&stuck, &target, true, 0.04, &g);
    }
    let out = a.predock_distance(&g);
    assert!(out > before, "{out} > {before}");
    a.command(&Pose::new(-out, 0.0, 0.0), &target, true, 0.04, &g);
    assert_eq!(a.phase, ApproachPhase::OnAxis, "{a:?}");
    a.command(
        &Pose::new(-0.5 * (out + before), 0.0, 0.0),
        &target,
        true,
        0.04,
        &g,
    );
    assert_eq!(a.phase, ApproachPhase::OnAxis, "{a:?}");
    a.command(&Pose::new(-0.9 * before, 0.0, 0.0), &target, true, 0.04, &g);
    assert_eq!(a.phase, ApproachPhase::Insert, "{a:?}");
}

/// A robot that reaches its pre-dock point and drops off the axis
/// again, twice, without inserting (it cannot turn onto the axis from
/// there) gets its pre-dock pose moved out; once is not enough.
#[test]
fn dropping_off_the_axis_twice_moves_the_pre_dock_pose_out() {
    let g = approach_gains();
    let target = Pose::new(0.0, 0.0, 0.0);
    let before = Approach::new(End::Behind).predock_distance(&g);
    // at the pre-dock point, facing across the axis; then 6 cm off it
    let at_point = Pose::new(-before, 0.01, 1.5);
    let off_axis = Pose::new(-before, 3.0 * g.docking.lookahead, 1.5);
    let mut a = Approach::new(End::Behind);
    for drop in 1..=2 {
        a.command(&at_point, &target, true, 0.04, &g);
        assert!(!a.far_field(), "on the axis at the point");
        a.command(&off_axis, &target, true, 0.04, &g);
        assert!(a.far_field(), "dropped off it");
        let grown = if drop == 2 { REACH_GROWTH } else { 1.0 };
        assert!(
            (a.predock_distance(&g) - grown * before).abs() < 1e-12,
            "drop {drop}: {}",
            a.predock_distance(&g)
        );
        assert_eq!(a.retries, drop / 2);
    }
}

/// The lateral aim moves the line the insert steers onto.
#[test]
fn the_insert_steers_onto_its_lateral_aim() {
    let g = approach_gains();
    let target = Pose::new(0.0, 0.0, 0.0);
    let robot = Pose::new(-0.01, 0.0, 0.0); // on the axis, inserting
    let omega = |aim: f64| {
        let mut a = Approach::new(End::Behind);
        a.set_lateral_aim(aim, 0.0);
        a.command(&robot, &target, false, 0.0, &g)[1]
    };
    assert_eq!(omega(0.0), 0.0);
    assert!(
        omega(0.002) > 0.0 && omega(-0.002) < 0.0,
        "turns towards the aim"
    );
}

/// The lateral aim holds before the insert too: on the axis but not yet
/// in the corridor (turned 0.3 rad), the pursuit's carrot lies on the
/// aim line, so a robot sliding along a neighbour's face towards its
/// slot keeps the side clearance all the way, not only once inserting.
#[test]
fn the_pursuit_onto_the_axis_keeps_the_lateral_aim() {
    let g = approach_gains();
    let target = Pose::new(0.0, 0.0, 0.0);
    let omega = |aim: f64| {
        let mut a = Approach::new(End::Behind);
        let at_point = Pose::new(-a.predock_distance(&g), 0.0, 0.3);
        a.set_lateral_aim(aim, 0.0);
        a.command(&at_point, &target, true, 0.04, &g);
        assert_eq!(a.phase, ApproachPhase::OnAxis);
        a.command(&at_point, &target, true, 0.04, &g)[1]
    };
    let (left, none, right) = (omega(0.006), omega(0.0), omega(-0.006));
    assert!(left > none && none > right, "{left} {none} {right}");
}

/// A tapered aim holds the robot on its line while it is further out
/// than the taper, and turns it onto the axis within it: on the aim
/// line 4 cm out it drives straight; 1 cm out, with a 2.5 cm taper, it
/// turns towards the axis.
#[test]
fn a_tapered_aim_closes_onto_the_axis_at_the_end() {
    let g = approach_gains();
    let target = Pose::new(0.0, 0.0, 0.0);
    let omega = |x: f64, taper: f64| {
        let robot = Pose::new(x, -0.003, 0.0); // on the aim line, inserting
        let mut a = Approach::new(End::Behind);
        a.set_lateral_aim(-0.003, taper);
        a.command(&robot, &target, false, 0.04, &g)[1]
    };
    assert_eq!(omega(-0.04, 0.025), 0.0, "outside the taper: on its line");
    assert_eq!(omega(-0.01, 0.0), 0.0, "no taper: on its line to the end");
    assert!(
        omega(-0.01, 0.025) > 0.0,
        "within it: turns towards the axis"
    );
}

/// Beside a neighbour's face, offset from the axis, the insert closes on
/// the face no faster than `graze_speed`; without the limit it closes
/// faster than the knobs' press speed.
#[test]
fn beside_a_neighbour_the_insert_grazes_its_face() {
    let closing = |graze: bool| {
        let mut g = approach_gains();
        g.docking.graze = graze;
        let target = Pose::new(0.0, 0.0, 0.0);
        // 4 cm behind, 5 mm right of the axis (5 mm from the face of a
        // neighbour on the left), turned 0.1 rad towards it
        let mut robot = Pose::new(-0.04, -0.005, 0.1);
        let mut a = Approach::new(End::Behind);
        a.set_neighbour_side(Some(Side::Left));
        a.set_lateral_aim(-g.docking.neighbour_clearance, 0.0);
        let dt = 0.01;
        let mut fastest = 0.0f64;
        for k in 0..150 {
            let u = a.command(&robot, &target, false, 0.03, &g);
            let next = robot.unicycle_step(u, dt);
            if k >= 50 && -next.y < g.docking.graze_gap {
                fastest = fastest.max((next.y - robot.y) / dt);
            }
            robot = next;
        }
        fastest
    };
    let g = ControlParams::default();
    assert!(g.docking.graze_speed > 0.0 && g.docking.graze_speed < 0.001);
    let grazing = closing(true);
    assert!(grazing <= 1.3 * g.docking.graze_speed, "{grazing}");
    let pressing = closing(false);
    assert!(pressing > 0.001, "{pressing}");
}
