//! Tests of `mission`.

use super::*;
use crate::robot::RobotKind;

fn mission(text: &str) -> Mission {
    let cfg: MissionConfig = toml::from_str(text).unwrap();
    let body = RobotBody::new(0.05);
    Mission::new(
        cfg,
        GoalSettings {
            shape: "line:2".into(),
            pins: PilotPins::default(),
            heading: GoalHeading::Fixed(0.0),
            body,
            arena: None,
        },
        RobotSpec::roster(&[RobotKind::NonPilot; 2]),
        ControlParams::default(),
    )
}

/// A coupled line of two at x = 0 facing +x.
fn coupled() -> Vec<Pose> {
    vec![Pose::new(0.0, 0.0, 0.0), Pose::new(-0.05, 0.0, 0.0)]
}

/// A second pilot, not the root, that cannot dock by itself (the middle
/// of a line cannot be a leaf of the tree) may never move to its slot: the
/// form stage says so when it starts (and not with one pilot, nor with a
/// second pilot at the line's end, which drives to its slot itself).
#[test]
fn a_form_stage_warns_of_a_pilot_that_cannot_reach_its_slot() {
    let warnings = |kinds: &[RobotKind], poses: &[Pose]| {
        let cfg: MissionConfig = toml::from_str("[[stage]]\nkind = \"form\"\n").unwrap();
        let mut m = Mission::new(
            cfg,
            GoalSettings {
                shape: "line:3".into(),
                pins: PilotPins::default(),
                heading: GoalHeading::Fixed(0.0),
                body: RobotBody::new(0.05),
                arena: None,
            },
            RobotSpec::roster(kinds),
            ControlParams::default(),
        );
        let out = m.tick(0.0, poses, &[true; 3], false).unwrap();
        out.events
            .into_iter()
            .filter(|e| e.kind == EventKind::StageWarning)
            .map(|e| e.detail)
            .collect::<Vec<_>>()
    };
    let apart = [
        Pose::new(0.0, 0.0, 0.0),
        Pose::new(0.2, 0.1, 1.0),
        Pose::new(-0.2, -0.1, 2.0),
    ];
    let (p, np) = (RobotKind::Pilot, RobotKind::NonPilot);
    assert!(warnings(&[p, np, np], &apart).is_empty());
    assert!(warnings(&[p, np, p], &apart).is_empty());
    // robot 2 nearest the middle slot, robot 0 the front one
    let middle = [
        Pose::new(0.2, 0.0, 0.0),
        Pose::new(-0.2, 0.0, 0.0),
        Pose::new(0.0, 0.01, 0.0),
    ];
    let two = warnings(&[p, np, p], &middle);
    assert_eq!(two.len(), 1, "{two:?}");
    assert!(two[0].contains("pilot rule"), "{two:?}");
    // already standing in a line, coupled: nothing to warn about
    let line = [
        Pose::new(0.0, 0.0, 0.0),
        Pose::new(-0.05, 0.0, 0.0),
        Pose::new(-0.1, 0.0, 0.0),
    ];
    assert!(warnings(&[p, np, p], &line).is_empty());
}

#[test]
fn stages_run_in_order_and_hold_waits_for_resume() {
    let mut m = mission("[[stage]]\nkind = \"form\"\n[[stage]]\nkind = \"hold\"\n");
    let poses = coupled();
    let fresh = [true, true];
    let out = m.tick(0.0, &poses, &fresh, false).unwrap();
    // already coupled: formed on the first tick, and stopped
    assert_eq!(m.stage_name(), "hold");
    assert!(out.commands.iter().all(|c| *c == [0.0, 0.0]));
    let kinds: Vec<_> = out.events.iter().map(|e| e.kind).collect();
    assert_eq!(kinds, [EventKind::StageStarted, EventKind::StageDone]);
    assert_eq!(m.links(), vec![[0, 1]], "the assembly holds together");
    for k in 1..50 {
        m.tick(0.01 * k as f64, &poses, &fresh, false).unwrap();
    }
    assert_eq!(m.stage_name(), "hold", "no time_s: waits for the operator");
    m.resume();
    let out = m.tick(0.6, &poses, &fresh, false).unwrap();
    assert_eq!(m.status(), StageStatus::Done);
    assert!(out.events.iter().any(|e| e.kind == EventKind::MissionDone));
    assert!(m.results().iter().all(|r| r.status == StageStatus::Done));
}

#[test]
fn a_stage_out_of_time_fails_the_mission_and_stops_everyone() {
    let mut m = mission("[[stage]]\nkind = \"form\"\ntime_limit_s = 0.5\n");
    let apart = vec![Pose::new(0.0, 0.0, 0.0), Pose::new(-0.3, 0.1, 1.0)];
    let fresh = [true, true];
    let mut moving = false;
    let mut t = 0.0;
    while !m.finished() && t < 2.0 {
        let out = m.tick(t, &apart, &fresh, false).unwrap();
        moving |= out.commands.iter().any(|c| c[0] != 0.0);
        t += 0.01;
    }
    assert!(moving, "it tried");
    assert_eq!(m.status(), StageStatus::Failed);
    let why = m.failure().unwrap();
    assert!(
        why.contains("stage 0 (form)") && why.contains("0 of 1 goal pairs"),
        "{why}"
    );
    assert!((0.5..0.6).contains(&t), "failed at {t}");
    let out = m.tick(t, &apart, &fresh, false).unwrap();
    assert!(out.commands.iter().all(|c| *c == [0.0, 0.0]));
    // time held by a safety rule does not count
    let mut m = mission("[[stage]]\nkind = \"form\"\ntime_limit_s = 0.5\n");
    for k in 0..200 {
        m.tick(0.01 * k as f64, &apart, &fresh, true).unwrap();
    }
    assert!(!m.finished());
}

#[test]
fn a_drive_needs_an_assembly_and_a_decouple_ends_it() {
    let mut m = mission("[[stage]]\nkind = \"drive\"\ndistance_m = 0.1\n");
    m.tick(0.0, &coupled(), &[true, true], false).unwrap();
    assert!(m.failure().unwrap().contains("needs an assembly"));

    let mut m = mission(
        "[[stage]]\nkind = \"form\"\n[[stage]]\nkind = \"decouple\"\n[[stage]]\nkind = \"drive\"\ndistance_m = 0.1\n",
    );
    let mut poses = coupled();
    let mut t = 0.0;
    while m.stage_index() < 2 && t < 5.0 {
        let out = m.tick(t, &poses, &[true, true], false).unwrap();
        for (p, u) in poses.iter_mut().zip(&out.commands) {
            *p = p.unicycle_step(*u, 0.01);
        }
        t += 0.01;
    }
    assert!(
        m.results()[1].status == StageStatus::Done,
        "{:?}",
        m.results()
    );
    assert!(m.links().is_empty(), "decoupled");
    m.tick(t, &poses, &[true, true], false).unwrap();
    assert!(m.failure().unwrap().contains("needs an assembly"));
}

#[test]
fn goto_brings_each_named_robot_to_its_pose() {
    let mut m = mission(
        "[[stage]]\nkind = \"goto\"\ntargets = { r0 = [0.3, 0.1, 0.0], r1 = [-0.2, 0.3, 1.57] }\n",
    );
    let mut poses = vec![Pose::new(0.0, 0.0, 0.0), Pose::new(-0.3, -0.1, 2.0)];
    let mut t = 0.0;
    while !m.finished() && t < 60.0 {
        let out = m.tick(t, &poses, &[true, true], false).unwrap();
        for (p, u) in poses.iter_mut().zip(&out.commands) {
            *p = p.unicycle_step(*u, 0.01);
        }
        t += 0.01;
    }
    assert_eq!(
        m.status(),
        StageStatus::Done,
        "{:?} at {t}: {poses:?}",
        m.results()
    );
    let want = [Pose::new(0.3, 0.1, 0.0), Pose::new(-0.2, 0.3, 1.57)];
    for (p, w) in poses.iter().zip(&want) {
        let e = w.relative(p);
        assert!(
            e.x.hypot(e.y) < 0.01 && e.theta.abs() < 0.1,
            "{p:?} vs {w:?}"
        );
    }
}

/// A second pilot with no path of its own in a tiny arena: the form stage
/// announces where to put it once (a `place-pilot` event), lists it in
/// `placements`, and `ctl resume` (the operator: "it is in place") lets it
/// go on from where it stands, near enough its slot's axis.
#[test]
fn a_pilot_to_be_placed_by_hand_is_announced_once_and_resume_lets_it_go_on() {
    let cfg: MissionConfig = toml::from_str("[[stage]]\nkind = \"form\"\n").unwrap();
    let mut params = ControlParams::default();
    params.pilot.place_after = 1;
    params.pilot.retry_after = 0.1;
    let mut m = Mission::new(
        cfg,
        GoalSettings {
            shape: "line:2".into(),
            pins: "front,back".parse().unwrap(),
            heading: GoalHeading::Fixed(0.0),
            body: RobotBody::new(0.05),
            arena: Some([[-0.6, -0.3], [0.3, 0.3]]),
        },
        RobotSpec::roster(&[RobotKind::Pilot; 2]),
        params,
    );
    let poses = [Pose::new(0.0, 0.0, 0.0), Pose::new(-0.1, 0.2, 2.5)];
    let mut announced = Vec::new();
    for k in 0..100 {
        let out = m.tick(0.01 * k as f64, &poses, &[true; 2], false).unwrap();
        announced.extend(
            out.events
                .into_iter()
                .filter(|e| e.kind == EventKind::PlacePilot),
        );
    }
    assert_eq!(announced.len(), 1, "{announced:?}");
    assert!(
        announced[0].detail.contains("put it at"),
        "{}",
        announced[0].detail
    );
    assert_eq!(m.placements().len(), 1);
    // Put 3 cm further out than asked (outside the tolerance): still asked
    // for, until the operator resumes.
    let by_hand = [poses[0], Pose::new(-0.33, 0.0, 0.0)];
    m.tick(1.0, &by_hand, &[true; 2], false).unwrap();
    assert_eq!(m.placements().len(), 1);
    m.resume();
    let out = m.tick(1.01, &by_hand, &[true; 2], false).unwrap();
    assert!(m.placements().is_empty(), "resume: it goes on");
    assert!(out.commands[1][0] > 0.0, "drives in: {:?}", out.commands[1]);
}
