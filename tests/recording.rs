//! Recordings: the committed streams in `tests/data` (written by
//! `cargo run --release --example record_fixtures`) replayed through the
//! station's pipeline, a recording process killed with SIGKILL and read
//! back, and a recording's failures.

use puzzleswarm::record::channels::{CommandCause, Commands, Event, EventKind};
use puzzleswarm::record::{Recording, Topic};
use puzzleswarm::replay::{replay, Pace};
use std::path::{Path, PathBuf};

mod common;

#[path = "support/line2_blackout.rs"]
mod line2_blackout;
use line2_blackout::record_line2_with_blackout;

fn data(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data")
        .join(name)
}

fn tmp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("puzzleswarm-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

/// The recording holds a blackout event, and only stops were sent from it
/// until the stream came back; returns the gap's start and end, s.
fn assert_stops_during_the_blackout(rec: &Recording) -> (f64, f64) {
    let events: Vec<Event> = rec
        .on(Topic::Event)
        .map(|m| Recording::decode(m).unwrap())
        .collect();
    let start = events
        .iter()
        .find(|e| e.kind == EventKind::Blackout)
        .expect("blackout event")
        .t;
    let back = events
        .iter()
        .find(|e| e.kind == EventKind::StreamBack)
        .expect("stream-back event")
        .t;
    assert!(
        back - start > 0.5,
        "the gap lasted about 1 s minus stale_ms: {start}..{back}"
    );
    let rounds: Vec<Commands> = rec
        .on(Topic::Commands)
        .map(|m| Recording::decode(m).unwrap())
        .collect();
    let during: Vec<&Commands> = rounds
        .iter()
        .filter(|c| c.t >= start && c.t < back)
        .collect();
    assert!(during.len() >= 3, "stops repeat while the stream is gone");
    assert!(during.iter().all(
        |c| c.cause == CommandCause::Blackout && c.wheel_commands().iter().all(|w| w.is_stop())
    ));
    (start, back)
}

/// A run recorded by this build replays through this build's pipeline to
/// the same outcome with the same commands, blackout stops included; a
/// changed gain is caught at the first tick it changes.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_recorded_run_replays_with_identical_commands() {
    let path = tmp("line2-blackout-fresh.mcap");
    let out = record_line2_with_blackout(&path).await;
    assert!(out.formed, "{out:?}");
    let rec = Recording::read(&path).unwrap();
    let (start, back) = assert_stops_during_the_blackout(&rec);
    let r = replay(&rec, None, Pace::Fast, true).unwrap();
    assert!(
        r.outcome.formed,
        "the run resumed and completed: {:?}",
        r.outcome
    );
    assert_eq!(r.first_difference, None);
    assert!(r.recorded_ticks > 100);
    assert_eq!(r.ticks_compared, r.recorded_ticks);
    assert!(r.blackout_rounds >= 3, "{r:?}");
    assert!(r
        .blackout_times
        .iter()
        .all(|t| *t > start - 0.05 && *t < back + 0.05));

    let mut cfg = rec.config().unwrap();
    cfg.control.align.k_rho *= 1.5;
    let r = replay(&rec, Some(&cfg), Pace::Fast, true).unwrap();
    let d = r
        .first_difference
        .expect("a different gain gives different commands");
    assert_ne!(d.recorded, d.replayed);
    assert_eq!(
        r.ticks_compared,
        d.tick + 1,
        "the check stops at the first difference"
    );
}

/// The committed recordings were made by an earlier build: they still read,
/// and replay through this one to the end (`--check` compares against that
/// build's commands, so it may stop at a first difference, but never errs).
#[test]
fn recordings_of_earlier_builds_still_read_and_replay() {
    for name in ["mesh22-formed.mcap", "line2-blackout.mcap"] {
        let rec = Recording::read(&data(name)).unwrap();
        assert!(rec.unfinished.is_none(), "{name}");
        assert!(rec.config().is_ok(), "{name}");
        let whole = replay(&rec, None, Pace::Fast, false).unwrap();
        assert!(whole.recorded_ticks > 100, "{name}: {whole:?}");
        let r = replay(&rec, None, Pace::Fast, true).unwrap();
        assert!(r.ticks_compared >= 1, "{name}: {r:?}");
        if let Some(d) = &r.first_difference {
            assert_eq!(r.ticks_compared, d.tick + 1, "{name}");
        }
    }
    assert_stops_during_the_blackout(&Recording::read(&data("line2-blackout.mcap")).unwrap());
}

#[test]
fn info_summarises_a_recording() {
    let rec = Recording::read(&data("mesh22-formed.mcap")).unwrap();
    let i = rec.info().unwrap();
    assert_eq!(i.command, "demo");
    assert!(i.finished);
    assert_eq!(i.robots, ["p11", "p12", "p13", "p14"]);
    assert!(i.frames > 100 && i.ticks == i.frames);
    assert!((i.frame_rate_hz - 100.0).abs() < 5.0, "{}", i.frame_rate_hz);
    assert_eq!(i.stages, ["form", "done"]);
    assert_eq!(i.events.get("stage-done"), Some(&1));
    assert_eq!(i.events.get("mission-done"), Some(&1));
}

#[test]
fn a_file_that_is_not_mcap_is_a_clear_error() {
    let p = tmp("not.mcap");
    std::fs::write(&p, b"hello, this is not an MCAP file at all").unwrap();
    let e = Recording::read(&p).unwrap_err().to_string();
    assert!(e.contains("not a readable MCAP recording"), "{e}");
    let e = Recording::read(&tmp("missing.mcap"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("cannot read"), "{e}");
}

#[test]
fn an_unwritable_recording_path_fails_before_the_run_starts() {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_puzzleswarm"))
        .args([
            "demo",
            "--record",
            "/proc/puzzleswarm/no/run.mcap",
            "--time-limit",
            "5",
        ])
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("cannot record to /proc/puzzleswarm/no/run.mcap"),
        "{err}"
    );
}

#[test]
fn a_recording_killed_with_sigkill_reads_back_and_recovers() {
    let path = tmp("killed.mcap");
    let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_puzzleswarm"))
        .args(["demo", "--seed", "6", "--time-limit", "60", "--record"])
        .arg(&path)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    std::thread::sleep(std::time::Duration::from_millis(3000));
    child.kill().unwrap(); // SIGKILL on Unix: no chance to finish the file
    child.wait().unwrap();

    let rec = Recording::read(&path).unwrap();
    assert!(rec.unfinished.is_some(), "no footer after SIGKILL");
    let frames = rec.on(Topic::MocapFrame).count();
    // The mocap streams at 100 Hz for about 3 s; chunks are flushed every
    // 0.5 s, so all but the last fraction of a second is there.
    assert!(frames > 150, "only {frames} frames salvaged");
    assert!(rec.config().is_ok(), "the run's metadata is written first");

    let fixed = tmp("killed.recovered.mcap");
    let n = rec.write_copy(&fixed).unwrap();
    let again = Recording::read(&fixed).unwrap();
    assert!(again.unfinished.is_none());
    assert_eq!(again.messages.len(), n);
    assert_eq!(again.messages, rec.messages);
    // The salvaged prefix replays with the recorded commands.
    let r = replay(&again, None, Pace::Fast, true).unwrap();
    assert_eq!(r.first_difference, None);
    assert!(r.ticks_compared > 100);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn record_mode_records_the_mocap_stream_and_sends_nothing() {
    use puzzleswarm::geometry::Pose;
    use puzzleswarm::sim::lab::{Lab, LabConfig};
    let port = std::net::UdpSocket::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    let mocap: std::net::SocketAddr = format!("127.0.0.1:{port}").parse().unwrap();
    let starts = [Pose::new(0.0, 0.0, 0.0), Pose::new(0.1, 0.0, 0.0)];
    let robots = puzzleswarm::sim::lab::demo_robots(&starts, 0, 0);
    let lab = Lab::bind(LabConfig::loopback(mocap, 1, robots))
        .await
        .unwrap();
    lab.record_commands
        .store(true, std::sync::atomic::Ordering::Relaxed);
    let log = lab.command_log.clone();
    let goal = puzzleswarm::config::GoalConfig {
        shape: "line:2".into(),
        pin_pilots: "none".into(),
        heading: puzzleswarm::plan::GoalHeading::Fixed(0.0),
        body_side: 0.05,
    };
    let cfg = puzzleswarm::demo::station_config(&lab, goal, "127.0.0.1:0".parse().unwrap());
    let (lab_stop, lab_rx) = tokio::sync::watch::channel(false);
    let lab_task = tokio::spawn(lab.run(lab_rx));
    let path = tmp("record-mode.mcap");
    let rec = puzzleswarm::record::Recorder::create(
        &path,
        puzzleswarm::record::RunMetadata::new("record", &cfg),
    )
    .unwrap();
    let (_stop, stop_rx) = tokio::sync::watch::channel(false);
    let (stats, summary) = puzzleswarm::station::record_mocap(&cfg, rec, Some(1.0), stop_rx)
        .await
        .unwrap();
    lab_stop.send(true).unwrap();
    lab_task.await.unwrap();
    assert!(summary.unwrap().error.is_none());
    assert!(stats.frames > 50, "{stats:?}");
    assert!(log.lock().unwrap().is_empty(), "record mode sent commands");
    let rec = Recording::read(&path).unwrap();
    let i = rec.info().unwrap();
    assert_eq!(i.command, "record");
    assert_eq!(i.robots, ["p11", "p12"]);
    assert!(
        i.frames > 50 && i.ticks == 0 && i.command_rounds == 0,
        "{i:?}"
    );
    assert_eq!(i.datagrams as u64, stats.datagrams);
}

/// A mocap stream that arrives in bursts faster than the station ticks:
/// the station ticks only on the newest waiting frame, every frame is
/// either ticked or counted as skipped, and the recording replays with
/// identical commands (it says which datagrams were queued).
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_station_behind_the_stream_skips_frames_and_replays_exactly() {
    use puzzleswarm::geometry::Pose;
    use puzzleswarm::wire::vicon;
    let port = common::free_udp_port;
    let (mocap, control, robot_port) = (port(), port(), port());
    let cfg = puzzleswarm::config::LabConfig::from_toml(&format!(
        r#"
[network]
mocap_listen = "127.0.0.1:{mocap}"
mocap_allow = ["127.0.0.1"]
control_socket = "127.0.0.1:{control}"

[goal]
shape = "line:2"

[[robot]]
name = "p11"
kind = "non-pilot"
address = "127.0.0.11:{robot_port}"

[[robot]]
name = "p12"
kind = "non-pilot"
address = "127.0.0.12:{robot_port}"
"#
    ))
    .unwrap();
    let path = tmp("behind.mcap");
    let rec = puzzleswarm::record::Recorder::create(
        &path,
        puzzleswarm::record::RunMetadata::new("run", &cfg),
    )
    .unwrap();
    let sender = tokio::spawn(async move {
        let sock = tokio::net::UdpSocket::bind("127.0.0.1:0").await.unwrap();
        let to: std::net::SocketAddr = format!("127.0.0.1:{mocap}").parse().unwrap();
        let mut n = 1u32;
        loop {
            // a burst of 20 frames back to back, then a pause
            for _ in 0..20 {
                let objects = [
                    vicon::ViconObject::from_pose("p11", &Pose::new(0.05, 0.0, 0.0)),
                    vicon::ViconObject::from_pose(
                        "p12",
                        &Pose::new(-0.2 - 1e-4 * n as f64, 0.01, 0.1),
                    ),
                ];
                for d in vicon::encode_frame(n, &objects) {
                    let _ = sock.send_to(&d, to).await;
                }
                n += 1;
            }
            tokio::time::sleep(std::time::Duration::from_millis(30)).await;
        }
    });
    let (_stop, stop_rx) = tokio::sync::watch::channel(false);
    let live = puzzleswarm::station::run_recorded(&cfg, 1.5, Some(rec), stop_rx)
        .await
        .unwrap();
    sender.abort();
    let s = &live.stats;
    assert!(s.skipped_frames > 0, "{s:?}");
    assert!(s.ticks > 0, "{s:?}");
    assert_eq!(s.frames, s.ticks + s.skipped_frames, "{s:?}");

    let rec = Recording::read(&path).unwrap();
    let r = replay(&rec, None, Pace::Fast, true).unwrap();
    assert!(r.first_difference.is_none(), "{:?}", r.first_difference);
    assert_eq!(r.ticks_compared, r.recorded_ticks);
    assert_eq!(r.outcome.stats.skipped_frames, s.skipped_frames);
    let _ = std::fs::remove_file(&path);
}
