//! The run behind `tests/data/line2-blackout.mcap`, shared by
//! `tests/recording.rs` (which records it fresh) and
//! `examples/record_fixtures.rs` (which writes the fixture).

use std::path::Path;

/// Two robots forming `line:2` from the sim lab over loopback, recorded,
/// with the mocap stream paused for 1 s from 0.5 s into the run.
pub async fn record_line2_with_blackout(path: &Path) -> puzzleswarm::station::StationOutcome {
    use puzzleswarm::geometry::Pose;
    use puzzleswarm::sim::lab::{demo_robots, Lab, LabConfig};
    use std::sync::atomic::Ordering;
    use std::time::Duration;
    let port = || {
        std::net::UdpSocket::bind("127.0.0.1:0")
            .unwrap()
            .local_addr()
            .unwrap()
            .port()
    };
    let mocap: std::net::SocketAddr = format!("127.0.0.1:{}", port()).parse().unwrap();
    let starts = [Pose::new(0.0, 0.0, 0.0), Pose::new(-0.2, 0.004, 0.02)];
    let mut lab_cfg = LabConfig::loopback(mocap, 3, demo_robots(&starts, 0, 0));
    lab_cfg.mocap.occlusion = 0.0;
    let lab = Lab::bind(lab_cfg).await.unwrap();
    let goal = puzzleswarm::config::GoalConfig {
        shape: "line:2".into(),
        pin_pilots: "none".into(),
        heading: puzzleswarm::plan::GoalHeading::Fixed(0.0),
        body_side: 0.05,
    };
    let control = format!("127.0.0.1:{}", port()).parse().unwrap();
    let cfg = puzzleswarm::demo::station_config(&lab, goal, control);
    let paused = lab.mocap_paused.clone();
    let (lab_stop, lab_rx) = tokio::sync::watch::channel(false);
    let lab_task = tokio::spawn(lab.run(lab_rx));
    tokio::spawn(async move {
        tokio::time::sleep(Duration::from_millis(500)).await;
        paused.store(true, Ordering::Relaxed);
        tokio::time::sleep(Duration::from_millis(1000)).await;
        paused.store(false, Ordering::Relaxed);
    });
    let rec = puzzleswarm::record::Recorder::create(
        path,
        puzzleswarm::record::RunMetadata::new("run", &cfg),
    )
    .unwrap();
    let (_stop, stop_rx) = tokio::sync::watch::channel(false);
    let out = puzzleswarm::station::run_recorded(&cfg, 40.0, Some(rec), stop_rx)
        .await
        .unwrap();
    lab_stop.send(true).unwrap();
    lab_task.await.unwrap();
    out
}
