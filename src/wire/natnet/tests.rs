use super::*;
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64;

const VERSIONS: [(u8, u8); 4] = SUPPORTED;

/// Little-endian bytes, written by hand from the layouts in
/// docs/protocols.md (not by the crate's encoder), so the fixtures check
/// the decoder against the documented format.
#[derive(Default)]
struct Bytes(Vec<u8>);

impl Bytes {
    fn i32(&mut self, v: i32) -> &mut Self {
        self.0.extend_from_slice(&v.to_le_bytes());
        self
    }
    fn u16(&mut self, v: u16) -> &mut Self {
        self.0.extend_from_slice(&v.to_le_bytes());
        self
    }
    fn f32s(&mut self, v: &[f32]) -> &mut Self {
        for x in v {
            self.0.extend_from_slice(&x.to_le_bytes());
        }
        self
    }
    fn cstr(&mut self, s: &str) -> &mut Self {
        self.0.extend_from_slice(s.as_bytes());
        self.0.push(0);
        self
    }
    fn raw(&mut self, b: &[u8]) -> &mut Self {
        self.0.extend_from_slice(b);
        self
    }
    /// A message: `u16 id`, `u16 payload bytes`, the payload.
    fn message(id: u16, payload: &[u8]) -> Vec<u8> {
        let mut m = Bytes::default();
        m.u16(id).u16(payload.len() as u16).raw(payload);
        m.0
    }
}

/// A section: `int32 count`, and from 4.1 on `int32 bytes`, then the items.
fn section(b: &mut Bytes, v41: bool, count: i32, items: &[u8]) {
    b.i32(count);
    if v41 {
        b.i32(items.len() as i32);
    }
    b.raw(items);
}

/// The documented frame of data: one rigid body (id 5) at (0.5, 0.03,
/// −0.25) in Motive's Y-up frame, turned 0.5 rad about the vertical.
fn frame_fixture((major, minor): (u8, u8), params: u16, body_params: i16) -> Vec<u8> {
    let v41 = (major, minor) == (4, 1);
    let mut p = Bytes::default();
    p.i32(77); // frame number
    section(&mut p, v41, 0, &[]); // marker sets
    section(&mut p, v41, 0, &[]); // legacy other markers
    let mut body = Bytes::default();
    let (s, c) = 0.25f32.sin_cos();
    body.i32(5)
        .f32s(&[0.5, 0.03, -0.25])
        .f32s(&[0.0, s, 0.0, c])
        .f32s(&[0.0002]) // mean marker error
        .raw(&body_params.to_le_bytes());
    section(&mut p, v41, 1, &body.0); // rigid bodies
    section(&mut p, v41, 0, &[]); // skeletons
    if v41 {
        section(&mut p, v41, 0, &[]); // assets (4.1)
    }
    section(&mut p, v41, 0, &[]); // labeled markers
    section(&mut p, v41, 0, &[]); // force plates
    section(&mut p, v41, 0, &[]); // devices
    p.raw(&[0; 8]); // timecode, subframe
    p.raw(&1.25f64.to_le_bytes()); // timestamp
    p.raw(&[0; 24]); // camera mid-exposure, data received, transmit
    if v41 {
        p.raw(&[0; 8]); // precision timestamp s, fraction
    }
    p.u16(params).i32(0); // frame params, end of data
    Bytes::message(7, &p.0)
}

/// The documented model definitions: a marker set, then rigid bodies `p11`
/// (id 5, one marker) and `cal` (id 9).
fn models_fixture((major, minor): (u8, u8)) -> Vec<u8> {
    let v41 = (major, minor) == (4, 1);
    let names = major >= 4;
    let mut p = Bytes::default();
    p.i32(3);
    let dataset = |p: &mut Bytes, kind: i32, body: Bytes| {
        p.i32(kind);
        if v41 {
            p.i32(body.0.len() as i32);
        }
        p.raw(&body.0);
    };
    let mut set = Bytes::default();
    set.cstr("all").i32(1).cstr("m1");
    dataset(&mut p, 0, set);
    for (name, id, markers) in [("p11", 5, 1), ("cal", 9, 0)] {
        let mut rb = Bytes::default();
        rb.cstr(name).i32(id).i32(-1).f32s(&[0.0; 3]).i32(markers);
        for _ in 0..markers {
            rb.f32s(&[0.01, 0.0, 0.02]);
        }
        for k in 0..markers {
            rb.i32(k + 1);
        }
        if names {
            for _ in 0..markers {
                rb.cstr("m1");
            }
        }
        dataset(&mut p, 1, rb);
    }
    Bytes::message(5, &p.0)
}

/// SERVERINFO of the documented layout (272 bytes of payload).
fn server_info_fixture((major, minor): (u8, u8)) -> Vec<u8> {
    let mut p = Bytes::default();
    let mut name = [0u8; 256];
    name[..6].copy_from_slice(b"Motive");
    p.raw(&name).raw(&[3, 1, 2, 1]).raw(&[major, minor, 0, 0]);
    p.raw(&10_000_000u64.to_le_bytes());
    p.u16(1511).raw(&[1]).raw(&[239, 255, 42, 99]);
    Bytes::message(1, &p.0)
}

fn session() -> NatNetSession {
    NatNetSession::new(vec!["p11".into(), "p12".into()], UpAxis::Y)
}

#[test]
fn documented_fixtures_decode_in_every_supported_version() {
    for v in VERSIONS {
        let mut s = session();
        let info = s.push(&server_info_fixture(v)).unwrap();
        let NatNetInput::ServerInfo {
            server,
            version,
            data_port,
            multicast,
        } = info
        else {
            panic!("{info:?}")
        };
        assert_eq!(
            (server.as_str(), data_port, multicast),
            ("Motive", 1511, true)
        );
        assert_eq!((version.major, version.minor), v);
        assert_eq!(
            s.push(&models_fixture(v)).unwrap(),
            NatNetInput::Models {
                rigid_bodies: 2,
                missing: vec!["p12".into()]
            },
            "{v:?}"
        );
        let NatNetInput::Frame(f) = s.push(&frame_fixture(v, 0, 1)).unwrap() else {
            panic!("{v:?}")
        };
        assert_eq!(f.frame_number, 77);
        assert!(!f.complete, "p12 is not in the frame");
        let p = f.poses[0].unwrap();
        // Y-up: the floor's (x, y) is Motive's (x, −z); heading about y
        assert!(
            (p.x - 0.5).abs() < 1e-6 && (p.y - 0.25).abs() < 1e-6,
            "{p:?}"
        );
        assert!((p.theta - 0.5).abs() < 1e-6, "{p:?}");
        assert_eq!(f.poses[1], None);
    }
}

#[test]
fn a_body_not_tracked_is_occluded_and_a_model_change_asks_again() {
    let v = (4, 1);
    let mut s = session();
    s.push(&server_info_fixture(v)).unwrap();
    s.push(&models_fixture(v)).unwrap();
    s.due_requests(0.0);
    let NatNetInput::Frame(f) = s.push(&frame_fixture(v, 0, 0)).unwrap() else {
        panic!()
    };
    assert_eq!(f.poses, vec![None, None], "tracking-valid bit clear");
    // nothing due but the keep-alive a second later...
    let due = s.due_requests(1.0);
    assert_eq!(due, vec![natnet::command::keepalive_datagram().to_vec()]);
    // ...until a frame says the model list changed
    let mut changed = frame_fixture(v, MODELS_CHANGED, 1);
    changed[4..8].copy_from_slice(&78i32.to_le_bytes());
    s.push(&changed).unwrap();
    let due = s.due_requests(1.1);
    assert_eq!(due[0][..2], natnet::NAT_REQUEST_MODELDEF.to_le_bytes());
    s.push(&models_fixture(v)).unwrap();
    assert!(s.due_requests(2.5).iter().all(|d| d[..2] != [4, 0]));
}

#[test]
fn the_handshake_repeats_until_answered() {
    let mut s = session();
    let connect = |d: &Vec<Vec<u8>>| d.iter().filter(|m| m[..2] == [0, 0]).count();
    assert_eq!(connect(&s.due_requests(0.0)), 1);
    assert!(s.due_requests(0.5).is_empty(), "not again within a second");
    assert_eq!(connect(&s.due_requests(1.0)), 1);
    assert_eq!(
        s.push(&frame_fixture((4, 1), 0, 1)),
        Err(NatNetError::NoVersion)
    );
    s.push(&server_info_fixture((3, 0))).unwrap();
    assert_eq!(s.version(), Some(Version::new(3, 0, 0, 0)));
    let due = s.due_requests(1.2);
    assert_eq!(connect(&due), 0);
    assert_eq!(due[0][..2], [4, 0], "model definitions next");
    assert_eq!(
        s.push(&frame_fixture((3, 0), 0, 1)),
        Err(NatNetError::NoModels)
    );
    assert!(!s.has_models());
}

#[test]
fn an_unsupported_version_is_refused_not_misparsed() {
    let mut s = session();
    for v in [(2, 10), (4, 2), (5, 0)] {
        let e = s.push(&server_info_fixture(v)).unwrap_err();
        assert!(
            matches!(&e, NatNetError::UnsupportedVersion { version, .. } if *version == format!("{}.{}", v.0, v.1)),
            "{e}"
        );
        assert!(e.is_unready() && e.to_string().contains("supported are 3.0"));
        assert_eq!(s.version(), None);
        assert_eq!(
            s.push(&frame_fixture((4, 1), 0, 1)),
            Err(NatNetError::NoVersion)
        );
    }
    // a supported server afterwards is taken
    s.push(&server_info_fixture((4, 0))).unwrap();
    assert_eq!(s.version(), Some(Version::new(4, 0, 0, 0)));
}

#[test]
fn late_frames_are_dropped_and_a_restart_is_accepted() {
    let v = (3, 1);
    let mut s = session();
    s.push(&server_info_fixture(v)).unwrap();
    s.push(&models_fixture(v)).unwrap();
    let numbered = |n: i32| {
        let mut f = frame_fixture(v, 0, 1);
        f[4..8].copy_from_slice(&n.to_le_bytes());
        f
    };
    assert!(matches!(s.push(&numbered(5000)), Ok(NatNetInput::Frame(_))));
    assert!(matches!(s.push(&numbered(4999)), Ok(NatNetInput::Other(7))));
    assert_eq!(s.late, 1);
    assert!(
        matches!(s.push(&numbered(3)), Ok(NatNetInput::Frame(_))),
        "restart"
    );
}

#[test]
fn the_sim_server_round_trips_in_every_version_and_both_up_axes() {
    for v in VERSIONS {
        for up in [UpAxis::Y, UpAxis::Z] {
            let server = NatNetServer {
                version: Version::new(v.0, v.1, 0, 0),
                up,
                names: vec!["p12".into(), "p11".into()],
                data_port: 1511,
            };
            let mut s = NatNetSession::new(vec!["p11".into(), "p12".into()], up);
            s.push(&server.server_info().unwrap()).unwrap();
            s.push(&server.model_def().unwrap()).unwrap();
            let poses = [Some(Pose::new(-0.4, 0.7, -2.9)), None];
            let NatNetInput::Frame(f) = s
                .push(&server.frame(9, 0.1, &poses, false).unwrap())
                .unwrap()
            else {
                panic!()
            };
            assert!(f.complete);
            assert_eq!(f.poses[0], None, "p11 untracked");
            let p = f.poses[1].unwrap();
            assert!(
                (p.x + 0.4).abs() < 1e-6 && (p.y - 0.7).abs() < 1e-6,
                "{v:?} {up:?} {p:?}"
            );
            assert!((p.theta + 2.9).abs() < 1e-5, "{v:?} {up:?} {p:?}");
        }
    }
}

#[test]
fn a_tilted_body_keeps_its_heading_and_non_finite_poses_are_refused() {
    // 0.5 rad of yaw about Z-up, then 0.05 rad of roll about the body's x
    let (sy, cy) = 0.25f32.sin_cos();
    let (sr, cr) = 0.025f32.sin_cos();
    let q = [cy * sr, sy * sr, sy * cr, cy * cr];
    let p = ground_pose(UpAxis::Z, [1.0, 2.0, 0.1], q).unwrap();
    assert!((p.theta - 0.5).abs() < 1e-4, "{p:?}");
    assert_eq!(
        ground_pose(UpAxis::Y, [f32::NAN, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0]),
        None
    );
    let mut s = session();
    s.push(&server_info_fixture((4, 1))).unwrap();
    s.push(&models_fixture((4, 1))).unwrap();
    let mut f = frame_fixture((4, 1), 0, 1);
    // the body's x position: header 4, frame number 4, two empty sections
    // of 8, rigid-body count and size 8, id 4
    let at = 4 + 4 + 16 + 8 + 4;
    f[at..at + 4].copy_from_slice(&f32::INFINITY.to_le_bytes());
    assert_eq!(s.push(&f), Err(NatNetError::NonFinite("p11".into())));
}

/// Fuzz: random bytes, every truncation and single-byte corruption of each
/// documented message, in each version, decode to a value or an error.
#[test]
fn the_decoder_never_panics() {
    let mut rng = Pcg64::seed_from_u64(7);
    for v in VERSIONS {
        let mut s = session();
        for _ in 0..3000 {
            let len = rng.random_range(0..300);
            let mut b: Vec<u8> = (0..len).map(|_| rng.random()).collect();
            if len >= 2 {
                b[0] = rng.random_range(0..12);
                b[1] = 0;
            }
            let _ = s.push(&b);
        }
        for good in [
            server_info_fixture(v),
            models_fixture(v),
            frame_fixture(v, 0, 1),
        ] {
            s.push(&server_info_fixture(v)).unwrap();
            s.push(&models_fixture(v)).unwrap();
            for cut in 0..good.len() {
                assert!(s.push(&good[..cut]).is_err() || cut >= good.len() - 4);
            }
            for _ in 0..1500 {
                let mut b = good.clone();
                let at = rng.random_range(0..b.len());
                b[at] = rng.random();
                let _ = s.push(&b);
            }
        }
    }
}
