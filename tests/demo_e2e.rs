//! End to end: the demo's sim lab and station as separate tokio tasks over
//! real loopback UDP, forming `mesh:2,2` with a pilot (issue 4).
//!
//! Formation in the physics simulator is not reliable for every start yet
//! (`docs/performance.md`); seed 6 is one that forms (in about 15 s), as
//! `tests/data/mesh22-formed.mcap` records. This test is in its own binary
//! so that no other test competes with the lab's real-time physics.

use puzzleswarm::demo::{run_demo, DemoOptions};

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_demo_forms_mesh_2_2_with_a_pilot_over_loopback() {
    let opts = DemoOptions {
        seed: 6,
        time_limit: 60.0,
        ..DemoOptions::default()
    };
    assert_eq!(opts.goal, "mesh:2,2");
    assert_eq!(opts.pilots, 1);
    let out = run_demo(&opts).await.unwrap();
    assert!(out.formed, "{out:?}");
    assert_eq!(out.pairs, (3, 3));
    let s = &out.stats;
    assert!(s.frames > 100 && s.ticks == s.frames, "{s:?}");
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
