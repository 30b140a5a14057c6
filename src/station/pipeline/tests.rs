//! Tests of `station::pipeline`.

use super::*;
use crate::wire::vicon;

fn pipeline() -> Pipeline {
    Pipeline::new(&LabConfig::from_toml(crate::config::MINIMAL_LAB).unwrap()).unwrap()
}

/// Frame `n`'s datagram: the two robots apart (not at the origin: an
/// all-zero translation is occluded), p12 drifting in x.
fn frame(n: u32) -> Vec<u8> {
    let poses = [
        ("p11", Pose::new(0.05, 0.02, 0.0)),
        ("p12", Pose::new(0.3 + 0.002 * n as f64, 0.1, 1.0)),
    ];
    let objects: Vec<vicon::ViconObject> = poses
        .iter()
        .map(|(name, p)| vicon::ViconObject::from_pose(name, p))
        .collect();
    vicon::encode_frame(n, &objects).remove(0)
}

const FROM: SocketAddr = SocketAddr::V4(std::net::SocketAddrV4::new(
    std::net::Ipv4Addr::LOCALHOST,
    51001,
));

#[test]
fn a_station_behind_ticks_only_on_the_newest_frame() {
    let mut behind = pipeline();
    let first = behind.datagram(0.01, FROM, &frame(1)).unwrap();
    assert!(first[0].tick.is_some(), "{first:?} {:?}", behind.stats);
    // frames 2 and 3 were already waiting when frame 4 was read
    assert!(behind.datagram_queued(0.02, FROM, &frame(2)).is_empty());
    let superseded = behind.datagram_queued(0.03, FROM, &frame(3));
    assert_eq!(superseded.len(), 1);
    assert_eq!(superseded[0].frame_number, 2);
    assert!(superseded[0].tick.is_none());
    let last = behind.datagram(0.04, FROM, &frame(4)).unwrap();
    let numbers: Vec<u32> = last.iter().map(|s| s.frame_number).collect();
    assert_eq!(numbers, [3, 4]);
    assert!(last[0].tick.is_none() && last[1].tick.is_some());
    assert_eq!(
        (
            behind.stats.frames,
            behind.stats.ticks,
            behind.stats.skipped_frames
        ),
        (4, 2, 2)
    );

    // The tick on frame 4 is the one a station that never saw frames 2
    // and 3 makes: a skipped frame changes no decision.
    let mut direct = pipeline();
    direct.datagram(0.01, FROM, &frame(1)).unwrap();
    let only = direct.datagram(0.04, FROM, &frame(4)).unwrap();
    let commands = |s: &FrameStep| s.tick.as_ref().unwrap().commands.clone();
    assert_eq!(commands(&last[1]), commands(&only[0]));
    assert_ne!(commands(&last[1]), vec![WheelCommand::STOP; 2]);
}

#[test]
fn a_queued_datagram_completing_nothing_leaves_nothing_to_tick() {
    let mut pipe = pipeline();
    assert!(pipe.datagram_queued(0.01, FROM, b"not vicon").is_empty());
    assert!(pipe.tick_newest().unwrap().is_none());
    assert_eq!(pipe.stats.dropped_malformed, 1);
}

/// NatNet through the same pipeline: frames before the handshake are
/// counted as unready, an unsupported server is refused, and after
/// SERVERINFO and MODELDEF the frames tick like Vicon's.
#[test]
fn natnet_frames_tick_once_the_server_and_its_names_are_known() {
    use crate::wire::natnet::{NatNetServer, UpAxis};
    let mut cfg = LabConfig::from_toml(crate::config::MINIMAL_LAB).unwrap();
    cfg.network.mocap = crate::wire::mocap::MocapKind::Natnet;
    let mut pipe = Pipeline::new(&cfg).unwrap();
    let server = |major, minor| NatNetServer {
        version: natnet::Version::new(major, minor, 0, 0),
        up: UpAxis::Y,
        names: vec!["p12".into(), "p11".into(), "wand".into()],
        data_port: 51001,
    };
    let poses = [
        Some(Pose::new(0.3, 0.1, 1.0)),
        Some(Pose::new(0.05, 0.02, 0.0)),
        None,
    ];
    let s = server(4, 1);
    let f = |n| s.frame(n, 0.01 * n as f64, &poses, false).unwrap();
    // before anything: the station asks to connect
    assert_eq!(pipe.mocap_requests(0.0)[0][..2], [0, 0], "NAT_CONNECT");
    assert!(pipe.datagram(0.01, FROM, &f(1)).unwrap().is_empty());
    // a server too old is refused; its frames stay unready
    let old = server(2, 10);
    assert!(pipe
        .datagram(0.02, FROM, &old.server_info().unwrap())
        .unwrap()
        .is_empty());
    assert!(pipe.datagram(0.03, FROM, &f(2)).unwrap().is_empty());
    pipe.datagram(0.04, FROM, &s.server_info().unwrap())
        .unwrap();
    assert!(
        pipe.datagram(0.05, FROM, &f(3)).unwrap().is_empty(),
        "no names yet"
    );
    assert_eq!(
        pipe.mocap_requests(0.05)[0][..2],
        [4, 0],
        "NAT_REQUEST_MODELDEF"
    );
    pipe.datagram(0.06, FROM, &s.model_def().unwrap()).unwrap();
    assert_eq!(pipe.stats.dropped_unready, 4);
    assert_eq!(pipe.stats.dropped_malformed, 0);
    let step = pipe.datagram(0.07, FROM, &f(4)).unwrap().remove(0);
    assert_eq!(step.frame_number, 4);
    assert!(step.complete && step.tick.is_some());
    // configuration order (p11, p12), whatever Motive's ids
    let p11 = step.poses[0].unwrap();
    let p12 = step.poses[1].unwrap();
    assert!((p11.x - 0.05).abs() < 1e-6 && (p11.y - 0.02).abs() < 1e-6);
    assert!((p12.theta - 1.0).abs() < 1e-6);
    assert_eq!(pipe.stats.unknown_objects, 1, "the wand");
    assert_eq!(pipe.mocap_kind(), crate::wire::mocap::MocapKind::Natnet);
}
