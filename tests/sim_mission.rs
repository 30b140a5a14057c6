//! Missions in-process on the physics world: the paper's Fig. 6 sequence
//! (form mesh:2,2 → drive 0.3 m → decouple), and a gap the coupled mesh
//! crosses but a lone robot cannot.

use puzzleswarm::demo::fig6_mission;
use puzzleswarm::geometry::{separation, Pose, RobotBody};
use puzzleswarm::mission::StageStatus;
use puzzleswarm::sim::runner::{random_starts, run_mission};
use puzzleswarm::sim::{FormationCase, PlantChoice};
use rand::SeedableRng;

/// A case on the simulator's nominal plant: these tests pin the nominal
/// plant's behaviour (the randomized rates are `bench formation`'s).
fn nominal(goal: &str, pilots: usize, seed: u64) -> FormationCase {
    FormationCase {
        plant: PlantChoice::Nominal,
        ..FormationCase::new(goal, pilots, seed)
    }
}

#[test]
fn form_drive_decouple_in_the_physics_world() {
    let case = nominal("mesh:2,2", 1, 11);
    let run = run_mission(&case, &fig6_mission()).expect("runs");
    assert!(run.done, "{:?}\n{:#?}", run.failure, run.stages);
    assert!(run.stages.iter().all(|s| s.status == StageStatus::Done));
    let drive = &run.stages[1];
    let moved = drive.displacement_m.expect("measured");
    assert!((moved - 0.3).abs() < 0.03, "drove {moved} m");
    assert_eq!(drive.broken_pairs, 0);
    let (from, to) = (drive.started_at.unwrap(), drive.ended_at.unwrap());
    let during: Vec<_> = run
        .pop_log
        .iter()
        .filter(|(t, _)| *t >= from && *t <= to)
        .collect();
    assert!(
        during.is_empty(),
        "latches popped while driving: {during:?}"
    );
    // decoupled: every latch let go after the drive, every two robots apart
    assert!(run.pop_log.iter().filter(|(t, _)| *t > to).count() >= 3);
    let body = RobotBody::default();
    for a in 0..4 {
        for b in a + 1..4 {
            let d = separation(body.side, &run.final_poses[a], &run.final_poses[b]);
            assert!(d > 0.025, "robots {a} and {b} only {d} m apart");
        }
    }
}

/// Fig. 6 with a 40 mm gap ahead: starts of `seed` moved rigidly so that
/// robot 0 (the front pilot, the assembly's root, which never moves while
/// forming) sits at the origin facing +x; the assembly forms behind it and
/// drives 0.5 m along +x over the gap at x ∈ [0.25, 0.29] m.
fn gap_case(goal: &str, pilots: usize, seed: u64) -> FormationCase {
    let mut case = nominal(goal, pilots, seed);
    let n = puzzleswarm::plan::Goal::parse(goal, &RobotBody::default())
        .unwrap()
        .len();
    let mut rng = rand_pcg::Pcg64::seed_from_u64(seed);
    let starts = random_starts(n, case.spread, RobotBody::default().side, &mut rng).unwrap();
    let to_origin = starts[0].inverse();
    case.starts = Some(starts.iter().map(|p| to_origin.compose(p)).collect());
    case.world.gap = Some([0.25, 0.29]);
    case
}

fn gap_mission(time_limit_s: f64) -> puzzleswarm::mission::MissionConfig {
    toml::from_str(&format!(
        r#"
        stage_time_limit_s = {time_limit_s}
        [[stage]]
        kind = "form"
        [[stage]]
        kind = "drive"
        distance_m = 0.5
        "#
    ))
    .unwrap()
}

#[test]
fn the_coupled_mesh_crosses_a_gap_a_lone_robot_falls_into() {
    let case = gap_case("mesh:2,2", 1, 11);
    let starts = case.starts.clone().unwrap();
    assert!(
        starts.iter().all(|p| p.x < 0.2),
        "no robot starts near the gap: {starts:?}"
    );
    let run = run_mission(&case, &gap_mission(60.0)).expect("runs");
    assert!(run.done, "{:?}\n{:#?}", run.failure, run.stages);
    assert!(run.falls.is_empty(), "{:?}", run.falls);
    assert!(
        run.final_poses.iter().all(|p| p.x > 0.29 + 0.025),
        "every robot on the far side: {:?}",
        run.final_poses
    );

    let mut lone = nominal("line:1", 0, 1);
    lone.starts = Some(vec![Pose::new(0.0, 0.0, 0.0)]);
    lone.world.gap = Some([0.25, 0.29]);
    let run = run_mission(&lone, &gap_mission(10.0)).expect("runs");
    assert_eq!(run.falls.len(), 1, "{:?}", run.final_poses);
    assert!(!run.done);
    let why = run.failure.expect("the drive fails");
    assert!(
        why.contains("drive") && why.contains("not finished"),
        "{why}"
    );
}
