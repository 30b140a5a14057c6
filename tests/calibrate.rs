//! Calibration end to end over loopback: the sim lab with known per-robot
//! motor constants, `station::calibrate_sweep` recording to a file, and the
//! fit reading it back. Short sweeps (a few PWM levels, ~1 s holds) keep the
//! tests near 30 s; the tests run in parallel.

use puzzleswarm::calibrate::{self, CalibrateError, SweepConfig};
use puzzleswarm::config::GoalConfig;
use puzzleswarm::geometry::Pose;
use puzzleswarm::plan::GoalHeading;
use puzzleswarm::record::{Recorder, Recording};
use puzzleswarm::robot::RobotKind;
use puzzleswarm::sim::lab::{demo_robots, Lab, LabConfig as SimLabConfig};
use puzzleswarm::sim::Plant;
use puzzleswarm::station::StationOutcome;
use std::net::SocketAddr;
use std::path::PathBuf;

mod common;
use common::free_udp_port;

fn out_path(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("puzzleswarm-calibrate-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(format!("{name}.mcap"))
}

/// Runs a sweep of one robot of `kind` with the true `plant` in a loopback
/// lab (`hidden`: the mocap never shows it), for at most `time_limit` s;
/// returns the outcome and the recording.
async fn sweep(
    name: &str,
    kind: RobotKind,
    plant: Plant,
    sweep: SweepConfig,
    time_limit: f64,
    hidden: bool,
) -> (StationOutcome, Recording) {
    let mocap: SocketAddr = format!("127.0.0.1:{}", free_udp_port()).parse().unwrap();
    let pilots = usize::from(kind == RobotKind::Pilot);
    let mut robots = demo_robots(&[Pose::new(0.05, -0.1, 0.4)], pilots, 0);
    robots[0].plant = Some(plant);
    let lab = Lab::bind(SimLabConfig::loopback(mocap, 11, robots))
        .await
        .unwrap();
    if hidden {
        lab.hidden.lock().unwrap().push(0);
    }
    let goal = GoalConfig {
        shape: "line:1".into(),
        pin_pilots: "none".into(),
        heading: GoalHeading::Fixed(0.0),
        body_side: 0.05,
    };
    let control: SocketAddr = format!("127.0.0.1:{}", free_udp_port()).parse().unwrap();
    let mut cfg = puzzleswarm::demo::station_config(&lab, goal, control);
    cfg.safety.arena = Some([[-1.0, -1.0], [1.0, 1.0]]);
    cfg.calibrate = sweep;
    let robot = cfg.robots[0].name.clone();
    let path = out_path(name);
    let meta =
        puzzleswarm::record::RunMetadata::new(calibrate::SWEEP_COMMAND, &cfg).with_robot(&robot);
    let recorder = Recorder::create(&path, meta).unwrap();
    let (lab_stop, lab_rx) = tokio::sync::watch::channel(false);
    let lab_task = tokio::spawn(lab.run(lab_rx));
    let (_stop, stop_rx) = tokio::sync::watch::channel(false);
    let outcome =
        puzzleswarm::station::calibrate_sweep(&cfg, &robot, time_limit, Some(recorder), stop_rx)
            .await
            .unwrap();
    lab_stop.send(true).unwrap();
    let lab_stats = lab_task.await.unwrap();
    assert!(
        lab_stats.last_commands.iter().all(|c| c.is_stop()),
        "the robot was left driving: {:?}",
        lab_stats.last_commands
    );
    (outcome, Recording::read(&path).unwrap())
}

/// A short sweep: a start-up ramp around M_min, a 2 × 3 grid.
fn short_sweep(startup: [i32; 2], means: Vec<i32>, differences: Vec<i32>) -> SweepConfig {
    SweepConfig {
        means,
        differences,
        hold_s: 1.0,
        startup_from: startup[0],
        startup_to: startup[1],
        startup_step: 5,
        startup_hold_s: 0.5,
        rest_s: 0.25,
        settle_s: 0.2,
        ..SweepConfig::default()
    }
}

fn assert_recovers(fit: &calibrate::CalibrationFit, plant: &Plant) {
    let rel = |a: f64, b: f64| (a / b - 1.0).abs();
    let c = &fit.calibration;
    assert!(
        rel(c.k_v, plant.k_v) < 0.05,
        "k_v {} vs {}\n{}",
        c.k_v,
        plant.k_v,
        fit.summary()
    );
    assert!(
        rel(c.k_omega, plant.k_omega) < 0.05,
        "k_omega {} vs {}\n{}",
        c.k_omega,
        plant.k_omega,
        fit.summary()
    );
    assert!(
        (c.m_min - plant.m_min).abs() <= 10,
        "m_min {} vs {}\n{}",
        c.m_min,
        plant.m_min,
        fit.summary()
    );
    assert_eq!(c.swap_wheels, plant.swapped_leads, "{}", fit.summary());
    assert!(fit.region.validate().is_ok(), "{:?}", fit.region);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn sweep_and_fit_recover_a_non_pilot() {
    // 17 % faster, 15 % slower turning and a lower start-up than the paper's
    let plant = Plant {
        k_v: 0.0007,
        k_omega: 0.012,
        m_min: 48,
        gain: [1.0, 1.0],
        swapped_leads: false,
    };
    let cfg = short_sweep([30, 70], vec![100, 160], vec![0, 60, -60]);
    let (outcome, rec) = sweep("non-pilot", RobotKind::NonPilot, plant, cfg, 60.0, false).await;
    assert!(outcome.mission_done, "{outcome:?}");
    let fit = calibrate::fit(&rec, Some("p11")).unwrap();
    assert_recovers(&fit, &plant);
    // the picture draws every step
    let svg = calibrate::picture::svg(&fit).unwrap();
    assert!(
        svg.matches("<circle").count() >= 3 * fit.steps.len(),
        "{}",
        svg.len()
    );
    // replaying the recording gives the same commands
    let r = puzzleswarm::replay::replay(&rec, None, puzzleswarm::replay::Pace::Fast, true).unwrap();
    assert!(r.first_difference.is_none(), "{:?}", r.first_difference);
    assert!(r.ticks_compared > 100);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn sweep_and_fit_recover_a_pilot_with_swapped_leads() {
    let plant = Plant {
        k_v: 0.0021,
        k_omega: 0.0037,
        m_min: 57,
        gain: [1.0, 1.0],
        swapped_leads: true,
    };
    let cfg = short_sweep([40, 80], vec![100, 150], vec![0, 60, -60]);
    let (outcome, rec) = sweep("pilot", RobotKind::Pilot, plant, cfg, 60.0, false).await;
    assert!(outcome.mission_done, "{outcome:?}");
    let fit = calibrate::fit(&rec, None).unwrap();
    assert_eq!(fit.kind, RobotKind::Pilot);
    assert_recovers(&fit, &plant);
}

fn tiny_sweep() -> SweepConfig {
    short_sweep([30, 40], vec![100], vec![0, 60])
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn fit_refuses_a_robot_that_never_moved() {
    let stuck = Plant {
        k_v: 0.0006,
        k_omega: 0.0142,
        m_min: 250,
        gain: [1.0, 1.0],
        swapped_leads: false,
    };
    let (outcome, rec) = sweep(
        "stuck",
        RobotKind::NonPilot,
        stuck,
        tiny_sweep(),
        30.0,
        false,
    )
    .await;
    assert!(outcome.mission_done, "{outcome:?}");
    let e = calibrate::fit(&rec, None).unwrap_err();
    assert!(matches!(e, CalibrateError::TooLittleMotion { .. }), "{e}");
    assert!(e.to_string().contains("too little motion"), "{e}");
}

fn paper_non_pilot() -> Plant {
    Plant {
        k_v: 0.0006,
        k_omega: 0.0142,
        m_min: 65,
        gain: [1.0, 1.0],
        swapped_leads: false,
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn fit_refuses_an_unseen_robot_and_a_sweep_cut_short() {
    let (unseen, cut) = tokio::join!(
        sweep(
            "unseen",
            RobotKind::NonPilot,
            paper_non_pilot(),
            tiny_sweep(),
            2.0,
            true
        ),
        sweep(
            "cut",
            RobotKind::NonPilot,
            paper_non_pilot(),
            tiny_sweep(),
            3.0,
            false
        ),
    );
    assert!(!unseen.0.mission_done);
    let e = calibrate::fit(&unseen.1, None).unwrap_err();
    assert!(matches!(e, CalibrateError::NotSeen { .. }), "{e}");
    assert!(e.to_string().contains("`p11`"), "{e}");

    assert!(!cut.0.mission_done);
    let (done, planned) = cut.0.sweep_steps.unwrap();
    assert!(done < planned, "{done}/{planned}");
    let e = calibrate::fit(&cut.1, None).unwrap_err();
    assert!(matches!(e, CalibrateError::CutShort { .. }), "{e}");
    assert!(
        e.to_string().contains(&format!("of {planned} steps")),
        "{e}"
    );

    // and a recording of something else is not a sweep
    let fixture = Recording::read(std::path::Path::new("tests/data/mesh22-formed.mcap")).unwrap();
    let e = calibrate::fit(&fixture, None).unwrap_err();
    assert!(matches!(e, CalibrateError::NotASweep { .. }), "{e}");
}
