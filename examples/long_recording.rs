//! Times `puzzleswarm render` on a long run: writes a synthetic 10-minute,
//! 9-robot recording at 100 Hz (raw Vicon datagrams, frames, the Foxglove
//! scene at 10 Hz, ticks with 8 goal pairs, command rounds: the messages the
//! station writes) and renders it to SVG and HTML.
//!
//! `cargo run --release --example long_recording [MINUTES]`

use puzzleswarm::control::configuration::PairReport;
use puzzleswarm::control::qp::QpStatus;
use puzzleswarm::control::{PairPhase, TickReport};
use puzzleswarm::drive::WheelCommand;
use puzzleswarm::geometry::Pose;
use puzzleswarm::record::channels::{
    scene_update, CommandCause, Commands, PoseFrame, RawDatagram, TickMessage,
};
use puzzleswarm::record::{Recorder, Topic};
use puzzleswarm::wire::vicon;
use std::time::Instant;

fn main() {
    let minutes: f64 = std::env::args()
        .nth(1)
        .and_then(|a| a.parse().ok())
        .unwrap_or(10.0);
    let mut cfg = puzzleswarm::config::LabConfig::from_toml(
        &std::fs::read_to_string("config/default.toml").expect("run from the repository"),
    )
    .unwrap();
    cfg.goal.shape = "mesh:3,3,3".into();
    cfg.goal.pin_pilots = "none".into();
    cfg.robots = (0..9)
        .map(|k| puzzleswarm::config::RobotConfig {
            name: format!("p{}", 11 + k),
            kind: puzzleswarm::robot::RobotKind::NonPilot,
            address: format!("127.0.0.{}:47000", 11 + k).parse().unwrap(),
            calibration: None,
            region: None,
        })
        .collect();
    cfg.mission = Default::default();
    cfg.validate().unwrap();
    let names: Vec<String> = cfg.robots.iter().map(|r| r.name.clone()).collect();
    let path = std::env::temp_dir().join("puzzleswarm-long.mcap");
    let rec = Recorder::create(&path, puzzleswarm::record::RunMetadata::new("run", &cfg)).unwrap();
    let frames = (minutes * 60.0 * 100.0) as usize;
    let t0 = Instant::now();
    for f in 0..frames {
        let t = f as f64 * 0.01;
        let poses: Vec<Option<Pose>> = (0..9)
            .map(|k| {
                let a = 0.05 * t + k as f64;
                Some(Pose::new(0.3 * a.cos() + 0.01 * k as f64, 0.3 * a.sin(), a))
            })
            .collect();
        let objects: Vec<vicon::ViconObject> = poses
            .iter()
            .zip(&names)
            .filter_map(|(p, n)| p.map(|p| vicon::ViconObject::from_pose(n, &p)))
            .collect();
        for d in vicon::encode_frame(f as u32, &objects) {
            let raw = RawDatagram {
                t,
                source: "127.0.0.1:40000".into(),
                data: puzzleswarm::record::reader::encode_base64(&d),
                queued: false,
                mocap: Default::default(),
            };
            rec.record(Topic::MocapRaw, t, &raw);
        }
        rec.record(
            Topic::MocapFrame,
            t,
            &PoseFrame::new(t, f as u32, true, &names, &poses),
        );
        if f % 10 == 0 {
            let kinds = vec![puzzleswarm::robot::RobotKind::NonPilot; 9];
            let body = puzzleswarm::geometry::RobotBody::default();
            let scene = scene_update(
                rec.log_time(t),
                &names,
                &kinds,
                &body,
                &poses,
                &Default::default(),
            );
            rec.record(Topic::Scene, t, &scene);
        }
        let report = TickReport {
            dt: 0.01,
            pairs: (0..8)
                .map(|k| PairReport {
                    robots: [k, k + 1],
                    phase: if (f / 3000 + k) % 3 == 0 {
                        PairPhase::Executing
                    } else {
                        PairPhase::Connected
                    },
                    contact_error: 0.001 + 0.1 * ((t + k as f64).sin().abs()),
                    heading_error: 0.0,
                    approach: None,
                    retries: 0,
                    pilot: None,
                    target: None,
                })
                .collect(),
            busy: vec![false; 9],
            completed: Vec::new(),
            started: Vec::new(),
            broken: Vec::new(),
            released: Vec::new(),
            reassigned: Vec::new(),
            qp_status: QpStatus::Solved,
            qp_fallback: false,
            qp_iterations: 8,
            qp_solve_time_s: 50e-6,
            maintained: 8,
            maintained_violations: 0,
            formed: false,
            roles: vec![puzzleswarm::control::Role::InPlace; 9],
        };
        let holds = vec![None; 9];
        rec.record(
            Topic::Tick,
            t,
            &TickMessage {
                t,
                stage: "form",
                tick_time_s: 150e-6,
                holds: &holds,
                start_up_pwm: &[65; 9],
                report: &report,
            },
        );
        rec.record(
            Topic::Commands,
            t,
            &Commands::new(
                t,
                CommandCause::Tick,
                &names,
                &[WheelCommand {
                    left: 80,
                    right: 90,
                }; 9],
            ),
        );
        if f % 100 == 0 {
            std::thread::sleep(std::time::Duration::from_millis(4)); // let the writer keep up
        }
    }
    let summary = rec.finish();
    println!(
        "wrote {} ({} messages, {} dropped) in {:.1} s",
        path.display(),
        summary.messages,
        summary.dropped,
        t0.elapsed().as_secs_f64()
    );
    for (html, out) in [(false, "svg"), (true, "html")] {
        let out = path.with_extension(out);
        let t0 = Instant::now();
        puzzleswarm::report::render_file(&path, &out, html).unwrap();
        println!(
            "render {}: {:.2} s ({} kB)",
            out.display(),
            t0.elapsed().as_secs_f64(),
            std::fs::metadata(&out).map(|m| m.len() / 1000).unwrap_or(0)
        );
    }
}
