//! End to end over real loopback UDP: the sim lab and the station as
//! separate tokio tasks, speaking only the wire formats.

use puzzleswarm::config::{GoalConfig, LabConfig};
use puzzleswarm::drive::WheelCommand;
use puzzleswarm::geometry::Pose;
use puzzleswarm::plan::GoalHeading;
use puzzleswarm::sim::lab::{demo_robots, Lab, LabConfig as SimLabConfig};
use puzzleswarm::wire::vicon;
use std::net::SocketAddr;

mod common;
use common::free_udp_port;

/// A two-robot lab on loopback and a station config that drives it.
async fn setup(starts: &[Pose]) -> (Lab, LabConfig) {
    let mocap_port = free_udp_port();
    let mocap_addr: SocketAddr = format!("127.0.0.1:{mocap_port}").parse().unwrap();
    let mut lab_cfg = SimLabConfig::loopback(mocap_addr, 3, demo_robots(starts, 0, 0));
    lab_cfg.mocap.occlusion = 0.0;
    let lab = Lab::bind(lab_cfg).await.unwrap();
    let goal = GoalConfig {
        shape: format!("line:{}", starts.len()),
        pin_pilots: "none".into(),
        heading: GoalHeading::Fixed(0.0),
        body_side: 0.05,
    };
    let control: SocketAddr = format!("127.0.0.1:{}", free_udp_port()).parse().unwrap();
    let cfg = puzzleswarm::demo::station_config(&lab, goal, control);
    (lab, cfg)
}

/// An easy start: the plumbing is under test here, the controller's
/// robustness in `bench formation`.
const EASY: [Pose; 2] = [Pose::new(0.0, 0.0, 0.0), Pose::new(-0.2, 0.004, 0.02)];

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn station_forms_a_pair_over_loopback_and_drops_bad_datagrams() {
    let (lab, cfg) = setup(&EASY).await;
    let mocap_addr = cfg.network.mocap_listen;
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
    let outcome = puzzleswarm::station::run(&cfg, 40.0, stop_rx)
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

/// A fault from `start` for one second held `robot`: a stop reached it
/// within `stale` + one frame (+ scheduling slack), and nothing but stops
/// until the fault ended (world seconds).
fn held_for_a_second(log: &[(f64, usize, WheelCommand)], robot: usize, start: f64, stale: f64) {
    assert!(
        stopped_by(log, robot, start, start + stale + 0.06),
        "robot {robot} was not stopped in time"
    );
    assert!(
        log.iter()
            .filter(|(t, r, _)| *r == robot && *t > start + stale + 0.06 && *t < start + 0.95)
            .all(|(_, _, c)| c.is_stop()),
        "robot {robot} was driven while held"
    );
}

/// Stops a robot's held command must reach it by `t` (world seconds).
fn stopped_by(log: &[(f64, usize, WheelCommand)], robot: usize, from: f64, to: f64) -> bool {
    log.iter()
        .any(|(t, r, c)| *r == robot && *t >= from && *t <= to && c.is_stop())
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_mocap_blackout_stops_every_robot_and_the_run_resumes() {
    let (lab, cfg) = setup(&EASY).await;
    let paused = lab.mocap_paused.clone();
    lab.record_commands
        .store(true, std::sync::atomic::Ordering::Relaxed);
    let log = lab.command_log.clone();
    let (lab_stop, lab_rx) = tokio::sync::watch::channel(false);
    let t0 = std::time::Instant::now();
    let lab_task = tokio::spawn(lab.run(lab_rx));
    let blackout = tokio::spawn(async move {
        tokio::time::sleep(std::time::Duration::from_millis(500)).await;
        paused.store(true, std::sync::atomic::Ordering::Relaxed);
        let start = t0.elapsed().as_secs_f64();
        tokio::time::sleep(std::time::Duration::from_millis(1000)).await;
        paused.store(false, std::sync::atomic::Ordering::Relaxed);
        start
    });
    let (_stop, stop_rx) = tokio::sync::watch::channel(false);
    let outcome = puzzleswarm::station::run(&cfg, 40.0, stop_rx)
        .await
        .unwrap();
    let start = blackout.await.unwrap();
    lab_stop.send(true).unwrap();
    lab_task.await.unwrap();
    assert!(
        outcome.formed,
        "the run resumes after the blackout: {outcome:?}"
    );
    assert!(
        outcome.stats.blackout_stops >= 3,
        "stops repeat while the stream is gone: {:?}",
        outcome.stats
    );
    let log = log.lock().unwrap().clone();
    for robot in 0..2 {
        held_for_a_second(&log, robot, start, cfg.safety.stale_after);
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_silent_robot_link_holds_its_assembly() {
    let (lab, cfg) = setup(&EASY).await;
    lab.silent.lock().unwrap().push(1);
    lab.record_commands
        .store(true, std::sync::atomic::Ordering::Relaxed);
    let log = lab.command_log.clone();
    let (lab_stop, lab_rx) = tokio::sync::watch::channel(false);
    let lab_task = tokio::spawn(lab.run(lab_rx));
    let (_stop, stop_rx) = tokio::sync::watch::channel(false);
    let outcome = puzzleswarm::station::run(&cfg, 3.0, stop_rx).await.unwrap();
    lab_stop.send(true).unwrap();
    let stats = lab_task.await.unwrap();
    assert!(!outcome.formed);
    assert_eq!(outcome.stats.answers_per_robot[1], 0);
    assert!(outcome.stats.answers_per_robot[0] > 0);
    // robot 0 docks with the silent robot 1: it is held too once the link times out
    let log = log.lock().unwrap().clone();
    let late: Vec<_> = log.iter().filter(|(t, r, _)| *r == 0 && *t > 1.0).collect();
    assert!(
        !late.is_empty() && late.iter().all(|(_, _, c)| c.is_stop()),
        "{late:?}"
    );
    assert!(stats.last_commands.iter().all(|c| c.is_stop()));
}

/// Sends one request to the station's control socket and reads the reply.
async fn ctl(addr: SocketAddr, request: &str) -> serde_json::Value {
    let sock = tokio::net::UdpSocket::bind("127.0.0.1:0").await.unwrap();
    sock.send_to(request.as_bytes(), addr).await.unwrap();
    let mut buf = vec![0u8; 65_536];
    let (len, _) =
        tokio::time::timeout(std::time::Duration::from_secs(2), sock.recv_from(&mut buf))
            .await
            .expect("the station answers")
            .unwrap();
    serde_json::from_slice(&buf[..len]).unwrap()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn ctl_stop_holds_every_robot_until_resume() {
    let (lab, cfg) = setup(&EASY).await;
    lab.record_commands
        .store(true, std::sync::atomic::Ordering::Relaxed);
    let log = lab.command_log.clone();
    let control = cfg.network.control_socket;
    let (lab_stop, lab_rx) = tokio::sync::watch::channel(false);
    let t0 = std::time::Instant::now();
    let lab_task = tokio::spawn(lab.run(lab_rx));
    let (_stop, stop_rx) = tokio::sync::watch::channel(false);
    let station = tokio::spawn(async move { puzzleswarm::station::run(&cfg, 40.0, stop_rx).await });
    tokio::time::sleep(std::time::Duration::from_millis(400)).await;
    let r = ctl(control, "stop").await;
    assert_eq!(r["stopped"], true);
    let stopped_at = t0.elapsed().as_secs_f64();
    tokio::time::sleep(std::time::Duration::from_millis(800)).await;
    let status = ctl(control, "status").await;
    assert_eq!(status["stage"], "form");
    assert_eq!(status["stopped"], true);
    assert_eq!(status["robots"].as_array().unwrap().len(), 2);
    let roles: Vec<&str> = status["robots"]
        .as_array()
        .unwrap()
        .iter()
        .filter_map(|r| r["role"].as_str())
        .collect();
    assert_eq!(roles.len(), 2, "a role per robot while forming: {status}");
    assert!(status["frame_rate_hz"].as_u64().unwrap() > 50, "{status}");
    assert_eq!(ctl(control, "dance").await["ok"], false);
    let resumed_at = t0.elapsed().as_secs_f64();
    assert_eq!(ctl(control, "resume").await["stopped"], false);
    let outcome = station.await.unwrap().unwrap();
    lab_stop.send(true).unwrap();
    lab_task.await.unwrap();
    assert!(outcome.formed, "{outcome:?}");
    let log = log.lock().unwrap().clone();
    for robot in 0..2 {
        let during: Vec<_> = log
            .iter()
            .filter(|(t, r, _)| *r == robot && *t > stopped_at + 0.05 && *t < resumed_at - 0.05)
            .collect();
        assert!(
            !during.is_empty() && during.iter().all(|(_, _, c)| c.is_stop()),
            "robot {robot}"
        );
    }
}

#[test]
fn sigterm_sends_stops_before_exit() {
    let rt = tokio::runtime::Runtime::new().unwrap();
    let (lab, cfg) = rt.block_on(setup(&EASY));
    lab.record_commands
        .store(true, std::sync::atomic::Ordering::Relaxed);
    let log = lab.command_log.clone();
    let (lab_stop, lab_rx) = tokio::sync::watch::channel(false);
    let lab_task = rt.spawn(lab.run(lab_rx));
    let path =
        std::env::temp_dir().join(format!("puzzleswarm-sigterm-{}.toml", std::process::id()));
    std::fs::write(&path, toml::to_string(&cfg).unwrap()).unwrap();
    let recording = path.with_extension("mcap");
    let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_puzzleswarm"))
        .args([
            "run",
            "--config",
            path.to_str().unwrap(),
            "--time-limit",
            "60",
            "--record",
            recording.to_str().unwrap(),
        ])
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    std::thread::sleep(std::time::Duration::from_millis(700));
    let before = log.lock().unwrap().len();
    assert!(before > 0, "the station drove the robots");
    let status = std::process::Command::new("kill")
        .args(["-TERM", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(status.success());
    let exit = child.wait().unwrap();
    let _ = std::fs::remove_file(&path);
    std::thread::sleep(std::time::Duration::from_millis(50));
    lab_stop.send(true).unwrap();
    let stats = rt.block_on(lab_task).unwrap();
    assert!(
        !exit.success(),
        "not formed in 0.7 s: a non-zero exit with the reason"
    );
    let log = log.lock().unwrap().clone();
    for robot in 0..2 {
        let stops = log[before..]
            .iter()
            .filter(|(_, r, c)| *r == robot && c.is_stop())
            .count();
        assert!(stops >= 1, "robot {robot} got no stop after SIGTERM");
    }
    assert!(stats.last_commands.iter().all(|c| c.is_stop()));
    // The recording was finished on the way out and holds the stops.
    use puzzleswarm::record::channels::{CommandCause, Commands};
    use puzzleswarm::record::{Recording, Topic};
    let rec = Recording::read(&recording).unwrap();
    let _ = std::fs::remove_file(&recording);
    assert!(rec.unfinished.is_none(), "{:?}", rec.unfinished);
    let shutdown: Vec<Commands> = rec
        .on(Topic::Commands)
        .map(|m| Recording::decode::<Commands>(m).unwrap())
        .filter(|c| c.cause == CommandCause::Shutdown)
        .collect();
    assert!(shutdown.len() >= 3, "stops repeated on the way out");
    assert!(shutdown
        .iter()
        .all(|c| c.wheel_commands().iter().all(|w| w.is_stop())));
}

fn free_tcp_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

/// A robot on the legacy TCP firmware, played by a bridge: it connects to
/// the station from `source` and relays command lines to the simulated
/// robot's UDP address, and its answers back. After `drop_after` it drops
/// the connection once and reconnects `pause` later.
async fn tcp_robot(
    source: std::net::IpAddr,
    station: SocketAddr,
    sim_robot: SocketAddr,
    drop_after: Option<std::time::Duration>,
    pause: std::time::Duration,
) {
    use tokio::io::{AsyncBufReadExt, AsyncWriteExt};
    let udp = tokio::net::UdpSocket::bind("127.0.0.1:0").await.unwrap();
    let mut dropped = false;
    let start = tokio::time::Instant::now();
    loop {
        let sock = tokio::net::TcpSocket::new_v4().unwrap();
        sock.bind(SocketAddr::new(source, 0)).unwrap();
        let Ok(stream) = sock.connect(station).await else {
            tokio::time::sleep(std::time::Duration::from_millis(20)).await;
            continue;
        };
        let (read, mut write) = stream.into_split();
        let mut lines = tokio::io::BufReader::new(read).lines();
        let mut buf = [0u8; 64];
        loop {
            let deadline = drop_after.filter(|_| !dropped).map(|d| start + d);
            tokio::select! {
                line = lines.next_line() => {
                    let Ok(Some(line)) = line else { return };
                    udp.send_to(format!("{line}\n").as_bytes(), sim_robot).await.unwrap();
                }
                r = udp.recv_from(&mut buf) => {
                    let (len, _) = r.unwrap();
                    if write.write_all(&buf[..len]).await.is_err() {
                        return;
                    }
                }
                _ = async { tokio::time::sleep_until(deadline.unwrap()).await }, if deadline.is_some() => {
                    dropped = true;
                    break; // drop the connection
                }
            }
        }
        drop(lines);
        drop(write);
        tokio::time::sleep(pause).await;
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn legacy_tcp_robots_connect_drop_and_reconnect() {
    let (lab, mut cfg) = setup(&EASY).await;
    let sim_addrs = lab.robot_addresses();
    let tcp: SocketAddr = format!("127.0.0.1:{}", free_tcp_port()).parse().unwrap();
    cfg.network.transport = puzzleswarm::config::Transport::TcpLegacy;
    cfg.network.tcp_listen = tcp;
    let sources: Vec<std::net::IpAddr> =
        vec!["127.0.0.11".parse().unwrap(), "127.0.0.12".parse().unwrap()];
    for (r, ip) in cfg.robots.iter_mut().zip(&sources) {
        r.address = SocketAddr::new(*ip, 47000);
    }
    let (lab_stop, lab_rx) = tokio::sync::watch::channel(false);
    let lab_task = tokio::spawn(lab.run(lab_rx));
    // robot 1 connects late (after robot 0), drops at 0.8 s and is back 0.3 s later
    let r0 = tokio::spawn(tcp_robot(
        sources[0],
        tcp,
        sim_addrs[0],
        None,
        std::time::Duration::ZERO,
    ));
    let r1 = tokio::spawn(async move {
        tokio::time::sleep(std::time::Duration::from_millis(200)).await;
        tcp_robot(
            sources[1],
            tcp,
            sim_addrs[1],
            Some(std::time::Duration::from_millis(800)),
            std::time::Duration::from_millis(300),
        )
        .await
    });
    // a stranger connects too and is refused
    let stranger = tokio::spawn(async move {
        tokio::time::sleep(std::time::Duration::from_millis(100)).await;
        let s = tokio::net::TcpSocket::new_v4().unwrap();
        s.bind("127.0.0.99:0".parse().unwrap()).unwrap();
        let _ = s.connect(tcp).await;
    });
    let (_stop, stop_rx) = tokio::sync::watch::channel(false);
    let outcome = puzzleswarm::station::run(&cfg, 40.0, stop_rx)
        .await
        .unwrap();
    tokio::time::sleep(std::time::Duration::from_millis(50)).await;
    lab_stop.send(true).unwrap();
    let stats = lab_task.await.unwrap();
    r0.abort();
    r1.abort();
    stranger.abort();
    assert!(outcome.formed, "{outcome:?}");
    assert!(outcome.stats.answers_per_robot.iter().all(|a| *a > 0));
    assert!(
        stats.last_commands.iter().all(|c| c.is_stop()),
        "{:?}",
        stats.last_commands
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_stale_robot_stops_the_driving_assembly_until_it_is_seen_again() {
    let (lab, mut cfg) = setup(&EASY).await;
    cfg.mission = toml::from_str(
        r#"
        [[stage]]
        kind = "form"
        [[stage]]
        kind = "drive"
        distance_m = 0.4
        "#,
    )
    .unwrap();
    let control = cfg.network.control_socket;
    let hidden = lab.hidden.clone();
    lab.record_commands
        .store(true, std::sync::atomic::Ordering::Relaxed);
    let log = lab.command_log.clone();
    let (lab_stop, lab_rx) = tokio::sync::watch::channel(false);
    let t0 = std::time::Instant::now();
    let lab_task = tokio::spawn(lab.run(lab_rx));
    // Once the drive is under way, robot 1's markers vanish for 1 s.
    let occlusion = tokio::spawn(async move {
        loop {
            tokio::time::sleep(std::time::Duration::from_millis(50)).await;
            if ctl(control, "status").await["stage"] == "drive" {
                break;
            }
            assert!(t0.elapsed().as_secs() < 30, "the drive never started");
        }
        tokio::time::sleep(std::time::Duration::from_millis(500)).await;
        hidden.lock().unwrap().push(1);
        let start = t0.elapsed().as_secs_f64();
        tokio::time::sleep(std::time::Duration::from_millis(1000)).await;
        hidden.lock().unwrap().clear();
        start
    });
    let (_stop, stop_rx) = tokio::sync::watch::channel(false);
    let outcome = puzzleswarm::station::run(&cfg, 40.0, stop_rx)
        .await
        .unwrap();
    let start = occlusion.await.unwrap();
    lab_stop.send(true).unwrap();
    lab_task.await.unwrap();
    assert!(
        outcome.mission_done,
        "{:?} {:#?}",
        outcome.failure, outcome.stages
    );
    let drive = &outcome.stages[1];
    let end = drive.ended_at.unwrap();
    assert!(end > start + 1.0, "the drive outlasted the occlusion");
    let moved = drive.displacement_m.unwrap();
    assert!((moved - 0.4).abs() <= 0.04, "drove {moved} m");
    assert_eq!(drive.broken_pairs, 0);
    let log = log.lock().unwrap().clone();
    for robot in 0..2 {
        // the seen robot is held with its stale partner
        held_for_a_second(&log, robot, start, cfg.safety.stale_after);
        // and driven again once it is seen
        assert!(
            log.iter()
                .any(|(t, r, c)| *r == robot && *t > start + 1.0 && !c.is_stop()),
            "robot {robot} never resumed"
        );
    }
}
