//! Tests of `control::pilot_path`.

use super::*;
use crate::robot::RobotKind;

fn settings() -> PathSettings {
    PathSettings {
        radius: 0.9,
        clearance: 0.01,
        cusp_cost: 0.2,
        step: 0.01,
    }
}

const ARENA: [[f64; 2]; 2] = [[-1.0, -1.0], [1.0, 1.0]];

/// Every candidate ends at the goal, and no arc is tighter than asked.
#[test]
fn words_end_at_the_goal_with_the_radius_asked() {
    let start = Pose::new(0.1, -0.2, 2.0);
    let goal = Pose::new(-0.3, 0.25, -0.4);
    let words = candidates(start, goal, 0.9);
    assert!(words.len() >= 8, "{} words", words.len());
    for w in &words {
        assert!(w.end().distance(&goal) < 1e-6);
        for s in &w.segments {
            assert!(s.curvature.abs() <= 1.0 / 0.9 + 1e-12);
        }
    }
}

/// A pilot of the paper (k_v 0.0024, k_ω 0.0033, M_min 40) at 0.15 m/s
/// has a PWM sum of 125: the inner wheel at 40 leaves a difference of
/// 45, a turn of radius 1.01 m, wider than its region's 0.61 m; below
/// twice the start-up PWM it cannot turn at all; a robot whose
/// start-up PWM is 0 turns as its region allows.
#[test]
fn the_radius_follows_the_start_up_pwm_and_the_region() {
    let mut pilot = RobotSpec::with_defaults("p", RobotKind::Pilot);
    pilot.calibration.m_min = 40;
    let r = turn_radius(&pilot, 0.15);
    assert!(
        (r - 125.0 / (2.0 * 0.0033 / 0.0024 * 45.0)).abs() < 1e-9,
        "{r}"
    );
    assert!(turn_radius(&pilot, 0.09).is_infinite());
    pilot.calibration.m_min = 0;
    let free = turn_radius(&pilot, 0.15);
    assert!((free - 0.34 / 0.561).abs() < 1e-9, "{free}");
}

/// In a 2 m arena, a robot standing on the shortest word's way makes
/// the plan take another word that keeps the body inside and clear of
/// it; an arena too small for any word gives no path.
#[test]
fn the_path_stays_inside_the_arena_and_clear_of_robots() {
    let start = Pose::new(-0.3, 0.0, 0.0);
    let goal = Pose::new(0.2, 0.3, 1.5);
    let open = Workspace {
        arena: Some(ARENA),
        side: 0.05,
        obstacles: &[],
    };
    let shortest = plan(start, goal, &settings(), &open).expect("a path");
    let samples = shortest.samples(0.01);
    let obstacle = [samples[samples.len() / 2].1];
    let space = Workspace {
        obstacles: &obstacle,
        ..open
    };
    let p = plan(start, goal, &settings(), &space).expect("a path round it");
    assert!(p.length() >= shortest.length());
    assert!(shortest
        .samples(0.01)
        .iter()
        .any(|(_, q)| !Placed::new(&space).clear(q, 0.01)));
    for (_, q) in p.samples(0.005) {
        assert!(Placed::new(&space).clear(&q, 0.0099), "{q:?}");
    }
    let tiny = Workspace {
        arena: Some([[-0.33, -0.03], [0.23, 0.33]]),
        ..open
    };
    assert!(plan(start, goal, &settings(), &tiny).is_none());
}

/// A pilot starting 5 mm from a robot, less than the clearance, still
/// gets a path that takes it away, never nearer than it stands.
#[test]
fn a_pilot_starting_near_a_robot_may_leave_it() {
    let start = Pose::new(0.0, 0.0, 0.0);
    let obstacle = [Pose::new(0.055, 0.0, 0.0)];
    let space = Workspace {
        arena: Some(ARENA),
        side: 0.05,
        obstacles: &obstacle,
    };
    let goal = Pose::new(-0.4, 0.0, 0.0);
    let p = plan(start, goal, &settings(), &space).expect("backs away");
    let me = |q: &Pose| PlacedSquare::new(0.05, q);
    let gap = |q: &Pose| me(q).separation(&me(&obstacle[0]));
    assert!(p.samples(0.005).iter().all(|(_, q)| gap(q) >= 0.004 - 1e-9));
    // Through the robot: no path.
    assert!(plan(start, Pose::new(0.4, 0.0, 0.0), &settings(), &space)
        .is_none_or(|p| p.samples(0.005).iter().all(|(_, q)| gap(q) >= 0.004 - 1e-9)));
}

/// Half a turn in a 1.2 m arena at a 0.9 m radius: no single word
/// fits, two through a via pose do.
#[test]
fn a_turn_too_wide_for_the_arena_goes_through_a_via_pose() {
    let start = Pose::new(0.0, 0.0, 0.0);
    let goal = Pose::new(0.1, 0.1, std::f64::consts::PI);
    let space = Workspace {
        arena: Some([[-0.6, -0.6], [0.6, 0.6]]),
        side: 0.05,
        obstacles: &[],
    };
    let s = settings();
    assert!(Placed::new(&space)
        .first_clear(sorted_words(start, goal, &s), &s)
        .is_none());
    let p = plan(start, goal, &s, &space).expect("a path through a via pose");
    assert!(p.end().distance(&goal) < 1e-6);
    assert!(p
        .samples(0.01)
        .iter()
        .all(|(_, q)| Placed::new(&space).clear(q, 0.0099)));
}

/// A unicycle that follows the path inside the region reaches the end;
/// one pushed off it is told to plan again.
#[test]
fn following_reaches_the_end_and_a_push_asks_for_a_new_path() {
    let region = crate::robot::FeasibilityRegion::for_kind(RobotKind::Pilot);
    let start = Pose::new(0.0, 0.0, 0.0);
    let goal = Pose::new(0.2, 0.3, std::f64::consts::PI);
    let space = Workspace {
        arena: Some(ARENA),
        side: 0.05,
        obstacles: &[],
    };
    let path = plan(start, goal, &settings(), &space).expect("a path");
    let fs = FollowSettings {
        lookahead: 0.08,
        arrive: 0.01,
        arrive_heading: 0.05,
        off_path: 0.05,
    };
    let mut f = Follower::new(path.clone());
    let mut pose = start;
    let mut arrived = false;
    for _ in 0..20_000 {
        match f.command(&pose, 0.1, &fs) {
            Follow::Drive(u) => {
                let u = region.fit_curvature(u, region.v_max);
                pose = pose.unicycle_step(u, 0.01);
            }
            Follow::Arrived => {
                arrived = true;
                break;
            }
            Follow::OffPath => panic!("drifted off at {pose:?}"),
        }
    }
    assert!(arrived, "ended at {pose:?}, goal {goal:?}");
    let mut f = Follower::new(path);
    let pushed = Pose::new(0.0, 0.2, 0.0);
    assert_eq!(f.command(&pushed, 0.1, &fs), Follow::OffPath);
}
