//! Writes the recordings under `tests/data/` that `tests/recording.rs`
//! replays: `cargo run --release --example record_fixtures`.
//!
//! - `mesh22-formed.mcap`: the demo (seed 6) forming `mesh:2,2` with a pilot;
//! - `line2-blackout.mcap`: two robots forming `line:2` with the mocap
//!   stream paused for 1 s, 0.5 s into the run.
//!
//! Both come from the sim lab over loopback, so they differ in detail from
//! run to run (real sockets, real time); the tests assert on what they
//! hold, not on this build's commands, so they are written again only when
//! the recording format changes (`docs/recording.md`).

use puzzleswarm::config::GoalConfig;
use puzzleswarm::demo::{run_demo, run_metadata, station_config, DemoOptions};
use puzzleswarm::geometry::Pose;
use puzzleswarm::plan::GoalHeading;
use puzzleswarm::record::Recorder;
use puzzleswarm::sim::lab::{demo_robots, Lab, LabConfig};
use std::net::SocketAddr;
use std::path::PathBuf;
use std::sync::atomic::Ordering;
use std::time::Duration;

fn free_port() -> u16 {
    std::net::UdpSocket::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

async fn blackout(path: PathBuf) {
    let mocap: SocketAddr = format!("127.0.0.1:{}", free_port()).parse().unwrap();
    let starts = [Pose::new(0.0, 0.0, 0.0), Pose::new(-0.2, 0.004, 0.02)];
    let mut lab_cfg = LabConfig::loopback(mocap, 3, demo_robots(&starts, 0, 0));
    lab_cfg.mocap.occlusion = 0.0;
    let lab = Lab::bind(lab_cfg).await.unwrap();
    let goal = GoalConfig {
        shape: "line:2".into(),
        pin_pilots: "none".into(),
        heading: GoalHeading::Fixed(0.0),
        body_side: 0.05,
    };
    let control: SocketAddr = format!("127.0.0.1:{}", free_port()).parse().unwrap();
    let cfg = station_config(&lab, goal, control);
    let paused = lab.mocap_paused.clone();
    let (lab_stop, lab_rx) = tokio::sync::watch::channel(false);
    let lab_task = tokio::spawn(lab.run(lab_rx));
    tokio::spawn(async move {
        tokio::time::sleep(Duration::from_millis(500)).await;
        paused.store(true, Ordering::Relaxed);
        tokio::time::sleep(Duration::from_millis(1000)).await;
        paused.store(false, Ordering::Relaxed);
    });
    let rec = Recorder::create(&path, run_metadata("run", &cfg, &[])).unwrap();
    let (_stop, stop_rx) = tokio::sync::watch::channel(false);
    let out = puzzleswarm::station::run_recorded(&cfg, 40.0, Some(rec), stop_rx)
        .await
        .unwrap();
    lab_stop.send(true).unwrap();
    lab_task.await.unwrap();
    println!(
        "{}: formed {} blackout stops {} {:?}",
        path.display(),
        out.formed,
        out.stats.blackout_stops,
        out.recording
    );
}

#[tokio::main(flavor = "multi_thread", worker_threads = 2)]
async fn main() {
    let dir = PathBuf::from("tests/data");
    std::fs::create_dir_all(&dir).unwrap();
    let opts = DemoOptions {
        seed: 6,
        record: Some(dir.join("mesh22-formed.mcap")),
        // form only: the fixture is for replaying Alg. 3
        mission: Default::default(),
        ..DemoOptions::default()
    };
    let out = run_demo(&opts).await.unwrap().station;
    println!(
        "mesh22-formed.mcap: formed {} in {:?} s {:?}",
        out.formed, out.time_to_formed, out.recording
    );
    blackout(dir.join("line2-blackout.mcap")).await;
}
