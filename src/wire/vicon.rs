//! Vicon Tracker "UDP Object Stream" (REFERENCE §3), sans-IO: decode and
//! encode datagrams, join the datagrams of one frame.
//!
//! All fields little-endian, packed: `u32 FrameNumber`, `u8 ItemsInBlock`,
//! then per item `u8 ItemID` (0 = object), `u16 ItemDataSize` (72 for an
//! object) and the data: 24 bytes of NUL-padded ASCII name, `f64` TransX,
//! TransY, TransZ in millimetres, `f64` RotX, RotY, RotZ (Euler XYZ, rad).
//! Trailing bytes after the last item are padding.

use crate::geometry::{wrap_angle, Pose};
use thiserror::Error;

/// Bytes of an item header (ItemID, ItemDataSize).
pub const ITEM_HEADER: usize = 3;
/// Bytes of an object item's data.
pub const OBJECT_DATA: usize = 72;
/// Bytes of the name field.
pub const NAME_LEN: usize = 24;
/// Bytes of the datagram header (FrameNumber, ItemsInBlock).
pub const DATAGRAM_HEADER: usize = 5;
/// The size Tracker pads its datagrams to.
pub const PADDED_SIZE: usize = 256;
/// Largest datagram accepted (the largest UDP payload over IPv4).
pub const MAX_DATAGRAM: usize = 65_507;

/// Why a datagram was dropped.
#[derive(Debug, Error, Clone, PartialEq, Eq)]
pub enum DecodeError {
    /// Shorter than its header or than an item it announces.
    #[error("datagram truncated: {0}")]
    Truncated(&'static str),
    /// Longer than any UDP payload.
    #[error("datagram of {0} bytes is larger than any UDP payload")]
    Oversized(usize),
    /// An object item with a data size other than 72.
    #[error("object item with data size {0} (expected 72)")]
    BadItemSize(u16),
    /// An object name that is not printable ASCII.
    #[error("object name is not printable ASCII")]
    BadName,
    /// A translation or rotation that is NaN or infinite.
    #[error("object `{0}` has a non-finite value")]
    NonFinite(String),
}

/// One object of a datagram, in the wire's units.
#[derive(Debug, Clone, PartialEq)]
pub struct ViconObject {
    /// Object name (the robot's name in the config).
    pub name: String,
    /// Translation, millimetres.
    pub translation_mm: [f64; 3],
    /// Euler XYZ rotation, radians.
    pub rotation_rad: [f64; 3],
}

impl ViconObject {
    /// An object for a planar pose (m, rad) at height 0.
    pub fn from_pose(name: &str, pose: &Pose) -> Self {
        ViconObject {
            name: name.to_string(),
            translation_mm: [pose.x * 1000.0, pose.y * 1000.0, 0.0],
            rotation_rad: [0.0, 0.0, pose.theta],
        }
    }

    /// The object as a planar pose in metres and radians, or `None` when it
    /// is sent as all zeros (occluded, in some Tracker versions). The
    /// heading is the yaw of the rotation `Rx(RotX)·Ry(RotY)·Rz(RotZ)`: the
    /// direction of the body's x axis in the floor plane (RotZ on a flat
    /// floor).
    pub fn pose(&self) -> Option<Pose> {
        if self
            .translation_mm
            .iter()
            .chain(&self.rotation_rad)
            .all(|v| *v == 0.0)
        {
            return None;
        }
        let [a, b, c] = self.rotation_rad;
        let (sa, ca) = a.sin_cos();
        let (sb, cb) = b.sin_cos();
        let (sc, cc) = c.sin_cos();
        // first column of Rx(a)·Ry(b)·Rz(c)
        let r00 = cb * cc;
        let r10 = ca * sc + sa * sb * cc;
        let yaw = if r00.hypot(r10) < 1e-9 {
            c
        } else {
            r10.atan2(r00)
        };
        Some(Pose::new(
            self.translation_mm[0] / 1000.0,
            self.translation_mm[1] / 1000.0,
            wrap_angle(yaw),
        ))
    }
}

/// One decoded datagram.
#[derive(Debug, Clone, PartialEq)]
pub struct Datagram {
    /// FrameNumber.
    pub frame_number: u32,
    /// The object items, in order.
    pub objects: Vec<ViconObject>,
    /// Items of other kinds that were skipped.
    pub skipped_items: usize,
}

fn f64_at(b: &[u8], at: usize) -> f64 {
    let mut a = [0u8; 8];
    a.copy_from_slice(&b[at..at + 8]);
    f64::from_le_bytes(a)
}

/// Decodes one datagram. Never panics, whatever the bytes.
pub fn decode(bytes: &[u8]) -> Result<Datagram, DecodeError> {
    if bytes.len() > MAX_DATAGRAM {
        return Err(DecodeError::Oversized(bytes.len()));
    }
    if bytes.len() < DATAGRAM_HEADER {
        return Err(DecodeError::Truncated("shorter than the 5-byte header"));
    }
    let frame_number = u32::from_le_bytes([bytes[0], bytes[1], bytes[2], bytes[3]]);
    let items = bytes[4] as usize;
    let mut at = DATAGRAM_HEADER;
    let mut objects = Vec::with_capacity(items);
    let mut skipped_items = 0;
    for _ in 0..items {
        if bytes.len() < at + ITEM_HEADER {
            return Err(DecodeError::Truncated("item header past the end"));
        }
        let id = bytes[at];
        let size = u16::from_le_bytes([bytes[at + 1], bytes[at + 2]]);
        at += ITEM_HEADER;
        let end = at + size as usize;
        if bytes.len() < end {
            return Err(DecodeError::Truncated("item data past the end"));
        }
        if id != 0 {
            skipped_items += 1;
            at = end;
            continue;
        }
        if size as usize != OBJECT_DATA {
            return Err(DecodeError::BadItemSize(size));
        }
        let raw = &bytes[at..at + NAME_LEN];
        let len = raw.iter().position(|&c| c == 0).unwrap_or(NAME_LEN);
        let name_bytes = &raw[..len];
        if name_bytes.is_empty()
            || !name_bytes
                .iter()
                .all(|c| c.is_ascii_graphic() || *c == b' ')
        {
            return Err(DecodeError::BadName);
        }
        let name = String::from_utf8_lossy(name_bytes).into_owned();
        let v = |k: usize| f64_at(bytes, at + NAME_LEN + 8 * k);
        let obj = ViconObject {
            translation_mm: [v(0), v(1), v(2)],
            rotation_rad: [v(3), v(4), v(5)],
            name,
        };
        if obj
            .translation_mm
            .iter()
            .chain(&obj.rotation_rad)
            .any(|x| !x.is_finite())
        {
            return Err(DecodeError::NonFinite(obj.name));
        }
        objects.push(obj);
        at = end;
    }
    Ok(Datagram {
        frame_number,
        objects,
        skipped_items,
    })
}

/// Objects per datagram when padding to [`PADDED_SIZE`].
pub const OBJECTS_PER_DATAGRAM: usize =
    (PADDED_SIZE - DATAGRAM_HEADER) / (ITEM_HEADER + OBJECT_DATA);

/// Encodes one frame as Tracker does: as many datagrams as needed, each
/// carrying up to [`OBJECTS_PER_DATAGRAM`] objects and padded to 256 bytes.
/// Names longer than 23 bytes are cut.
pub fn encode_frame(frame_number: u32, objects: &[ViconObject]) -> Vec<Vec<u8>> {
    let mut out = Vec::new();
    for chunk in objects.chunks(OBJECTS_PER_DATAGRAM.max(1)) {
        let mut b = Vec::with_capacity(PADDED_SIZE);
        b.extend_from_slice(&frame_number.to_le_bytes());
        b.push(chunk.len() as u8);
        for o in chunk {
            b.push(0);
            b.extend_from_slice(&(OBJECT_DATA as u16).to_le_bytes());
            let mut name = [0u8; NAME_LEN];
            let n = o.name.len().min(NAME_LEN - 1);
            name[..n].copy_from_slice(&o.name.as_bytes()[..n]);
            b.extend_from_slice(&name);
            for v in o.translation_mm.iter().chain(&o.rotation_rad) {
                b.extend_from_slice(&v.to_le_bytes());
            }
        }
        b.resize(PADDED_SIZE.max(b.len()), 0);
        out.push(b);
    }
    out
}

/// A frame joined from its datagrams.
#[derive(Debug, Clone, PartialEq)]
pub struct AssembledFrame {
    /// FrameNumber.
    pub frame_number: u32,
    /// Every object of the frame (the first copy of a repeated name).
    pub objects: Vec<ViconObject>,
    /// Whether every expected object arrived (otherwise the next frame
    /// began first).
    pub complete: bool,
}

/// Joins the datagrams that carry one FrameNumber. A frame is handed out as
/// soon as every expected object has arrived, or when a datagram of a newer
/// frame arrives. Datagrams of frames already handed out are late and
/// dropped (counted in `late`).
#[derive(Debug, Clone)]
pub struct FrameAssembler {
    expected: Vec<String>,
    /// Position of each expected name (a frame of 100 robots arrives in
    /// 34 datagrams: no scanning every name per datagram).
    index: std::collections::HashMap<String, usize>,
    /// Which expected objects the current frame holds, and how many.
    seen: Vec<bool>,
    seen_count: usize,
    current: Option<AssembledFrame>,
    emitted: Option<u32>,
    /// Datagrams dropped because their frame was already handed out.
    pub late: u64,
}

impl FrameAssembler {
    /// An assembler expecting these object names in every frame.
    pub fn new(expected: Vec<String>) -> Self {
        FrameAssembler {
            index: expected
                .iter()
                .enumerate()
                .map(|(k, n)| (n.clone(), k))
                .collect(),
            seen: vec![false; expected.len()],
            seen_count: 0,
            expected,
            current: None,
            emitted: None,
            late: 0,
        }
    }

    fn is_newer(a: u32, b: u32) -> bool {
        // serial-number arithmetic: tolerates wrap-around of FrameNumber
        a != b && a.wrapping_sub(b) < u32::MAX / 2
    }

    /// The poses of `frame` in the order of the expected names (`None`:
    /// occluded or missing), m and rad, and how many of its objects have a
    /// name that is not expected.
    pub fn poses(&self, frame: &AssembledFrame) -> (Vec<Option<crate::geometry::Pose>>, u64) {
        let mut poses = vec![None; self.expected.len()];
        let mut unknown = 0;
        for o in &frame.objects {
            match self.index.get(&o.name) {
                Some(&k) => poses[k] = o.pose(),
                None => unknown += 1,
            }
        }
        (poses, unknown)
    }

    /// Adds a datagram; returns the frames it completes (0, 1 or 2).
    pub fn push(&mut self, d: Datagram) -> Vec<AssembledFrame> {
        let mut out = Vec::new();
        if let Some(e) = self.emitted {
            if !Self::is_newer(d.frame_number, e)
                && self
                    .current
                    .as_ref()
                    .is_none_or(|c| c.frame_number != d.frame_number)
            {
                // An older or already handed-out frame; a big jump back is a
                // restarted Tracker, which starts afresh.
                if super::mocap::is_late(e, d.frame_number) {
                    self.late += 1;
                    return out;
                }
                self.emitted = None;
            }
        }
        if self
            .current
            .as_ref()
            .is_none_or(|c| c.frame_number != d.frame_number)
        {
            if let Some(prev) = self.current.take() {
                self.emitted = Some(prev.frame_number);
                out.push(prev);
            }
            self.seen.fill(false);
            self.seen_count = 0;
            self.current = Some(AssembledFrame {
                frame_number: d.frame_number,
                objects: Vec::with_capacity(self.expected.len()),
                complete: false,
            });
        }
        let Some(c) = self.current.as_mut() else {
            return out;
        };
        for o in d.objects {
            match self.index.get(&o.name) {
                Some(&k) if !self.seen[k] => {
                    self.seen[k] = true;
                    self.seen_count += 1;
                    c.objects.push(o);
                }
                Some(_) => {} // a repeat within the frame
                None => {
                    if !c.objects.iter().any(|x| x.name == o.name) {
                        c.objects.push(o);
                    }
                }
            }
        }
        let all = self.seen_count == self.expected.len();
        if all {
            let mut c = self.current.take().unwrap();
            c.complete = true;
            self.emitted = Some(c.frame_number);
            out.push(c);
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_pcg::Pcg64;

    fn objects(n: usize) -> Vec<ViconObject> {
        (0..n)
            .map(|k| {
                ViconObject::from_pose(
                    &format!("p{}", 11 + k),
                    &Pose::new(0.1 * k as f64, -0.2, 0.3 * k as f64 - 1.0),
                )
            })
            .collect()
    }

    #[test]
    fn round_trip_and_splitting() {
        let objs = objects(7);
        let dgrams = encode_frame(42, &objs);
        assert_eq!(OBJECTS_PER_DATAGRAM, 3);
        assert_eq!(dgrams.len(), 3);
        assert!(dgrams.iter().all(|d| d.len() == PADDED_SIZE));
        let mut back = Vec::new();
        for d in &dgrams {
            let dec = decode(d).unwrap();
            assert_eq!(dec.frame_number, 42);
            back.extend(dec.objects);
        }
        assert_eq!(back, objs);
        let p = back[2].pose().unwrap();
        assert!(
            (p.x - 0.2).abs() < 1e-12 && (p.y + 0.2).abs() < 1e-12 && (p.theta + 0.4).abs() < 1e-12
        );
    }

    #[test]
    fn documented_layout() {
        let d = encode_frame(
            0x0102_0304,
            &[ViconObject::from_pose("p11", &Pose::new(1.0, 0.0, 0.0))],
        );
        let b = &d[0];
        assert_eq!(&b[0..5], &[0x04, 0x03, 0x02, 0x01, 1]);
        assert_eq!(&b[5..8], &[0, 72, 0]);
        assert_eq!(&b[8..11], b"p11");
        assert_eq!(b[11], 0);
        assert_eq!(f64::from_le_bytes(b[32..40].try_into().unwrap()), 1000.0);
    }

    /// The hex example in docs/protocols.md.
    #[test]
    fn documented_hex_example() {
        let o = ViconObject {
            name: "p11".into(),
            translation_mm: [100.0, -50.0, 0.0],
            rotation_rad: [0.0, 0.0, 0.5],
        };
        let d = encode_frame(1234, &[o]).remove(0);
        let hex: Vec<String> = d[..80].iter().map(|b| format!("{b:02x}")).collect();
        let expect = "d2 04 00 00 01 00 48 00 70 31 31 00 00 00 00 00 \
                      00 00 00 00 00 00 00 00 00 00 00 00 00 00 00 00 \
                      00 00 00 00 00 00 59 40 00 00 00 00 00 00 49 c0 \
                      00 00 00 00 00 00 00 00 00 00 00 00 00 00 00 00 \
                      00 00 00 00 00 00 00 00 00 00 00 00 00 00 e0 3f";
        assert_eq!(
            hex.join(" "),
            expect.split_whitespace().collect::<Vec<_>>().join(" ")
        );
        assert!(d[80..].iter().all(|b| *b == 0) && d.len() == 256);
        let p = decode(&d).unwrap().objects[0].pose().unwrap();
        assert_eq!((p.x, p.y, p.theta), (0.1, -0.05, 0.5));
    }

    #[test]
    fn zeros_are_occluded_and_yaw_is_heading() {
        let z = ViconObject {
            name: "p1".into(),
            translation_mm: [0.0; 3],
            rotation_rad: [0.0; 3],
        };
        assert_eq!(z.pose(), None);
        // flat floor: the heading is RotZ, and mm become m
        let f = ViconObject {
            name: "p1".into(),
            translation_mm: [5.0, -2.0, 30.0],
            rotation_rad: [0.0, 0.0, 1.2],
        };
        let p = f.pose().unwrap();
        assert!(
            (p.theta - 1.2).abs() < 1e-12
                && (p.x - 0.005).abs() < 1e-15
                && (p.y + 0.002).abs() < 1e-15
        );
        // a slight tilt moves the projected heading only slightly
        let t = ViconObject {
            name: "p1".into(),
            translation_mm: [5.0, 0.0, 0.0],
            rotation_rad: [0.05, -0.03, 1.2],
        };
        assert!((t.pose().unwrap().theta - 1.2).abs() < 0.01);
    }

    #[test]
    fn malformed_datagrams_are_errors() {
        let good = encode_frame(1, &objects(2)).remove(0);
        assert!(matches!(decode(&good[..4]), Err(DecodeError::Truncated(_))));
        assert!(matches!(
            decode(&good[..60]),
            Err(DecodeError::Truncated(_))
        ));
        let mut bad = good.clone();
        bad[6] = 71;
        assert!(decode(&bad).is_err());
        let mut bad = good.clone();
        bad[8] = 0xff;
        assert_eq!(decode(&bad), Err(DecodeError::BadName));
        let mut bad = good.clone();
        bad[32..40].copy_from_slice(&f64::NAN.to_le_bytes());
        assert!(matches!(decode(&bad), Err(DecodeError::NonFinite(_))));
        assert!(matches!(
            decode(&vec![0u8; MAX_DATAGRAM + 1]),
            Err(DecodeError::Oversized(_))
        ));
        // unknown item kinds are skipped, padding is ignored
        let mut other = vec![9, 0, 0, 0, 2, 7, 2, 0, 0xaa, 0xbb];
        let obj = &good[5..5 + 75];
        other.extend_from_slice(obj);
        other.resize(256, 0);
        let d = decode(&other).unwrap();
        assert_eq!(d.skipped_items, 1);
        assert_eq!(d.objects.len(), 1);
    }

    /// Fuzz: random byte strings, and every truncation and single-byte
    /// corruption of valid datagrams, decode to a value or an error.
    #[test]
    fn decoder_never_panics() {
        let mut rng = Pcg64::seed_from_u64(99);
        for _ in 0..20_000 {
            let len = rng.random_range(0..400);
            let bytes: Vec<u8> = (0..len).map(|_| rng.random()).collect();
            let _ = decode(&bytes);
        }
        for good in encode_frame(7, &objects(3)) {
            for cut in 0..good.len() {
                let _ = decode(&good[..cut]);
            }
            for _ in 0..2000 {
                let mut b = good.clone();
                let at = rng.random_range(0..b.len());
                b[at] = rng.random();
                let _ = decode(&b);
            }
        }
    }

    #[test]
    fn assembler_joins_frames_and_drops_late_datagrams() {
        let names: Vec<String> = (0..5).map(|k| format!("p{}", 11 + k)).collect();
        let mut a = FrameAssembler::new(names.clone());
        let d: Vec<Datagram> = encode_frame(10, &objects(5))
            .iter()
            .map(|b| decode(b).unwrap())
            .collect();
        assert!(a.push(d[0].clone()).is_empty());
        let done = a.push(d[1].clone());
        assert_eq!(done.len(), 1);
        assert!(done[0].complete && done[0].objects.len() == 5);
        // a repeat of frame 10 is late
        assert!(a.push(d[0].clone()).is_empty());
        assert_eq!(a.late, 1);
        // frame 11 loses its second datagram: it is handed out when 12 begins
        let d11: Vec<Datagram> = encode_frame(11, &objects(5))
            .iter()
            .map(|b| decode(b).unwrap())
            .collect();
        let d12: Vec<Datagram> = encode_frame(12, &objects(5))
            .iter()
            .map(|b| decode(b).unwrap())
            .collect();
        assert!(a.push(d11[0].clone()).is_empty());
        let out = a.push(d12[0].clone());
        assert_eq!(out.len(), 1);
        assert_eq!(out[0].frame_number, 11);
        assert!(!out[0].complete);
        assert_eq!(out[0].objects.len(), 3);
        // frame 12 completes; a datagram of frame 2 is late ...
        assert_eq!(a.push(d12[1].clone()).len(), 1);
        let late_before = a.late;
        let f2: Vec<Datagram> = encode_frame(2, &objects(5))
            .iter()
            .map(|b| decode(b).unwrap())
            .collect();
        assert!(a.push(f2[0].clone()).is_empty());
        assert_eq!(a.late, late_before + 1);
        // ... but after frame 5000, frame 3 is a restarted Tracker: accepted
        let f5000: Vec<Datagram> = encode_frame(5000, &objects(5))
            .iter()
            .map(|b| decode(b).unwrap())
            .collect();
        a.push(f5000[0].clone());
        assert_eq!(a.push(f5000[1].clone()).len(), 1);
        let f3: Vec<Datagram> = encode_frame(3, &objects(5))
            .iter()
            .map(|b| decode(b).unwrap())
            .collect();
        a.push(f3[0].clone());
        let out = a.push(f3[1].clone());
        assert_eq!(out.len(), 1);
        assert_eq!(out[0].frame_number, 3);
        assert_eq!(a.late, late_before + 1);
    }

    #[test]
    fn frame_poses_come_in_configuration_order_with_strangers_counted() {
        let asm = FrameAssembler::new(vec!["a".into(), "b".into(), "c".into()]);
        let frame = AssembledFrame {
            frame_number: 1,
            objects: vec![
                ViconObject::from_pose("c", &Pose::new(0.3, 0.0, 0.0)),
                ViconObject::from_pose("zed", &Pose::new(0.9, 0.0, 0.0)),
                ViconObject::from_pose("a", &Pose::new(0.1, 0.0, 0.0)),
            ],
            complete: false,
        };
        let (poses, unknown) = asm.poses(&frame);
        assert_eq!(unknown, 1);
        assert!((poses[0].unwrap().x - 0.1).abs() < 1e-9);
        assert!(poses[1].is_none(), "b is missing");
        assert!((poses[2].unwrap().x - 0.3).abs() < 1e-9);
    }
}
