//! `bench latency`'s load generator against the station over loopback: its
//! figures are consistent (timing goals themselves live in
//! docs/performance.md, not in tests). Own binary: real-time.

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_load_generator_matches_every_frame_to_its_commands() {
    let r = puzzleswarm::sim::loadgen::run_latency(9, 100.0, 2.0, false)
        .await
        .unwrap();
    assert_eq!(r.robots, 9);
    assert_eq!(r.goal, "mesh:3,3,3");
    assert_eq!(r.frames_sent, 200);
    // every frame but the first ten (planning) is answered by a command
    // round, its own or (skipped) a newer frame's
    assert_eq!(r.frames_measured, 190, "{r:?}");
    assert!(r.skipped_frames < 190, "{r:?}");
    assert!(
        0.0 < r.p50_s && r.p50_s <= r.p99_s && r.p99_s <= r.max_s,
        "{r:?}"
    );
    assert!((0.0..=1.0).contains(&r.on_time));
    assert!(r.tick_p50_s > 0.0 && r.tick_p50_s < r.max_s + 1.0);
    if cfg!(target_os = "linux") {
        assert!(r.peak_rss_kb.unwrap() > 0);
    }
}

/// A live-view client that subscribes to everything, stalls and vanishes
/// does not hold the station up: every frame is still answered.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_stalled_live_client_does_not_hold_the_station_up() {
    let r = puzzleswarm::sim::loadgen::run_latency(9, 100.0, 2.0, true)
        .await
        .unwrap();
    assert!(r.live_client);
    assert_eq!(r.frames_sent, 200);
    assert_eq!(r.frames_measured, 190, "{r:?}");
}
