//! The sim lab's live view: the true world (not what the mocap reports) on
//! the recording's channels, so a Foxglove layout made for the station shows
//! the lab too.
//!
//! - `/scene`: every robot at its true pose, at most every
//!   [`SCENE_PERIOD`](crate::station::SCENE_PERIOD) of simulated time
//!   (no goal pairs: the lab knows no goal).
//! - `/events`: each latch that forms (`latched`), pops (`popped-out`) and
//!   each fall into the gap (`fell`), when the lab steps past it: what the
//!   station must infer from the poses, shown as it truly happened.
//!
//! No operator services: the lab has no robots to stop; the station does.

use super::world::World;
use crate::events::{Event, EventKind};
use crate::geometry::RobotBody;
use crate::live::LiveView;
use crate::record::channels::{scene_update, SceneExtras};
use crate::record::writer::{log_time_ns, unix_ns};
use crate::record::Topic;
use crate::robot::RobotKind;
use std::sync::Arc;

/// What the lab has shown already: the latches standing at the last look,
/// and how many pop-outs and falls of the world's logs were sent.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Shown {
    latched: Vec<[usize; 2]>,
    pops: usize,
    falls: usize,
}

impl Shown {
    /// The events of what changed since the last look, at simulated time
    /// `t`: latches now standing that were not (`latched`), then the logs'
    /// new pop-outs and falls.
    pub fn events(&mut self, t: f64, world: &World) -> Vec<Event> {
        let name = |k: usize| world.robots.get(k).map_or("?", |r| r.name.as_str());
        let pair = |[a, b]: [usize; 2]| format!("{}–{}", name(a), name(b));
        let now: Vec<[usize; 2]> = world.latches.iter().map(|l| l.robots).collect();
        let mut out: Vec<Event> = now
            .iter()
            .filter(|p| !self.latched.contains(p))
            .map(|&p| Event::new(t, EventKind::Latched, pair(p)))
            .collect();
        // The logs are capped: never index past their end.
        for &(at, p) in world.pop_log.iter().skip(self.pops) {
            out.push(Event::new(at, EventKind::PoppedOut, pair(p)));
        }
        for &(at, k) in world.falls.iter().skip(self.falls) {
            let x = world.robots.get(k).map_or(f64::NAN, |r| r.pose.x);
            out.push(Event::new(
                at,
                EventKind::Fell,
                format!("{} (x = {x:.3} m)", name(k)),
            ));
        }
        self.latched = now;
        self.pops = world.pop_log.len();
        self.falls = world.falls.len();
        out
    }
}

/// The lab's side of a live view.
pub struct LabView {
    view: Arc<LiveView>,
    /// Wall clock at the lab's simulated time 0, ns since the Unix epoch.
    start_unix_ns: u64,
    names: Vec<String>,
    kinds: Vec<RobotKind>,
    body: RobotBody,
    last_scene: f64,
    shown: Shown,
}

impl LabView {
    /// Shows `world` (its robots as they are now) on `view`.
    pub fn new(view: Arc<LiveView>, world: &World) -> Self {
        LabView {
            view,
            start_unix_ns: unix_ns(std::time::SystemTime::now()),
            names: world.robots.iter().map(|r| r.name.clone()).collect(),
            kinds: world.robots.iter().map(|r| r.kind).collect(),
            body: RobotBody::new(world.params.body_side),
            last_scene: f64::NEG_INFINITY,
            shown: Shown::default(),
        }
    }

    fn put(&self, topic: Topic, t: f64, msg: &impl serde::Serialize) {
        if let Ok(bytes) = serde_json::to_vec(msg) {
            self.view
                .publish(topic, log_time_ns(self.start_unix_ns, t), &bytes);
        }
    }

    /// Publishes what changed in `world` since the last call, and the scene
    /// when one is due. Never blocks.
    pub fn publish(&mut self, world: &World) {
        let t = world.time;
        let events = self.shown.events(t, world);
        if self.view.wants(Topic::Event) {
            for e in &events {
                self.put(Topic::Event, e.t, e);
            }
        }
        if t - self.last_scene < crate::station::SCENE_PERIOD - 1e-9
            || !self.view.wants(Topic::Scene)
        {
            return;
        }
        self.last_scene = t;
        let poses: Vec<_> = world.robots.iter().map(|r| Some(r.pose)).collect();
        let extras = SceneExtras {
            arena: None,
            pairs: &[],
            held: Vec::new(),
        };
        let at = log_time_ns(self.start_unix_ns, t);
        let scene = scene_update(at, &self.names, &self.kinds, &self.body, &poses, &extras);
        self.put(Topic::Scene, t, &scene);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::Pose;
    use crate::sim::world::{Plant, SimRobot, WorldParams};

    fn robot(name: &str, pose: Pose) -> SimRobot {
        SimRobot {
            name: name.into(),
            kind: RobotKind::NonPilot,
            pose,
            plant: Plant::nominal(RobotKind::NonPilot),
            command: crate::drive::WheelCommand::STOP,
            wheel: [0.0, 0.0],
        }
    }

    #[test]
    fn each_latch_pop_and_fall_is_shown_once() {
        // a backs into b (braked behind it) and latches
        let mut world = World::new(
            WorldParams::default(),
            vec![
                robot("a", Pose::new(0.051, 0.0, 0.0)),
                robot("b", Pose::new(0.0, 0.0, 0.0)),
                robot("c", Pose::new(0.5, 0.0, 0.0)),
            ],
        );
        let mut shown = Shown::default();
        assert!(shown.events(0.0, &world).is_empty());
        world.set_command(
            0,
            crate::drive::WheelCommand {
                left: -100,
                right: -100,
            },
        );
        for _ in 0..300 {
            world.step(0.001);
        }
        world.set_command(0, crate::drive::WheelCommand::STOP);
        assert!(world.latched(0, 1));
        let e = shown.events(0.3, &world);
        assert_eq!(e.len(), 1);
        assert_eq!(
            (e[0].kind, e[0].detail.as_str()),
            (EventKind::Latched, "a–b")
        );
        assert!(shown.events(0.4, &world).is_empty(), "shown once");
        world.pop_log.push((1.0, [0, 1]));
        world.falls.push((1.5, 2));
        let e: Vec<_> = shown
            .events(2.0, &world)
            .into_iter()
            .map(|e| (e.kind, e.t, e.detail))
            .collect();
        assert_eq!(
            e,
            [
                (EventKind::PoppedOut, 1.0, "a–b".to_string()),
                (EventKind::Fell, 1.5, "c (x = 0.500 m)".to_string()),
            ]
        );
        assert!(shown.events(3.0, &world).is_empty(), "shown once");
    }
}
