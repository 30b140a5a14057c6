//! The station reading OptiTrack NatNet over real loopback UDP: the sim lab
//! as a Motive-like server (command channel and unicast frames) in each
//! supported bitstream version, the station doing the handshake, forming,
//! recording, and the recording replaying with identical commands.

use puzzleswarm::config::{GoalConfig, LabConfig};
use puzzleswarm::geometry::Pose;
use puzzleswarm::plan::GoalHeading;
use puzzleswarm::record::reader::Recording;
use puzzleswarm::replay::{replay, Pace};
use puzzleswarm::sim::lab::{demo_robots, Lab, LabConfig as SimLabConfig, LabNatNet};
use puzzleswarm::wire::mocap::MocapKind;
use puzzleswarm::wire::natnet::{Bitstream, NatNetServer, UpAxis};
use std::net::SocketAddr;

mod common;
use common::free_udp_port;

fn loopback(port: u16) -> SocketAddr {
    SocketAddr::from(([127, 0, 0, 1], port))
}

/// A two-robot lab streaming NatNet `version` with Motive's `up` axis, and
/// the station configuration that reads it.
async fn setup(version: Bitstream, up: UpAxis) -> (Lab, LabConfig) {
    let starts = [Pose::new(0.0, 0.0, 0.0), Pose::new(-0.2, 0.004, 0.02)];
    let mut lab_cfg =
        SimLabConfig::loopback(loopback(free_udp_port()), 3, demo_robots(&starts, 0, 0));
    lab_cfg.mocap.occlusion = 0.0;
    lab_cfg.natnet = Some(LabNatNet {
        version,
        command: loopback(free_udp_port()),
        up_axis: up,
    });
    let lab = Lab::bind(lab_cfg).await.unwrap();
    let goal = GoalConfig {
        shape: "line:2".into(),
        pin_pilots: "none".into(),
        heading: GoalHeading::Fixed(0.0),
        body_side: 0.05,
    };
    let cfg = puzzleswarm::demo::station_config(&lab, goal, loopback(free_udp_port()));
    assert_eq!(cfg.network.mocap, MocapKind::Natnet);
    (lab, cfg)
}

fn tmp(name: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join("puzzleswarm-natnet-tests");
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_station_forms_over_natnet_in_every_version_and_replays_exactly() {
    for (k, v) in ["3.0", "3.1", "4.0", "4.1"].into_iter().enumerate() {
        let version: Bitstream = v.parse().unwrap();
        let up = if k % 2 == 0 { UpAxis::Y } else { UpAxis::Z };
        let (lab, cfg) = setup(version, up).await;
        let (lab_stop, lab_rx) = tokio::sync::watch::channel(false);
        let lab_task = tokio::spawn(lab.run(lab_rx));

        // On the last version, garbage and a server of an unsupported
        // version also reach the station's data port.
        let noise = (v == "4.1").then(|| {
            let to = cfg.network.mocap_listen;
            tokio::spawn(async move {
                let s = tokio::net::UdpSocket::bind("127.0.0.1:0").await.unwrap();
                let old = NatNetServer {
                    version: natnet::Version::new(2, 10, 0, 0),
                    up: UpAxis::Y,
                    names: vec!["p11".into()],
                    data_port: to.port(),
                };
                let info = old.server_info().unwrap();
                for k in 0..200u32 {
                    let _ = s.send_to(&[7, 0, 200, 0, 1, 2, 3], to).await;
                    let _ = s.send_to(&k.to_le_bytes(), to).await;
                    if k % 50 == 0 {
                        let _ = s.send_to(&info, to).await;
                    }
                    tokio::time::sleep(std::time::Duration::from_millis(10)).await;
                }
            })
        });

        let path = tmp(&format!("natnet-{v}.mcap"));
        let rec = puzzleswarm::record::Recorder::create(
            &path,
            puzzleswarm::record::RunMetadata::new("run", &cfg),
        )
        .unwrap();
        let (_stop, stop_rx) = tokio::sync::watch::channel(false);
        let outcome = puzzleswarm::station::run_recorded(&cfg, 40.0, Some(rec), stop_rx)
            .await
            .unwrap();
        lab_stop.send(true).unwrap();
        let lab_stats = lab_task.await.unwrap();
        if let Some(n) = noise {
            n.abort();
            assert!(outcome.stats.dropped_malformed > 0, "{:?}", outcome.stats);
        } else {
            assert_eq!(
                outcome.stats.dropped_malformed, 0,
                "{v}: {:?}",
                outcome.stats
            );
        }
        assert!(outcome.formed, "NatNet {v}: {outcome:?}");
        assert_eq!(lab_stats.latches, 1, "{v}");
        assert!(lab_stats.last_commands.iter().all(|c| c.is_stop()), "{v}");
        assert!(outcome.stats.unknown_objects == 0, "{v}");

        let rec = Recording::read(&path).unwrap();
        let r = replay(&rec, None, Pace::Fast, true).unwrap();
        assert_eq!(r.first_difference, None, "NatNet {v}");
        assert!(r.recorded_ticks > 50, "{v}: {r:?}");
        assert_eq!(r.ticks_compared, r.recorded_ticks, "{v}");
        assert!(r.outcome.formed, "{v}");
        if v != "4.1" {
            assert_eq!(rec.info().unwrap().malformed_datagrams, 0, "{v}");
        }
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn record_mode_does_the_natnet_handshake_and_records_frames() {
    let (lab, cfg) = setup(Bitstream::V4_1, UpAxis::Y).await;
    let (lab_stop, lab_rx) = tokio::sync::watch::channel(false);
    let lab_task = tokio::spawn(lab.run(lab_rx));
    let path = tmp("natnet-record.mcap");
    let rec = puzzleswarm::record::Recorder::create(
        &path,
        puzzleswarm::record::RunMetadata::new("record", &cfg),
    )
    .unwrap();
    let (_stop, stop_rx) = tokio::sync::watch::channel(false);
    let (stats, _) = puzzleswarm::station::record_mocap(&cfg, rec, Some(1.0), stop_rx)
        .await
        .unwrap();
    lab_stop.send(true).unwrap();
    lab_task.await.unwrap();
    assert!(stats.frames > 50, "{stats:?}");
    assert_eq!(stats.dropped_malformed, 0, "{stats:?}");
    let info = Recording::read(&path).unwrap().info().unwrap();
    assert_eq!(info.frames as u64, stats.frames);
    assert_eq!(info.malformed_datagrams, 0);
}
