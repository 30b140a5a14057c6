//! End to end: the demo's sim lab and station as separate tokio tasks over
//! real loopback UDP, running the paper's Fig. 6 mission: form `mesh:2,2`
//! with a pilot, drive 0.3 m as one assembly, decouple (issues 4 and 6).
//!
//! The lab's plant is drawn at random from the seed (`sim::plant`), as in
//! `bench formation`. Formation is not reliable for every start and plant
//! yet (`docs/performance.md`); seed 6 is one that forms. This test is in
//! its own binary so that no other test competes with the lab's real-time
//! physics.

use puzzleswarm::demo::{run_demo, DemoOptions};
use puzzleswarm::mission::StageStatus;

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_demo_couples_drives_and_decouples_over_loopback() {
    let opts = DemoOptions {
        seed: 6,
        time_limit: 90.0,
        ..DemoOptions::default()
    };
    assert_eq!(opts.goal, "mesh:2,2");
    assert_eq!(opts.pilots, 1);
    let demo = run_demo(&opts).await.unwrap();
    let out = &demo.station;
    assert!(out.mission_done, "{:?}\n{:#?}", out.failure, out.stages);
    assert!(out.formed);
    let kinds: Vec<_> = out.stages.iter().map(|s| s.kind).collect();
    assert_eq!(kinds, ["form", "drive", "decouple"]);
    assert!(out.stages.iter().all(|s| s.status == StageStatus::Done));
    assert_eq!(
        out.pairs,
        (3, 3),
        "every pair was still connected when the drive ended"
    );

    // The drive: within 10 % of 0.3 m, every maintained pair kept.
    let drive = &out.stages[1];
    let moved = drive.displacement_m.unwrap();
    assert!((moved - 0.3).abs() <= 0.03, "drove {moved} m");
    assert_eq!(drive.broken_pairs, 0);
    let worst = drive.max_contact_error_m.unwrap();
    let threshold = puzzleswarm::control::ControlParams::default()
        .coupling
        .break_distance;
    assert!(worst < threshold, "contact error {worst} m ≥ {threshold} m");
    // No latch popped in the physics world while driving (the lab's clock
    // and the station's start together, within milliseconds).
    let (from, to) = (drive.started_at.unwrap(), drive.ended_at.unwrap());
    let popped: Vec<_> = demo
        .lab
        .pop_outs
        .iter()
        .filter(|(t, _)| *t > from - 0.1 && *t < to + 0.1)
        .collect();
    assert!(popped.is_empty(), "popped while driving: {popped:?}");
    // Decoupled: the latches let go after the drive, every two robots apart.
    assert!(demo.lab.pop_outs.iter().filter(|(t, _)| *t > to).count() >= 3);
    assert_eq!(demo.lab.latches, 0, "{:?}", demo.lab.pop_outs);
    assert!(demo.lab.falls.is_empty());

    let s = &out.stats;
    assert!(s.frames > 100 && s.ticks <= s.frames, "{s:?}");
    assert_eq!(s.dropped_malformed + s.dropped_source, 0);
    // Every robot answered nearly every command round.
    for (k, a) in s.answers_per_robot.iter().enumerate() {
        assert!(
            *a as f64 > 0.9 * s.ticks as f64,
            "robot {k}: {a} answers for {} ticks",
            s.ticks
        );
    }
    assert!(out.recording.is_none());
}
