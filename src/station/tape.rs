//! What the station records and serves live, in one place so live runs,
//! `record` and the live view (`crate::live`) carry the same messages.

use super::pipeline::FrameStep;
use crate::config::LabConfig;
use crate::drive::WheelCommand;
use crate::live::LiveView;
use crate::record::channels::{
    scene_update, Answer, CommandCause, Commands, Event, EventKind, PoseFrame, RawDatagram,
    SceneExtras, TickMessage,
};
use crate::record::reader::encode_base64;
use crate::record::writer::{log_time_ns, unix_ns};
use crate::record::{RecordSummary, Recorder, Topic};
use serde::Serialize;
use std::net::SocketAddr;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;

/// The Foxglove scene is published at most this often, s (enough to watch;
/// every frame's poses are in `/mocap/frame`).
pub const SCENE_PERIOD: f64 = 0.1;

/// The run's sinks: a recording, a live view, both or neither.
pub(crate) struct Tape {
    rec: Option<Recorder>,
    live: Option<Arc<LiveView>>,
    /// Wall-clock start of the run, ns since the Unix epoch (the
    /// recording's, when there is one).
    start_unix_ns: u64,
    names: Vec<String>,
    kinds: Vec<crate::robot::RobotKind>,
    body: crate::geometry::RobotBody,
    arena: Option<[[f64; 2]; 2]>,
    mocap: crate::wire::mocap::MocapKind,
    /// Station time of the last scene (f64 bits; shared across awaits).
    last_scene: AtomicU64,
}

impl Tape {
    pub(crate) fn new(rec: Option<Recorder>, live: Option<Arc<LiveView>>, cfg: &LabConfig) -> Self {
        let start_unix_ns = match &rec {
            Some(r) => r.log_time(0.0),
            None => unix_ns(std::time::SystemTime::now()),
        };
        Tape {
            rec,
            live,
            start_unix_ns,
            names: cfg.robots.iter().map(|r| r.name.clone()).collect(),
            kinds: cfg.robots.iter().map(|r| r.kind).collect(),
            body: crate::geometry::RobotBody::new(cfg.goal.body_side),
            arena: cfg.safety.arena,
            mocap: cfg.network.mocap,
            last_scene: AtomicU64::new(f64::NEG_INFINITY.to_bits()),
        }
    }

    /// Whether anything takes `topic`: the recording, or a live client
    /// subscribed to it.
    fn wants(&self, topic: Topic) -> bool {
        self.rec.is_some() || self.live.as_ref().is_some_and(|l| l.wants(topic))
    }

    fn log_time(&self, t: f64) -> u64 {
        log_time_ns(self.start_unix_ns, t)
    }

    /// One message to every sink that takes it, serialised once.
    fn put<T: Serialize>(&self, topic: Topic, t: f64, msg: &T) {
        let live = self.live.as_ref().filter(|l| l.wants(topic));
        if live.is_none() && self.rec.is_none() {
            return;
        }
        let Ok(bytes) = serde_json::to_vec(msg) else {
            return;
        };
        if let Some(l) = live {
            l.publish(topic, self.log_time(t), &bytes);
        }
        if let Some(r) = &self.rec {
            r.record_json(topic, t, bytes);
        }
    }

    pub(crate) fn datagram(&self, t: f64, from: SocketAddr, bytes: &[u8], queued: bool) {
        if !self.wants(Topic::MocapRaw) {
            return;
        }
        let msg = RawDatagram {
            t,
            source: from.to_string(),
            data: encode_base64(bytes),
            queued,
            mocap: self.mocap,
        };
        self.put(Topic::MocapRaw, t, &msg);
    }

    pub(crate) fn frame(&self, step: &FrameStep, stage: &str) {
        if self.wants(Topic::MocapFrame) {
            let f = PoseFrame::new(
                step.t,
                step.frame_number,
                step.complete,
                &self.names,
                &step.poses,
            );
            self.put(Topic::MocapFrame, step.t, &f);
        }
        let last_scene = f64::from_bits(self.last_scene.load(Ordering::Relaxed));
        if step.t - last_scene >= SCENE_PERIOD - 1e-9 && self.wants(Topic::Scene) {
            self.last_scene.store(step.t.to_bits(), Ordering::Relaxed);
            let extras = SceneExtras {
                arena: self.arena,
                pairs: step.tick.as_ref().map_or(&[], |k| &k.report.pairs[..]),
                held: step
                    .tick
                    .as_ref()
                    .map(|k| k.holds.iter().map(Option::is_some).collect())
                    .unwrap_or_default(),
            };
            let scene = scene_update(
                self.log_time(step.t),
                &self.names,
                &self.kinds,
                &self.body,
                &step.poses,
                &extras,
            );
            self.put(Topic::Scene, step.t, &scene);
        }
        let Some(tick) = &step.tick else { return };
        if self.wants(Topic::Tick) {
            let msg = TickMessage {
                t: step.t,
                stage,
                tick_time_s: tick.tick_time_s,
                holds: &tick.holds,
                start_up_pwm: &tick.start_up_pwm,
                report: &tick.report,
            };
            self.put(Topic::Tick, step.t, &msg);
        }
        self.commands(step.t, CommandCause::Tick, &tick.commands);
    }

    pub(crate) fn commands(&self, t: f64, cause: CommandCause, cmds: &[WheelCommand]) {
        if self.wants(Topic::Commands) {
            self.put(
                Topic::Commands,
                t,
                &Commands::new(t, cause, &self.names, cmds),
            );
        }
    }

    pub(crate) fn answer(&self, t: f64, robot: usize) {
        if let (true, Some(name)) = (self.wants(Topic::Answer), self.names.get(robot)) {
            self.put(
                Topic::Answer,
                t,
                &Answer {
                    t,
                    robot: name.clone(),
                },
            );
        }
    }

    pub(crate) fn event(&self, t: f64, kind: EventKind, detail: impl Into<String>) {
        if self.wants(Topic::Event) {
            self.put(Topic::Event, t, &Event::new(t, kind, detail));
        }
    }

    /// Ends the recording (its summary) and stops the live view.
    pub(crate) async fn finish(self) -> Option<RecordSummary> {
        if let Some(l) = &self.live {
            l.stop().await;
        }
        self.rec.map(Recorder::finish)
    }
}
