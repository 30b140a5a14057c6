//! The ground-station daemon's I/O: the only place with sockets and a clock.
//!
//! One task moves bytes and time between the wire and the pure core:
//! Mocap datagrams (`mocap_io`) → `wire::mocap` → `safety::Supervisor`
//! → `ConfigurationController::tick` → Eq. 10 → `wire::command` → robots.
//! Between frames it watches for a mocap blackout (every robot stopped,
//! repeatedly); on shutdown it sends stops to every robot several times.
//!
//! The decisions live in `pipeline` (no sockets, no clock), which `replay`
//! runs too. Everything that comes in and goes out can be recorded
//! (`record`). It runs the configured mission (`mission`: form, drive,
//! decouple, goto, hold), over UDP or the legacy TCP transport (`links`).

pub mod links;
mod mocap_io;
pub mod pipeline;
pub(crate) mod tape;

use crate::config::LabConfig;
use crate::control::ControlError;
use crate::drive::WheelCommand;
use crate::live::OperatorRequest;
use crate::record::channels::{CommandCause, EventKind};
use crate::record::{RecordSummary, Recorder};
use crate::wire::mocap::MocapSource;
use crate::wire::vicon;
use pipeline::{FrameStep, Pipeline};
use serde::Serialize;
use std::net::SocketAddr;
use std::time::Duration;
use tape::Tape;
pub use tape::SCENE_PERIOD;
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
    /// The live view could not start.
    #[error(transparent)]
    Live(#[from] crate::live::LiveError),
    /// The controller rejected its input (should not happen: poses are checked).
    #[error(transparent)]
    Control(#[from] ControlError),
}

/// Counters of one run.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct StationStats {
    /// Mocap datagrams received.
    pub datagrams: u64,
    /// Dropped: not a valid datagram of the configured mocap protocol.
    pub dropped_malformed: u64,
    /// Dropped: NatNet frames before the server's bitstream version and
    /// model definitions were known, or of an unsupported version.
    pub dropped_unready: u64,
    /// Dropped: from a source not in `mocap_allow`.
    pub dropped_source: u64,
    /// Objects with names of no configured robot.
    pub unknown_objects: u64,
    /// Datagrams of frames already handed out.
    pub late: u64,
    /// Frames decoded (each ticked, unless a newer one was waiting).
    pub frames: u64,
    /// Frames not ticked because a newer one was already waiting (the
    /// station was behind the stream).
    pub skipped_frames: u64,
    /// Ticks longer than `safety.tick_budget` of the frame period.
    pub slow_ticks: u64,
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

impl StationStats {
    /// Mocap datagrams dropped for any reason (malformed, source not
    /// allowed, NatNet handshake not done).
    pub fn dropped(&self) -> u64 {
        self.dropped_malformed + self.dropped_source + self.dropped_unready
    }

    /// The counter a datagram the mocap source refused goes to: unready
    /// (NatNet's handshake not done) or malformed.
    pub(crate) fn drop_counter(&mut self, e: &crate::wire::mocap::MocapError) -> &mut u64 {
        if e.is_unready() {
            &mut self.dropped_unready
        } else {
            &mut self.dropped_malformed
        }
    }
}

/// How a run ended.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct StationOutcome {
    /// The first `form` stage connected every goal pair (per the controller).
    pub formed: bool,
    /// Seconds from the first frame to formed.
    pub time_to_formed: Option<f64>,
    /// Every mission stage finished.
    pub mission_done: bool,
    /// Why the mission failed, if it did.
    pub failure: Option<String>,
    /// Every stage's record.
    pub stages: Vec<crate::mission::StageResult>,
    /// Goal pairs of the last `form` stage connected when it last ran (the
    /// end of its `drive` or `hold`, or the tick before its `decouple`), and
    /// in all.
    pub pairs: (usize, usize),
    /// A calibration sweep's steps completed, and planned.
    pub sweep_steps: Option<(usize, usize)>,
    /// Counters.
    pub stats: StationStats,
    /// The recording, if the run was recorded.
    pub recording: Option<RecordSummary>,
}

/// Ticks kept for the tick-time percentiles.
pub const TICK_WINDOW: usize = 10_000;

/// At most this many waiting mocap datagrams are read in a row before the
/// station looks at its other inputs (answers, watchdog, operator).
pub const MAX_BACKLOG: usize = 256;

/// How many times the stops are sent on the way out (UDP loses datagrams).
pub const STOP_REPEATS: usize = 3;

/// Runs the mission until it ends (done or failed), `time_limit` seconds
/// pass, or `shutdown` fires; every robot is sent stops on the way out.
pub async fn run(
    cfg: &LabConfig,
    time_limit: f64,
    shutdown: tokio::sync::watch::Receiver<bool>,
) -> Result<StationOutcome, StationError> {
    run_recorded(cfg, time_limit, None, shutdown).await
}

/// `puzzleswarm calibrate sweep`: drives `robot` through the `[calibrate]`
/// sweep (every other robot is sent stops) until every step is done,
/// `time_limit` seconds pass, or `shutdown` fires; records to `recorder`.
pub async fn calibrate_sweep(
    cfg: &LabConfig,
    robot: &str,
    time_limit: f64,
    recorder: Option<Recorder>,
    shutdown: tokio::sync::watch::Receiver<bool>,
) -> Result<StationOutcome, StationError> {
    let pipe = Pipeline::sweep(cfg, robot)?;
    run_pipeline(pipe, cfg, time_limit, recorder, shutdown).await
}

/// A UDP socket bound to `addr`, or the error naming it.
async fn bind_udp(addr: SocketAddr) -> Result<UdpSocket, StationError> {
    UdpSocket::bind(addr)
        .await
        .map_err(|source| StationError::Bind { addr, source })
}

/// Whether `cfg`'s mocap allow-list admits `ip` (an empty list admits any).
pub(crate) fn mocap_allowed(cfg: &LabConfig, ip: std::net::IpAddr) -> bool {
    cfg.network.mocap_allow.is_empty() || cfg.network.mocap_allow.contains(&ip)
}

/// The stops of one round to every robot.
fn all_stop(n: usize) -> Vec<WheelCommand> {
    vec![WheelCommand::STOP; n]
}

/// [`run`], recording everything to `recorder` when one is given.
pub async fn run_recorded(
    cfg: &LabConfig,
    time_limit: f64,
    recorder: Option<Recorder>,
    shutdown: tokio::sync::watch::Receiver<bool>,
) -> Result<StationOutcome, StationError> {
    let pipe = Pipeline::new(cfg)?;
    run_pipeline(pipe, cfg, time_limit, recorder, shutdown).await
}

/// The station's event loop around `pipe` (made from `cfg`).
async fn run_pipeline(
    mut pipe: Pipeline,
    cfg: &LabConfig,
    time_limit: f64,
    recorder: Option<Recorder>,
    mut shutdown: tokio::sync::watch::Receiver<bool>,
) -> Result<StationOutcome, StationError> {
    for w in cfg.warnings() {
        tracing::warn!("{w}");
    }
    let (operator_tx, mut operator_rx) = tokio::sync::mpsc::unbounded_channel();
    let live = match cfg.live.listen {
        Some(at) => {
            let config = serde_json::to_value(cfg).unwrap_or_default();
            let live = crate::live::LiveView::start(at, &config, Some(operator_tx)).await?;
            tracing::info!(
                "live view on ws://{} (Foxglove: Open connection → Foxglove WebSocket; layout docs/foxglove-layout.json)",
                live.address()
            );
            Some(std::sync::Arc::new(live))
        }
        None => None,
    };
    let tape = Tape::new(recorder, live, cfg);
    let names = pipe.names().to_vec();
    let n = pipe.len();
    let mocap = mocap_io::MocapSockets::open(cfg).await?;
    let mut robots = links::RobotLinks::open(cfg).await?;
    let control = bind_udp(cfg.network.control_socket).await?;

    let start = Instant::now();
    let now = || start.elapsed().as_secs_f64();
    let mut buf = vec![0u8; vicon::MAX_DATAGRAM + 1];
    let mut next_buf = vec![0u8; vicon::MAX_DATAGRAM + 1];
    let mut ctl_buf = [0u8; 256];
    let mut watchdog = tokio::time::interval(Duration::from_millis(20));
    let mut last_status = 0.0;
    let mut in_blackout = false;
    let deadline = start + Duration::from_secs_f64(time_limit.max(0.0));

    // Errors end the loop but never skip the stops below.
    let mut failure: Option<StationError> = None;
    'run: loop {
        tokio::select! {
            r = mocap.recv(&mut buf) => {
                let Ok((mut len, mut from)) = r else { continue };
                let mut t = now();
                // Every datagram already waiting is read before any tick:
                // its frames are observed, and only the newest is ticked.
                let mut read = 1;
                loop {
                    let next = if read < MAX_BACKLOG {
                        mocap.try_recv(&mut next_buf)
                    } else {
                        None
                    };
                    let queued = next.is_some();
                    tape.datagram(t, from, &buf[..len], queued);
                    let steps = if queued {
                        Ok(pipe.datagram_queued(t, from, &buf[..len]))
                    } else {
                        pipe.datagram(t, from, &buf[..len])
                    };
                    let steps = match steps {
                        Ok(s) => s,
                        Err(e) => {
                            tape.event(t, EventKind::Fault, e.to_string());
                            failure = Some(e);
                            break 'run;
                        }
                    };
                    for step in &steps {
                        if in_blackout {
                            in_blackout = false;
                            tape.event(t, EventKind::StreamBack, "mocap frames arrive again");
                        }
                        let Some(tick) = &step.tick else {
                            tape.frame(step, pipe.stage());
                            continue;
                        };
                        robots.send(&tick.commands, &mut pipe.stats).await;
                        tape.frame(step, pipe.stage());
                        for e in &tick.events {
                            tape.event(e.t, e.kind, e.detail.clone());
                        }
                        if t - last_status >= 1.0 {
                            last_status = t;
                            let s = &pipe.stats;
                            tracing::info!("t={t:.1}s {} frames {} ticks {} skipped {} drops {}", pipe.progress(), s.frames, s.ticks, s.skipped_frames, s.dropped());
                        }
                    }
                    let Some((l, f)) = next else { break };
                    read += 1;
                    std::mem::swap(&mut buf, &mut next_buf);
                    (len, from, t) = (l, f, now());
                }
                if pipe.finished() {
                    break;
                }
            }
            Some(event) = robots.next_event() => {
                match event {
                    links::LinkEvent::Answer(k) => {
                        let t = now();
                        tape.answer(t, k);
                        pipe.answer(t, k);
                    }
                    links::LinkEvent::Connected(k) => {
                        tracing::info!("{} connected", names[k]);
                        tape.event(now(), EventKind::Connected, names[k].clone());
                    }
                    links::LinkEvent::Disconnected(k) => {
                        tracing::warn!("{} disconnected", names[k]);
                        tape.event(now(), EventKind::Disconnected, names[k].clone());
                    }
                    links::LinkEvent::Stranger(peer) => {
                        tracing::warn!("refused a robot connection from {peer}: no configured robot has that address")
                    }
                }
            }
            _ = watchdog.tick() => {
                let t = now();
                mocap.send_requests(pipe.mocap_requests(t)).await;
                if pipe.blackout_stop_due(t) {
                    if !in_blackout && pipe.stage() != "waiting-for-mocap" {
                        in_blackout = true;
                        tracing::warn!("no mocap frame for {} ms: every robot stopped", (cfg.safety.stale_after * 1000.0).round());
                        tape.event(t, EventKind::Blackout, "no mocap frame for stale_ms: every robot stopped");
                    }
                    let stops = all_stop(n);
                    robots.send(&stops, &mut pipe.stats).await;
                    tape.commands(t, CommandCause::Blackout, &stops);
                }
                if Instant::now() >= deadline {
                    tracing::warn!("time limit of {time_limit} s reached");
                    tape.event(t, EventKind::TimeLimit, format!("{time_limit} s"));
                    break;
                }
            }
            r = control.recv_from(&mut ctl_buf) => {
                let Ok((len, from)) = r else { continue };
                if !from.ip().is_loopback() {
                    continue; // the control socket answers localhost only
                }
                let t = now();
                let request = String::from_utf8_lossy(&ctl_buf[..len]).trim().to_string();
                let reply = match request.as_str() {
                    "stop" => operator(OperatorRequest::Stop, &format!("ctl from {from}"), t, &mut pipe, &mut robots, &tape).await,
                    "resume" => operator(OperatorRequest::Resume, &format!("ctl from {from}"), t, &mut pipe, &mut robots, &tape).await,
                    "status" => pipe.status(t),
                    other => serde_json::json!({"ok": false, "error": format!("unknown request `{other}` (stop, resume, status)")}),
                };
                let _ = control.send_to(reply.to_string().as_bytes(), from).await;
            }
            Some(request) = operator_rx.recv() => {
                operator(request, "the live view", now(), &mut pipe, &mut robots, &tape).await;
            }
            changed = shutdown.changed() => {
                if changed.is_err() || *shutdown.borrow() {
                    tracing::info!("shutting down");
                    tape.event(now(), EventKind::Shutdown, "signal");
                    break;
                }
            }
        }
    }
    for _ in 0..STOP_REPEATS {
        let stops = all_stop(n);
        robots.send(&stops, &mut pipe.stats).await;
        tape.commands(now(), CommandCause::Shutdown, &stops);
        tokio::time::sleep(Duration::from_millis(5)).await;
    }
    let mut outcome = pipe.outcome();
    tape.event(
        now(),
        EventKind::Summary,
        serde_json::to_string(&outcome).unwrap_or_default(),
    );
    outcome.recording = tape.finish().await;
    if let Some(e) = failure {
        return Err(e);
    }
    Ok(outcome)
}

/// An operator's stop or resume (from `ctl` or the live view), by one
/// path: a stop sends `0,0` to every robot at once and holds them until a
/// resume. Returns the reply for the requester.
async fn operator(
    request: OperatorRequest,
    from: &str,
    t: f64,
    pipe: &mut Pipeline,
    robots: &mut links::RobotLinks,
    tape: &Tape,
) -> serde_json::Value {
    match request {
        OperatorRequest::Stop => {
            pipe.set_operator_stop(true);
            let stops = all_stop(pipe.len());
            robots.send(&stops, &mut pipe.stats).await;
            tape.event(t, EventKind::OperatorStop, format!("from {from}"));
            tape.commands(t, CommandCause::Operator, &stops);
            tracing::warn!("operator stop ({from}): every robot held until resumed");
            serde_json::json!({"ok": true, "stopped": true})
        }
        OperatorRequest::Resume => {
            pipe.set_operator_stop(false);
            tape.event(t, EventKind::OperatorResume, format!("from {from}"));
            tracing::info!("operator resume ({from})");
            serde_json::json!({"ok": true, "stopped": false})
        }
    }
}

/// `puzzleswarm record`: records the mocap stream only (raw datagrams and
/// decoded frames), sending nothing to any robot, until `duration` seconds
/// pass (if given) or `shutdown` fires. Returns the datagrams received.
pub async fn record_mocap(
    cfg: &LabConfig,
    recorder: Recorder,
    duration: Option<f64>,
    mut shutdown: tokio::sync::watch::Receiver<bool>,
) -> Result<(StationStats, Option<RecordSummary>), StationError> {
    cfg.validate()?;
    let names: Vec<String> = cfg.robots.iter().map(|r| r.name.clone()).collect();
    let tape = Tape::new(Some(recorder), None, cfg);
    let mocap = mocap_io::MocapSockets::open(cfg).await?;
    let mut source = MocapSource::new(cfg.network.mocap, names, cfg.network.natnet.up_axis);
    let mut stats = StationStats::default();
    let start = Instant::now();
    let mut buf = vec![0u8; vicon::MAX_DATAGRAM + 1];
    let mut requests = tokio::time::interval(Duration::from_millis(100));
    let until = duration.map(|d| start + Duration::from_secs_f64(d.max(0.0)));
    loop {
        let sleep = async {
            match until {
                Some(u) => tokio::time::sleep_until(u).await,
                None => std::future::pending().await,
            }
        };
        tokio::select! {
            r = mocap.recv(&mut buf) => {
                let Ok((len, from)) = r else { continue };
                let t = start.elapsed().as_secs_f64();
                stats.datagrams += 1;
                tape.datagram(t, from, &buf[..len], false);
                if !mocap_allowed(cfg, from.ip()) {
                    stats.dropped_source += 1;
                    continue;
                }
                let input = match source.push(&buf[..len]) {
                    Ok(i) => i,
                    Err(e) => {
                        *stats.drop_counter(&e) += 1;
                        continue;
                    }
                };
                if let Some(n) = &input.notice {
                    pipeline::log_notice(n, cfg.network.mocap_listen.port());
                }
                for frame in input.frames {
                    stats.frames += 1;
                    stats.unknown_objects += frame.unknown_objects;
                    let step = FrameStep { t, frame_number: frame.frame_number, complete: frame.complete, poses: frame.poses, tick: None };
                    tape.frame(&step, "record");
                }
            }
            _ = requests.tick() => {
                mocap.send_requests(source.due_requests(start.elapsed().as_secs_f64())).await;
            }
            _ = sleep => break,
            changed = shutdown.changed() => {
                if changed.is_err() || *shutdown.borrow() {
                    break;
                }
            }
        }
    }
    stats.late = source.late();
    Ok((stats, tape.finish().await))
}
