//! The ground-station daemon's I/O: the only place with sockets and a clock.
//!
//! One task moves bytes and time between the wire and the pure core:
//! Vicon datagrams → `wire::vicon` → `FrameAssembler` → `safety::Supervisor`
//! → `ConfigurationController::tick` → Eq. 10 → `wire::command` → robots.
//! Between frames it watches for a mocap blackout (every robot stopped,
//! repeatedly); on shutdown it sends stops to every robot several times.
//!
//! This first version runs the `form` stage, over UDP or the legacy TCP
//! transport (`links`); missions come next (issue 6).

pub mod links;

use crate::config::LabConfig;
use crate::control::{ConfigurationController, ControlError, PairPhase};
use crate::drive::{wheel_commands, PwmWeights, WheelCommand};
use crate::safety::Supervisor;
use crate::wire::vicon;
use serde::Serialize;
use std::net::SocketAddr;
use std::time::Duration;
use thiserror::Error;
use tokio::net::UdpSocket;
use tokio::time::Instant;

/// Errors of the station.
#[derive(Debug, Error)]
pub enum StationError {
    /// A socket could not be opened.
    #[error("cannot bind {addr}: {source}")]
    Bind {
        /// The address.
        addr: SocketAddr,
        /// The reason.
        source: std::io::Error,
    },
    /// The configuration is invalid.
    #[error(transparent)]
    Config(#[from] crate::config::ConfigError),
    /// The controller rejected its input (should not happen: poses are checked).
    #[error(transparent)]
    Control(#[from] ControlError),
}

/// Counters of one run.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct StationStats {
    /// Mocap datagrams received.
    pub datagrams: u64,
    /// Dropped: not a valid Vicon datagram.
    pub dropped_malformed: u64,
    /// Dropped: from a source not in `mocap_allow`.
    pub dropped_source: u64,
    /// Objects with names of no configured robot.
    pub unknown_objects: u64,
    /// Datagrams of frames already handed out.
    pub late: u64,
    /// Frames handed to the controller.
    pub frames: u64,
    /// Controller ticks.
    pub ticks: u64,
    /// Command datagrams sent.
    pub commands_sent: u64,
    /// Robot answers received.
    pub answers: u64,
    /// Per robot: answers received.
    pub answers_per_robot: Vec<u64>,
    /// Stop rounds sent because the mocap stream was gone.
    pub blackout_stops: u64,
    /// QP fallbacks.
    pub qp_fallbacks: u64,
    /// Median and 99th percentile tick time over the last
    /// [`TICK_WINDOW`] ticks, s.
    pub tick_p50: f64,
    /// See `tick_p50`.
    pub tick_p99: f64,
}

/// How a run ended.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct StationOutcome {
    /// Every goal pair connected (per the controller).
    pub formed: bool,
    /// Seconds from the first frame to formed.
    pub time_to_formed: Option<f64>,
    /// Goal pairs connected at the end, and in all.
    pub pairs: (usize, usize),
    /// Counters.
    pub stats: StationStats,
}

/// Ticks kept for the tick-time percentiles.
pub const TICK_WINDOW: usize = 10_000;

/// How many times the stops are sent on the way out (UDP loses datagrams).
pub const STOP_REPEATS: usize = 3;

fn percentile(sorted: &[f64], q: f64) -> f64 {
    if sorted.is_empty() {
        return 0.0;
    }
    sorted[((sorted.len() - 1) as f64 * q).round() as usize]
}

/// Runs the `form` stage until formed, `time_limit` seconds pass, or
/// `shutdown` fires; every robot is sent stops on the way out.
pub async fn run_form(
    cfg: &LabConfig,
    time_limit: f64,
    mut shutdown: tokio::sync::watch::Receiver<bool>,
) -> Result<StationOutcome, StationError> {
    cfg.validate()?;
    for w in cfg.warnings() {
        tracing::warn!("{w}");
    }
    let goal = cfg.goal()?;
    let specs = cfg.specs();
    let names: Vec<String> = specs.iter().map(|s| s.name.clone()).collect();
    let mocap = UdpSocket::bind(cfg.network.mocap_listen)
        .await
        .map_err(|source| StationError::Bind {
            addr: cfg.network.mocap_listen,
            source,
        })?;
    let mut robots = links::RobotLinks::open(cfg).await?;
    let weights = PwmWeights {
        mu_v: cfg.control.mu_v,
        mu_omega: cfg.control.mu_omega,
    };
    let body = crate::geometry::RobotBody::new(cfg.goal.body_side);
    let n = specs.len();

    let start = Instant::now();
    let now = || start.elapsed().as_secs_f64();
    let mut safety = Supervisor::new(cfg.safety, vec![crate::geometry::Pose::default(); n]);
    let mut assembler = vicon::FrameAssembler::new(names.clone());
    let mut ctl: Option<ConfigurationController> = None;
    let mut stats = StationStats {
        answers_per_robot: vec![0; n],
        ..StationStats::default()
    };
    // The most recent tick times, for the percentiles (bounded: the daemon
    // may run for days).
    let mut tick_times: std::collections::VecDeque<f64> =
        std::collections::VecDeque::with_capacity(TICK_WINDOW);
    let mut first_frame: Option<f64> = None;
    let mut formed_at = None;
    let mut buf = vec![0u8; vicon::MAX_DATAGRAM + 1];
    let control = UdpSocket::bind(cfg.network.control_socket)
        .await
        .map_err(|source| StationError::Bind {
            addr: cfg.network.control_socket,
            source,
        })?;
    let mut ctl_buf = [0u8; 256];
    let mut frame_times: std::collections::VecDeque<f64> = std::collections::VecDeque::new();
    let mut watchdog = tokio::time::interval(Duration::from_millis(20));
    let mut last_status = 0.0;
    let deadline = start + Duration::from_secs_f64(time_limit.max(0.0));

    // Errors end the loop but never skip the stops below.
    let mut failure: Option<StationError> = None;
    'run: loop {
        tokio::select! {
            r = mocap.recv_from(&mut buf) => {
                let Ok((len, from)) = r else { continue };
                stats.datagrams += 1;
                if !cfg.network.mocap_allow.is_empty() && !cfg.network.mocap_allow.contains(&from.ip()) {
                    stats.dropped_source += 1;
                    continue;
                }
                let d = match vicon::decode(&buf[..len]) {
                    Ok(d) => d,
                    Err(e) => {
                        stats.dropped_malformed += 1;
                        if stats.dropped_malformed.is_power_of_two() {
                            tracing::warn!("dropped a mocap datagram from {from}: {e} ({} so far)", stats.dropped_malformed);
                        }
                        continue;
                    }
                };
                for frame in assembler.push(d) {
                    stats.frames += 1;
                    let t = now();
                    let mut poses = vec![None; n];
                    for o in &frame.objects {
                        match names.iter().position(|nm| *nm == o.name) {
                            Some(k) => poses[k] = o.pose(),
                            None => stats.unknown_objects += 1,
                        }
                    }
                    safety.observe(t, &poses);
                    frame_times.push_back(t);
                    while frame_times.front().is_some_and(|f| t - f > 1.0) {
                        frame_times.pop_front();
                    }
                    if ctl.is_none() && (0..n).all(|k| safety.age(k, t).is_finite()) {
                        match ConfigurationController::for_goal(&goal, specs.clone(), safety.poses(), &body, cfg.goal.heading, cfg.control) {
                            Ok(c) => ctl = Some(c),
                            Err(e) => {
                                failure = Some(e.into());
                                break 'run;
                            }
                        }
                        first_frame = Some(t);
                        tracing::info!("all {n} robots seen; forming {}", cfg.goal.shape);
                    }
                    let Some(c) = ctl.as_mut() else { continue };
                    let t0 = std::time::Instant::now();
                    let out = match c.tick(t, safety.poses()) {
                        Ok(out) => out,
                        Err(e) => {
                            failure = Some(e.into());
                            break 'run;
                        }
                    };
                    let mut cmds = wheel_commands(&specs, &weights, &out.commands);
                    let links = c.links();
                    let formed = out.report.formed;
                    if formed {
                        cmds = vec![WheelCommand::STOP; n];
                    }
                    Supervisor::apply(&safety.holds(t, &links), &mut cmds);
                    if tick_times.len() == TICK_WINDOW {
                        tick_times.pop_front();
                    }
                    tick_times.push_back(t0.elapsed().as_secs_f64());
                    stats.ticks += 1;
                    stats.qp_fallbacks = c.fallbacks;
                    robots.send(&cmds, &mut stats).await;
                    safety.commands_sent(t);
                    if formed && formed_at.is_none() {
                        formed_at = Some(t - first_frame.unwrap_or(t));
                    }
                    if t - last_status >= 1.0 {
                        last_status = t;
                        let connected = c.phases().iter().filter(|p| **p == PairPhase::Connected).count();
                        tracing::info!("t={t:.1}s pairs {connected}/{} frames {} ticks {} drops {}", c.phases().len(), stats.frames, stats.ticks, stats.dropped_malformed + stats.dropped_source);
                    }
                }
                stats.late = assembler.late;
                if formed_at.is_some() {
                    break;
                }
            }
            Some(event) = robots.next_event() => {
                match event {
                    links::LinkEvent::Answer(k) => {
                        stats.answers += 1;
                        stats.answers_per_robot[k] += 1;
                        safety.answered(k, now());
                    }
                    links::LinkEvent::Connected(k) => tracing::info!("{} connected", names[k]),
                    links::LinkEvent::Disconnected(k) => tracing::warn!("{} disconnected", names[k]),
                    links::LinkEvent::Stranger(peer) => {
                        tracing::warn!("refused a robot connection from {peer}: no configured robot has that address")
                    }
                }
            }
            _ = watchdog.tick() => {
                if safety.blackout_stop_due(now()) {
                    stats.blackout_stops += 1;
                    robots.send(&vec![WheelCommand::STOP; n], &mut stats).await;
                }
                if Instant::now() >= deadline {
                    tracing::warn!("time limit of {time_limit} s reached");
                    break;
                }
            }
            r = control.recv_from(&mut ctl_buf) => {
                let Ok((len, from)) = r else { continue };
                if !from.ip().is_loopback() {
                    continue; // the control socket answers localhost only
                }
                let request = String::from_utf8_lossy(&ctl_buf[..len]).trim().to_string();
                let reply = match request.as_str() {
                    "stop" => {
                        safety.set_operator_stop(true);
                        robots.send(&vec![WheelCommand::STOP; n], &mut stats).await;
                        tracing::warn!("operator stop: every robot held until `ctl resume`");
                        serde_json::json!({"ok": true, "stopped": true})
                    }
                    "resume" => {
                        safety.set_operator_stop(false);
                        tracing::info!("operator resume");
                        serde_json::json!({"ok": true, "stopped": false})
                    }
                    "status" => {
                        let t = now();
                        let mut sorted: Vec<f64> = tick_times.iter().copied().collect();
                        sorted.sort_by(|a, b| a.total_cmp(b));
                        let (connected, total) = ctl.as_ref().map_or((0, 0), |c| {
                            (c.phases().iter().filter(|p| **p == PairPhase::Connected).count(), c.phases().len())
                        });
                        let robots_status: Vec<serde_json::Value> = (0..n)
                            .map(|k| serde_json::json!({
                                "name": names[k],
                                "pose_age_s": safety.age(k, t),
                                "answers": stats.answers_per_robot[k],
                                "link_lost": safety.link_lost(k, t),
                            }))
                            .collect();
                        serde_json::json!({
                            "ok": true,
                            "stage": if ctl.is_none() { "waiting-for-mocap" } else if formed_at.is_some() { "formed" } else { "form" },
                            "stopped": safety.operator_stop(),
                            "pairs_connected": connected,
                            "pairs_total": total,
                            "frame_rate_hz": frame_times.len(),
                            "tick_p50_s": percentile(&sorted, 0.5),
                            "tick_p99_s": percentile(&sorted, 0.99),
                            "qp_fallbacks": stats.qp_fallbacks,
                            "dropped_datagrams": stats.dropped_malformed + stats.dropped_source,
                            "robots": robots_status,
                        })
                    }
                    other => serde_json::json!({"ok": false, "error": format!("unknown request `{other}` (stop, resume, status)")}),
                };
                let _ = control.send_to(reply.to_string().as_bytes(), from).await;
            }
            changed = shutdown.changed() => {
                if changed.is_err() || *shutdown.borrow() {
                    tracing::info!("shutting down");
                    break;
                }
            }
        }
    }
    for _ in 0..STOP_REPEATS {
        robots.send(&vec![WheelCommand::STOP; n], &mut stats).await;
        tokio::time::sleep(Duration::from_millis(5)).await;
    }
    let mut sorted: Vec<f64> = tick_times.into_iter().collect();
    sorted.sort_by(|a, b| a.total_cmp(b));
    stats.tick_p50 = percentile(&sorted, 0.5);
    stats.tick_p99 = percentile(&sorted, 0.99);
    let pairs = ctl.as_ref().map_or((0, 0), |c| {
        (
            c.phases()
                .iter()
                .filter(|p| **p == PairPhase::Connected)
                .count(),
            c.phases().len(),
        )
    });
    if let Some(e) = failure {
        return Err(e);
    }
    Ok(StationOutcome {
        formed: formed_at.is_some(),
        time_to_formed: formed_at,
        pairs,
        stats,
    })
}
