//! Tests of `sim::world`.

use super::*;

fn robot(pose: Pose) -> SimRobot {
    SimRobot {
        name: "r".into(),
        kind: RobotKind::NonPilot,
        pose,
        plant: Plant::nominal(RobotKind::NonPilot),
        command: WheelCommand::STOP,
        wheel: [0.0, 0.0],
    }
}

/// A world of two default robots at `a` and `b`.
fn pair(a: Pose, b: Pose) -> World {
    World::new(WorldParams::default(), vec![robot(a), robot(b)])
}

fn run(w: &mut World, seconds: f64) {
    for _ in 0..(seconds * 1000.0).round() as usize {
        w.step(0.001);
    }
}

const FORWARD: WheelCommand = WheelCommand {
    left: 100,
    right: 100,
};
const BACKWARD: WheelCommand = WheelCommand {
    left: -100,
    right: -100,
};

/// Robot 1 drives with `cmd` for `seconds`; does it latch to robot 0?
fn latches(b: Pose, cmd: WheelCommand, seconds: f64) -> (bool, World) {
    let mut w = pair(Pose::new(0.0, 0.0, 0.0), b);
    w.set_command(1, cmd);
    run(&mut w, seconds);
    (w.latched(0, 1), w)
}

/// The knob's chamfer turns the robot that drives in, not the braked
/// one it docks to (before, a tie in size moved whichever robot came
/// second, often a formation's root).
#[test]
fn a_robot_driving_in_slightly_turned_snaps_to_the_braked_one() {
    // robot 0 drives backwards into robot 1, standing braked behind it
    let mut w = pair(Pose::new(0.051, 0.0, 0.03), Pose::new(0.0, 0.0, 0.0));
    w.set_command(0, BACKWARD);
    run(&mut w, 0.3);
    assert!(w.latched(0, 1));
    assert!(
        w.robots[1].pose.theta.abs() < 1e-9,
        "the braked robot kept its heading"
    );
    assert!(
        w.robots[0].pose.theta.abs() < 1e-9,
        "{:?}",
        w.robots[0].pose
    );
}

/// A robot turned slightly towards a braked neighbour drives along it:
/// it pushes into the neighbour's face (not into its own), and latches
/// whichever of the two comes first in the world's numbering (the press
/// used to be measured against the lower-numbered robot's face alone).
#[test]
fn a_turned_robot_pressing_sideways_latches_whatever_the_numbering() {
    let still = Pose::new(0.0, 0.0, 0.0);
    // its leading corner 1 mm clear of the face, turned 0.04 rad into it
    let mover = Pose::new(-0.045, 0.052, -0.04);
    for mover_first in [false, true] {
        let (m, mut w) = if mover_first {
            (0, pair(mover, still))
        } else {
            (1, pair(still, mover))
        };
        w.set_command(m, FORWARD);
        let mut latched_at = None;
        for k in 0..600 {
            w.step(0.001);
            if w.latched(0, 1) {
                latched_at = Some(k);
                break;
            }
        }
        assert!(latched_at.is_some(), "mover numbered {m}: no latch");
    }
}

#[test]
fn latches_only_on_geometry() {
    let l = 0.05;
    // nose to tail, 2 mm apart, aligned, pushed in: latches, snapped into contact
    let (yes, w) = latches(Pose::new(-l - 0.002, 0.0, 0.0), FORWARD, 0.08);
    assert!(yes);
    assert!(w.contact_distance(0, 1) < 1e-3);
    // the same, standing still: knobs engage only when pushed in
    assert!(!latches(Pose::new(-l - 0.002, 0.0, 0.0), WheelCommand::STOP, 0.1).0);
    // pushed in but turned 20°: no latch
    assert!(!latches(Pose::new(-l - 0.002, 0.0, 0.35), FORWARD, 0.1).0);
    // aligned, 10 mm apart, closing 2–3 mm: no latch yet
    assert!(!latches(Pose::new(-l - 0.01, 0.0, 0.0), FORWARD, 0.05).0);
    // corner to corner, then sliding along the face 1 mm apart: no latch
    let (yes, w) = latches(Pose::new(-l - 0.001, l + 0.001, 0.0), FORWARD, 0.3);
    assert!(!yes);
    assert!(w.robots[1].pose.x > -l + 0.01, "it slid past");
    // mesh neighbours, pushed in sideways: half a face, a mid-point on a corner
    assert!(
        latches(
            Pose::new(l / 2.0, l + 0.002, -std::f64::consts::FRAC_PI_2),
            FORWARD,
            0.08
        )
        .0
    );
    // headings 180° apart count as aligned for square bodies (backing in)
    assert!(
        latches(
            Pose::new(-l - 0.002, 0.0, std::f64::consts::PI),
            BACKWARD,
            0.08
        )
        .0
    );
}

#[test]
fn dead_band_and_lag() {
    let mut w = World::new(
        WorldParams::default(),
        vec![robot(Pose::new(0.0, 0.0, 0.0))],
    );
    w.set_command(
        0,
        WheelCommand {
            left: 60,
            right: 60,
        },
    ); // below M_min = 65
    run(&mut w, 1.0);
    assert_eq!(w.robots[0].pose.x, 0.0);
    w.set_command(
        0,
        WheelCommand {
            left: 100,
            right: 100,
        },
    );
    w.step(0.001);
    let early = w.robots[0].wheel[0];
    assert!(early > 0.0 && early < 10.0, "first-order lag: {early}");
    run(&mut w, 1.0);
    // 100 PWM × 0.0006 m/s = 0.06 m/s, minus the lag's ~τ·v
    let x = w.robots[0].pose.x;
    assert!((x - (0.06 - 0.06 * 0.05)).abs() < 0.002, "{x}");
    // the firmware clamps to ±250
    let mut w = World::new(
        WorldParams::default(),
        vec![robot(Pose::new(0.0, 0.0, 0.0))],
    );
    w.set_command(
        0,
        WheelCommand {
            left: 900,
            right: 900,
        },
    );
    run(&mut w, 1.0);
    assert!(w.robots[0].pose.x < 0.0006 * 250.0 + 1e-9);
}

#[test]
fn an_assembly_moves_rigidly_and_resists_slip() {
    let l = 0.05;
    let (yes, mut w) = latches(Pose::new(-l - 0.001, 0.0, 0.0), FORWARD, 0.05);
    assert!(yes);
    // both drive forward: the column translates
    w.set_command(
        0,
        WheelCommand {
            left: 100,
            right: 100,
        },
    );
    w.set_command(
        1,
        WheelCommand {
            left: 100,
            right: 100,
        },
    );
    run(&mut w, 1.0);
    let rel = w.robots[0].pose.relative(&w.robots[1].pose);
    assert!((rel.x + l).abs() < 1e-9 && rel.y.abs() < 1e-9);
    assert!(w.robots[0].pose.x > 0.05);
    // the front robot alone tries to spin: the column barely turns
    w.set_command(
        0,
        WheelCommand {
            left: -120,
            right: 120,
        },
    );
    w.set_command(1, WheelCommand::STOP);
    run(&mut w, 1.0);
    let alone = 0.0142 * 240.0; // rad a lone robot would turn in 1 s
    assert!(
        w.robots[0].pose.theta.abs() < 0.2 * alone,
        "{}",
        w.robots[0].pose.theta
    );
    let rel = w.robots[0].pose.relative(&w.robots[1].pose);
    assert!(
        (rel.x + l).abs() < 1e-9 && rel.y.abs() < 1e-9,
        "still rigid"
    );
}

/// Latches robots `a` and `b` as they stand.
fn latch(w: &mut World, a: usize, b: usize) {
    w.latches.push(Latch {
        robots: pair_key(a, b),
        pull_time: 0.0,
    });
}

#[test]
fn shearing_side_by_side_robots_pops_their_latch() {
    let l = 0.05;
    let mut w = pair(Pose::new(0.0, 0.0, 0.0), Pose::new(0.0, l, 0.0));
    latch(&mut w, 0, 1);
    // driving on together: no shear, the latch holds and they stay side by side
    w.set_command(0, FORWARD);
    w.set_command(1, FORWARD);
    run(&mut w, 1.0);
    assert!(w.latched(0, 1));
    let rel = w.robots[0].pose.relative(&w.robots[1].pose);
    assert!(rel.x.abs() < 1e-6 && (rel.y - l).abs() < 1e-6, "{rel:?}");
    // one forwards, one backwards: the knobs slide out
    w.set_command(1, BACKWARD);
    run(&mut w, 0.2);
    assert!(w.latched(0, 1), "a short shear does not pop it");
    run(&mut w, 1.0);
    assert!(!w.latched(0, 1));
    assert_eq!(w.pop_outs, 1);
    assert_eq!(w.pop_log.len(), 1);
    assert!(
        w.robots[0].pose.x - w.robots[1].pose.x > 0.02,
        "they slid apart"
    );
}

#[test]
fn a_lone_robot_falls_into_the_gap_and_a_coupled_mesh_crosses() {
    let l = 0.05;
    let params = WorldParams {
        gap: Some([0.0, 0.04]),
        ..WorldParams::default()
    };
    let mut lone = World::new(params, vec![robot(Pose::new(-0.06, 0.0, 0.0))]);
    lone.set_command(0, FORWARD);
    run(&mut lone, 6.0);
    assert_eq!(lone.falls.len(), 1, "{:?}", lone.falls);
    assert!(lone.fallen[0]);
    let x = lone.robots[0].pose.x;
    assert!(x > 0.0 && x < 0.01, "stopped just over the edge: {x}");

    let mesh = [
        Pose::new(-0.06, 0.0, 0.0),
        Pose::new(-0.06, l, 0.0),
        Pose::new(-0.06 - l, 0.0, 0.0),
        Pose::new(-0.06 - l, l, 0.0),
    ];
    let mut w = World::new(params, mesh.iter().map(|p| robot(*p)).collect());
    for [a, b] in [[0, 1], [2, 3], [0, 2], [1, 3]] {
        latch(&mut w, a, b);
    }
    for k in 0..4 {
        w.set_command(k, FORWARD);
    }
    run(&mut w, 8.0);
    assert!(w.falls.is_empty(), "{:?}", w.falls);
    assert!(
        w.robots.iter().all(|r| r.pose.x > 0.04 + l / 2.0),
        "every robot on the far side: {:?}",
        w.robots.iter().map(|r| r.pose.x).collect::<Vec<_>>()
    );
    assert_eq!(w.latches.len(), 4, "the mesh held together");
}

#[test]
fn pulling_apart_pops_the_latch() {
    let l = 0.05;
    let (yes, mut w) = latches(Pose::new(-l - 0.001, 0.0, 0.0), FORWARD, 0.05);
    assert!(yes);
    w.set_command(
        0,
        WheelCommand {
            left: 150,
            right: 150,
        },
    );
    w.set_command(
        1,
        WheelCommand {
            left: -150,
            right: -150,
        },
    );
    run(&mut w, 0.1);
    assert!(w.latched(0, 1), "a short tug does not pop it");
    run(&mut w, 1.0);
    assert!(!w.latched(0, 1));
    assert_eq!(w.pop_outs, 1);
    run(&mut w, 0.5);
    assert!(w.robots[0].pose.distance(&w.robots[1].pose) > l + 0.02);
}

#[test]
fn bodies_never_interpenetrate() {
    let l = 0.05;
    // head-on at 90° so they cannot latch: they push, never overlap
    let mut w = pair(Pose::new(0.0, 0.0, 0.0), Pose::new(0.12, 0.0, 0.4));
    w.set_command(
        0,
        WheelCommand {
            left: 200,
            right: 200,
        },
    );
    w.set_command(
        1,
        WheelCommand {
            left: -200,
            right: -200,
        },
    );
    for _ in 0..3000 {
        w.step(0.001);
        let depth = crate::geometry::penetration_depth(l, &w.robots[0].pose, &w.robots[1].pose);
        assert!(depth < 1e-4, "overlap {depth}");
    }
    assert!(w.hard_collisions >= 1, "a 0.24 m/s head-on contact is hard");
}

#[test]
fn a_column_pressed_against_a_column_latches_every_touching_pair() {
    // column A: 0 ahead of 1; column B: 2 ahead of 3, half a body ahead
    // of A and side by side with it (brick offset), 1 mm apart
    let gap = 0.051;
    let mut w = World::new(
        WorldParams::default(),
        vec![
            robot(Pose::new(0.0, 0.0, 0.0)),
            robot(Pose::new(-0.05, 0.0, 0.0)),
            robot(Pose::new(0.025, gap, 0.0)),
            robot(Pose::new(-0.025, gap, 0.0)),
        ],
    );
    latch(&mut w, 0, 1);
    latch(&mut w, 2, 3);
    // only 2 is seen pressing into A (say 3's velocity is lost in slip):
    // 3 alone would not latch to anyone
    let v = [[0.0, 0.0], [0.0, 0.0], [0.0, -0.01], [0.0, 0.0]];
    w.latch_new_pairs(&v);
    assert!(w.latched(0, 2), "the pressed pair latches");
    // the press pushed the whole faces together: 3 beside 0 and beside
    // 1 latches with it
    assert!(w.latched(0, 3) && w.latched(1, 3), "{:?}", w.latches);
    assert!(!w.latched(1, 2), "1 and 2 do not touch");
}
