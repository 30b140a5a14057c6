//! End to end over real loopback UDP: the sim lab and the station as
//! separate tokio tasks, speaking only the wire formats.

use puzzleswarm::config::{GoalConfig, LabConfig, Network, RobotConfig};
use puzzleswarm::geometry::Pose;
use puzzleswarm::plan::GoalHeading;
use puzzleswarm::robot::RobotKind;
use puzzleswarm::sim::lab::{Lab, LabConfig as SimLabConfig, LabRobot};
use puzzleswarm::sim::{MocapParams, WorldParams};
use puzzleswarm::wire::vicon;
use std::net::SocketAddr;

fn free_udp_port() -> u16 {
    std::net::UdpSocket::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn station_forms_a_pair_over_loopback_and_drops_bad_datagrams() {
    let mocap_port = free_udp_port();
    let mocap_addr: SocketAddr = format!("127.0.0.1:{mocap_port}").parse().unwrap();
    // An easy start: the plumbing is under test here, the controller's
    // robustness in `bench formation`.
    let starts = [Pose::new(0.0, 0.0, 0.0), Pose::new(-0.2, 0.004, 0.02)];
    let lab_robots: Vec<LabRobot> = starts
        .iter()
        .enumerate()
        .map(|(k, p)| LabRobot {
            name: format!("p{}", 11 + k),
            kind: RobotKind::NonPilot,
            address: "127.0.0.1:0".parse().unwrap(),
            pose: *p,
            plant: None,
        })
        .collect();
    let lab = Lab::bind(SimLabConfig {
        mocap_to: mocap_addr,
        physics_hz: 1000.0,
        speed: 1.0,
        seed: 3,
        world: WorldParams::default(),
        mocap: MocapParams {
            occlusion: 0.0,
            ..MocapParams::default()
        },
        robots: lab_robots.clone(),
    })
    .await
    .unwrap();
    let robot_addrs = lab.robot_addresses();
    let cfg = LabConfig {
        network: Network {
            mocap_listen: mocap_addr,
            mocap_allow: vec!["127.0.0.1".parse().unwrap()],
            ..Network::default()
        },
        goal: GoalConfig {
            shape: "line:2".into(),
            pin_pilots: "none".into(),
            heading: GoalHeading::Fixed(0.0),
            body_side: 0.05,
        },
        control: Default::default(),
        safety: Default::default(),
        robots: lab_robots
            .iter()
            .zip(&robot_addrs)
            .map(|(r, a)| RobotConfig {
                name: r.name.clone(),
                kind: r.kind,
                address: *a,
                calibration: None,
                region: None,
            })
            .collect(),
    };
    let (lab_stop, lab_rx) = tokio::sync::watch::channel(false);
    let lab_task = tokio::spawn(lab.run(lab_rx));

    // Garbage at 100/s, and well-formed datagrams from a source not allowed.
    let noise = tokio::spawn(async move {
        let junk = tokio::net::UdpSocket::bind("127.0.0.1:0").await.unwrap();
        let stranger = tokio::net::UdpSocket::bind("127.0.0.2:0").await.unwrap();
        let fake = vicon::encode_frame(
            1,
            &[vicon::ViconObject::from_pose(
                "p11",
                &Pose::new(5.0, 5.0, 0.0),
            )],
        );
        for k in 0..300u32 {
            let _ = junk.send_to(&k.to_le_bytes(), mocap_addr).await;
            let _ = stranger.send_to(&fake[0], mocap_addr).await;
            tokio::time::sleep(std::time::Duration::from_millis(10)).await;
        }
    });

    let (_stop, stop_rx) = tokio::sync::watch::channel(false);
    let outcome = puzzleswarm::station::run_form(&cfg, 40.0, stop_rx)
        .await
        .unwrap();
    lab_stop.send(true).unwrap();
    let lab_stats = lab_task.await.unwrap();
    noise.abort();

    assert!(outcome.formed, "{outcome:?}");
    assert_eq!(outcome.pairs, (1, 1));
    assert!(outcome.stats.dropped_malformed > 0, "{:?}", outcome.stats);
    assert!(outcome.stats.dropped_source > 0, "{:?}", outcome.stats);
    assert!(outcome.stats.answers > 0, "robots answer every command");
    assert_eq!(lab_stats.bad_commands, 0);
    // the robots were left stopped, and the world holds the pair latched
    assert!(
        lab_stats.last_commands.iter().all(|c| c.is_stop()),
        "{:?}",
        lab_stats.last_commands
    );
    assert_eq!(lab_stats.latches, 1);
}
