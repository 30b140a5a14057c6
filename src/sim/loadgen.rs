//! `puzzleswarm bench latency`: the station and a load generator on
//! loopback. The generator sends Vicon frames for N robots at R Hz and
//! plays N robots that answer like the firmware; for each frame it notes
//! when the last datagram went out and when each robot's command for that
//! frame arrived. Frame-in → last-command-out latency, and the fraction of
//! frames whose commands were all out before the next frame was due.
//!
//! The robots do not move (no physics): the poses are a mid-formation
//! state, half the robots coupled at their slots and half scattered, so the
//! station's ticks carry a realistic QP.

use crate::config::{GoalConfig, LabConfig, RobotConfig};
use crate::geometry::{Pose, RobotBody};
use crate::plan::{Goal, GoalHeading};
use crate::robot::RobotKind;
use crate::wire::vicon;
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64;
use serde::Serialize;
use std::net::{SocketAddr, UdpSocket};
use std::sync::Arc;
use std::time::{Duration, Instant};
use thiserror::Error;

/// Errors of the latency bench.
#[derive(Debug, Error)]
pub enum LoadError {
    /// A loopback socket could not be opened.
    #[error("cannot open a loopback socket: {0}")]
    Socket(#[from] std::io::Error),
    /// The goal is unusable.
    #[error(transparent)]
    Plan(#[from] crate::plan::PlanError),
    /// The station failed.
    #[error(transparent)]
    Station(#[from] crate::station::StationError),
    /// The station answered no frame.
    #[error("no frame was answered: {0}")]
    NoAnswer(String),
}

/// Mid-formation poses for `goal`: its first half of slots (in slot order)
/// occupied and coupled, the other robots scattered with random headings
/// in a square beside them (seeded). Everything is shifted off the origin:
/// Vicon marks an occluded object with an all-zero pose.
pub fn mid_formation_poses(goal: &Goal, seed: u64) -> Vec<Pose> {
    let slots = goal.poses();
    let n = slots.len();
    let mut rng = Pcg64::seed_from_u64(seed);
    let side = 0.1 * (n as f64).sqrt() + 0.3;
    (0..n)
        .map(|k| {
            let p = if k < n / 2 {
                slots[k]
            } else {
                Pose::new(
                    1.0 + rng.random_range(0.0..side),
                    rng.random_range(-side / 2.0..side / 2.0),
                    rng.random_range(-3.0..3.0),
                )
            };
            Pose::new(p.x + 0.25, p.y + 0.25, p.theta)
        })
        .collect()
}

/// The goal the bench uses for `n` robots: the squarest mesh of columns of
/// equal height that holds exactly `n`, or a line.
pub fn goal_for(n: usize) -> String {
    let cols = (1..=n)
        .filter(|c| n.is_multiple_of(*c) && *c <= n / c)
        .max()
        .unwrap_or(1);
    if cols < 2 {
        format!("line:{n}")
    } else {
        format!("mesh:{}", vec![(n / cols).to_string(); cols].join(","))
    }
}

/// One case's figures.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LatencyResult {
    /// Robots.
    pub robots: usize,
    /// Frame rate, Hz.
    pub rate_hz: f64,
    /// Goal the station formed (never reached: the robots do not move).
    pub goal: String,
    /// A live-view client was attached (subscribed to everything, stalled,
    /// then vanished).
    pub live_client: bool,
    /// Frames sent.
    pub frames_sent: usize,
    /// Frames answered by a command round to every robot (the first 10
    /// excluded: the first tick plans).
    pub frames_measured: usize,
    /// Frame in (last datagram sent) → the last robot's command of the first
    /// round that followed it, s: median.
    pub p50_s: f64,
    /// 99th percentile, s.
    pub p99_s: f64,
    /// Largest, s.
    pub max_s: f64,
    /// Fraction of measured frames whose commands were all in before the
    /// next frame was due (latency < 1/R).
    pub on_time: f64,
    /// The station's own tick time, median and 99th percentile, s.
    pub tick_p50_s: f64,
    /// See `tick_p50_s`.
    pub tick_p99_s: f64,
    /// Frames the station did not tick because a newer one was waiting.
    pub skipped_frames: u64,
    /// Peak resident memory of this process so far (station and generator
    /// together), kB, from /proc/self/status (Linux only).
    pub peak_rss_kb: Option<u64>,
}

/// Peak resident set size of this process, kB (`VmHWM`).
pub fn peak_rss_kb() -> Option<u64> {
    let s = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = s.lines().find(|l| l.starts_with("VmHWM:"))?;
    line.split_whitespace().nth(1)?.parse().ok()
}

fn free_port() -> Result<u16, LoadError> {
    Ok(UdpSocket::bind("127.0.0.1:0")?.local_addr()?.port())
}

/// A Foxglove client of the live view at `port` that subscribes to every
/// channel and then never reads (its queue fills, the server drops its
/// oldest messages), for `stall`; then it vanishes without closing.
async fn stalled_client(port: u16, stall: Duration) {
    use futures_util::{SinkExt, StreamExt};
    use tokio_tungstenite::tungstenite::{client::IntoClientRequest, Message};
    let Ok(mut req) = format!("ws://127.0.0.1:{port}").into_client_request() else {
        return;
    };
    if let Ok(v) = "foxglove.sdk.v1".parse() {
        req.headers_mut().insert("sec-websocket-protocol", v);
    }
    let mut ws = None;
    for _ in 0..50 {
        if let Ok((w, _)) = tokio_tungstenite::connect_async(req.clone()).await {
            ws = Some(w);
            break;
        }
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
    let Some(mut ws) = ws else { return };
    let mut ids = Vec::new();
    while ids.len() < crate::record::Topic::ALL.len() {
        let Some(Ok(Message::Text(t))) = ws.next().await else {
            return;
        };
        let Ok(m) = serde_json::from_str::<serde_json::Value>(&t) else {
            continue;
        };
        if m["op"] == "advertise" {
            ids.extend(
                m["channels"]
                    .as_array()
                    .into_iter()
                    .flatten()
                    .map(|c| c["id"].clone()),
            );
        }
    }
    let subs: Vec<serde_json::Value> = ids
        .iter()
        .enumerate()
        .map(|(k, id)| serde_json::json!({"id": k, "channelId": id}))
        .collect();
    let msg = serde_json::json!({"op": "subscribe", "subscriptions": subs});
    let _ = ws.send(Message::Text(msg.to_string().into())).await;
    tokio::time::sleep(stall).await;
    std::mem::forget(ws); // vanish: no close frame, the socket left open
}

/// Runs the station against the generator for `seconds` at `rate_hz` with
/// `n` robots (from inside a tokio runtime with time and I/O enabled);
/// with `live_client`, the station serves its live view and a client
/// subscribes to everything, stalls for half the run, then vanishes.
pub async fn run_latency(
    n: usize,
    rate_hz: f64,
    seconds: f64,
    live_client: bool,
) -> Result<LatencyResult, LoadError> {
    let body = RobotBody::default();
    let shape = goal_for(n);
    let goal = Goal::parse(&shape, &body)?;
    let poses = mid_formation_poses(&goal, 4);
    let names: Vec<String> = (0..n).map(|k| format!("p{}", 11 + k)).collect();
    // the robots: one loopback socket each, all read by one thread
    let sockets: Vec<UdpSocket> = (0..n)
        .map(|_| UdpSocket::bind("127.0.0.1:0"))
        .collect::<Result<_, _>>()?;
    let mocap: SocketAddr = SocketAddr::from(([127, 0, 0, 1], free_port()?));
    let goal_cfg = GoalConfig {
        shape: shape.clone(),
        pin_pilots: "none".into(),
        heading: GoalHeading::Fixed(0.0),
        body_side: body.side,
    };
    let robot_cfgs = sockets
        .iter()
        .zip(&names)
        .map(|(s, name)| {
            Ok(RobotConfig {
                name: name.clone(),
                kind: RobotKind::NonPilot,
                address: s.local_addr()?,
                calibration: None,
                region: None,
            })
        })
        .collect::<Result<_, std::io::Error>>()?;
    let control = SocketAddr::from(([127, 0, 0, 1], free_port()?));
    let mut cfg = LabConfig::local(mocap, control, goal_cfg, robot_cfgs);
    let live_port = std::net::TcpListener::bind("127.0.0.1:0")?
        .local_addr()?
        .port();
    if live_client {
        cfg.live.listen = Some(SocketAddr::from(([127, 0, 0, 1], live_port)));
    }
    let stop = Arc::new(std::sync::atomic::AtomicBool::new(false));
    let robots = {
        let stop = stop.clone();
        std::thread::spawn(move || robot_loop(sockets, stop))
    };
    let (stop_tx, stop_rx) = tokio::sync::watch::channel(false);
    let station_cfg = cfg.clone();
    let station =
        tokio::spawn(
            async move { crate::station::run(&station_cfg, seconds + 30.0, stop_rx).await },
        );
    tokio::time::sleep(Duration::from_millis(100)).await; // let it bind
    let client = live_client.then(|| {
        tokio::spawn(stalled_client(
            live_port,
            Duration::from_secs_f64(seconds / 2.0),
        ))
    });
    let objects: Vec<vicon::ViconObject> = names
        .iter()
        .zip(&poses)
        .map(|(name, p)| vicon::ViconObject::from_pose(name, p))
        .collect();
    let frames = (seconds * rate_hz).round() as usize;
    let (began, sent) =
        tokio::task::spawn_blocking(move || generate(mocap, &objects, frames, rate_hz))
            .await
            .map_err(|e| LoadError::NoAnswer(e.to_string()))??;
    tokio::time::sleep(Duration::from_millis(300)).await;
    let _ = stop_tx.send(true);
    if let Some(c) = client {
        c.abort();
    }
    let outcome = station
        .await
        .map_err(|e| LoadError::NoAnswer(e.to_string()))??;
    stop.store(true, std::sync::atomic::Ordering::Relaxed);
    let mut received = robots.join().unwrap_or_default();
    // Stops sent while waiting for the first frame (the blackout rule) are
    // not answers. A frame is answered by the first command round that
    // began reaching the robots after it was sent: its own tick's, or, when
    // the station skipped it for a newer frame, that newer frame's.
    for r in &mut received {
        r.retain(|t| *t >= began);
    }
    let rounds = received.iter().map(Vec::len).min().unwrap_or(0);
    // per command round: when its first and its last robot got it
    let round_spans: Vec<(Instant, Instant)> = (0..rounds)
        .filter_map(|j| {
            let times = received.iter().map(|r| r[j]);
            Some((times.clone().min()?, times.max()?))
        })
        .collect();
    let mut spans = round_spans.iter().peekable();
    let mut lat: Vec<f64> = Vec::new();
    for (k, &at) in sent.iter().enumerate() {
        while spans.next_if(|(first, _)| *first < at).is_some() {}
        let Some((_, last)) = spans.peek() else { break };
        if k >= 10 {
            lat.push(last.saturating_duration_since(at).as_secs_f64());
        }
    }
    if lat.is_empty() {
        return Err(LoadError::NoAnswer(format!(
            "{} frames sent, {} command rounds received, {} ticks ({:?}), station stats {:?}",
            sent.len(),
            rounds,
            outcome.stats.ticks,
            outcome.failure,
            outcome.stats
        )));
    }
    let period = 1.0 / rate_hz;
    let on_time = lat.iter().filter(|l| **l < period).count() as f64 / lat.len() as f64;
    let [p50_s, p99_s] = crate::stats::p50_p99(lat.clone());
    let max_s = lat.iter().copied().fold(0.0, f64::max);
    Ok(LatencyResult {
        robots: n,
        rate_hz,
        goal: shape,
        live_client,
        frames_sent: sent.len(),
        frames_measured: lat.len(),
        p50_s,
        p99_s,
        max_s,
        on_time,
        tick_p50_s: outcome.stats.tick_p50,
        tick_p99_s: outcome.stats.tick_p99,
        skipped_frames: outcome.stats.skipped_frames,
        peak_rss_kb: peak_rss_kb(),
    })
}

/// Sends `frames` frames at `rate_hz` to `to`; returns when the first
/// datagram went out and, per frame, the moment just before its last
/// datagram went.
fn generate(
    to: SocketAddr,
    objects: &[vicon::ViconObject],
    frames: usize,
    rate_hz: f64,
) -> Result<(Instant, Vec<Instant>), LoadError> {
    let sock = UdpSocket::bind("127.0.0.1:0")?;
    let start = Instant::now();
    let mut sent = Vec::with_capacity(frames);
    for f in 0..frames {
        let due = start + Duration::from_secs_f64(f as f64 / rate_hz);
        if let Some(wait) = due.checked_duration_since(Instant::now()) {
            std::thread::sleep(wait);
        }
        let datagrams = vicon::encode_frame(f as u32 + 1, objects);
        let Some((last, rest)) = datagrams.split_last() else {
            continue;
        };
        for d in rest {
            sock.send_to(d, to)?;
        }
        // Timed just before the last datagram goes: timed after it, a
        // generator thread descheduled between the send and the clock read
        // saw the station's answer "before" the frame, and matched the
        // frame with the next round instead (a period too late).
        sent.push(Instant::now());
        sock.send_to(last, to)?;
    }
    Ok((start, sent))
}

/// The robots, all on one thread (a single-threaded tokio runtime, one
/// task per robot): note when each command arrives and answer it, like the
/// firmware, until `stop`; returns each robot's arrival times. Real robots are separate machines: a blocking
/// thread each would share the station's cores with a hundred threads
/// and measure their scheduling more than the station (decision 011).
fn robot_loop(
    sockets: Vec<UdpSocket>,
    stop: Arc<std::sync::atomic::AtomicBool>,
) -> Vec<Vec<Instant>> {
    let Ok(rt) = tokio::runtime::Builder::new_current_thread()
        .enable_io()
        .enable_time()
        .build()
    else {
        return Vec::new();
    };
    let n = sockets.len();
    rt.block_on(async move {
        let tasks: Vec<_> = sockets
            .into_iter()
            .map(|s| {
                let stop = stop.clone();
                tokio::spawn(async move {
                    let mut mine = Vec::new();
                    let Ok(s) = s
                        .set_nonblocking(true)
                        .and_then(|()| tokio::net::UdpSocket::from_std(s))
                    else {
                        return mine;
                    };
                    let mut buf = [0u8; 64];
                    while !stop.load(std::sync::atomic::Ordering::Relaxed) {
                        let got =
                            tokio::time::timeout(Duration::from_millis(50), s.recv_from(&mut buf))
                                .await;
                        if let Ok(Ok((len, from))) = got {
                            mine.push(Instant::now());
                            // the other robots' commands of this round are
                            // timed before any answer is sent
                            tokio::task::yield_now().await;
                            if from.ip().is_loopback() {
                                let _ = s.send_to(&buf[..len], from).await;
                            }
                        }
                    }
                    mine
                })
            })
            .collect();
        let mut times = Vec::with_capacity(n);
        for t in tasks {
            times.push(t.await.unwrap_or_default());
        }
        times
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn goals_fit_the_robot_count() {
        assert_eq!(goal_for(9), "mesh:3,3,3");
        assert_eq!(goal_for(100), "mesh:10,10,10,10,10,10,10,10,10,10");
        assert_eq!(goal_for(50), "mesh:10,10,10,10,10");
        assert_eq!(goal_for(7), "line:7");
        let body = RobotBody::default();
        for n in [4, 9, 50, 100] {
            let g = Goal::parse(&goal_for(n), &body).unwrap();
            assert_eq!(g.len(), n);
            assert_eq!(mid_formation_poses(&g, 1).len(), n);
        }
    }
}
