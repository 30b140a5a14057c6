//! What a report shows, read out of a recording: trajectories, pair phases
//! over time, stages, faults, tick and QP times, contact errors.

use crate::geometry::Pose;
use crate::record::channels::{Event, EventKind, PoseFrame};
use crate::record::{RecordError, Recording, Topic};
use crate::robot::RobotKind;
use serde::Deserialize;

/// The parts of a `/control/tick` message a report reads.
#[derive(Debug, Clone, Deserialize)]
struct TickView {
    t: f64,
    stage: String,
    tick_time_s: f64,
    #[serde(default)]
    holds: Vec<Option<serde_json::Value>>,
    report: ReportView,
}

#[derive(Debug, Clone, Deserialize)]
struct ReportView {
    #[serde(default)]
    pairs: Vec<PairView>,
    #[serde(default)]
    qp_solve_time_s: f64,
}

#[derive(Debug, Clone, Deserialize)]
struct PairView {
    robots: [usize; 2],
    phase: String,
    contact_error: f64,
}

/// One goal pair's history.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct PairTrack {
    /// `[parent, child]` robot indices.
    pub robots: [usize; 2],
    /// Time spans (s) it was executing (being docked).
    pub executing: Vec<[f64; 2]>,
    /// Time spans (s) it was connected.
    pub connected: Vec<[f64; 2]>,
    /// Times (s) it was found broken (connected, then not).
    pub broken: Vec<f64>,
    /// Contact error while executing: (t s, m), thinned.
    pub contact_error: Vec<(f64, f64)>,
    /// Connected at the last tick that reported pairs
    /// ([`RunData::assembled_at`]).
    pub connected_at_end: bool,
}

/// A stage's time span.
#[derive(Debug, Clone, PartialEq)]
pub struct StageSpan {
    /// Its name (`form`, `drive`, …).
    pub name: String,
    /// Start and end, s.
    pub span: [f64; 2],
}

/// A fault marked on the timeline.
#[derive(Debug, Clone, PartialEq)]
pub struct Fault {
    /// Time, s.
    pub t: f64,
    /// `blackout`, `operator-stop`, `stage-failed`, …
    pub kind: String,
    /// Detail.
    pub detail: String,
}

/// Everything a report draws.
#[derive(Debug, Clone, PartialEq)]
pub struct RunData {
    /// Robot names, configuration order.
    pub names: Vec<String>,
    /// Robot kinds.
    pub kinds: Vec<RobotKind>,
    /// Body side L, m.
    pub body_side: f64,
    /// ε of Eq. 6, m.
    pub epsilon: f64,
    /// Goal shape.
    pub goal: String,
    /// Per robot: its trajectory (t s, pose), thinned to at most
    /// [`MAX_POINTS`] points.
    pub trajectories: Vec<Vec<(f64, Pose)>>,
    /// Per goal pair (of the last plan seen).
    pub pairs: Vec<PairTrack>,
    /// The goal's slots where the assembly stood at `assembled_at`: the
    /// first form stage's plan (re-made from the first frame that saw every
    /// robot) placed on its root robot's pose then. Empty if it cannot be
    /// made.
    pub goal_overlay: Vec<Pose>,
    /// Time of the last tick that reported the goal pairs (the end of a
    /// form, drive or hold; a later decouple or goto reports none), s.
    pub assembled_at: Option<f64>,
    /// Every robot's pose at `assembled_at` (the final assembly).
    pub assembly: Vec<Option<Pose>>,
    /// Stage spans.
    pub stages: Vec<StageSpan>,
    /// Spans (s) in which some robot was held by a safety rule.
    pub holds: Vec<[f64; 2]>,
    /// Faults and operator actions.
    pub faults: Vec<Fault>,
    /// Per tick: (t s, tick time s, QP solve time s), thinned.
    pub ticks: Vec<(f64, f64, f64)>,
    /// Tick time and QP time percentiles over every tick, s: p50, p99.
    pub tick_percentiles: [f64; 2],
    /// See `tick_percentiles`.
    pub qp_percentiles: [f64; 2],
    /// Frames per second, per whole second of the run: (t s, Hz).
    pub frame_rate: Vec<(f64, f64)>,
    /// First and last frame time, s.
    pub span: [f64; 2],
    /// The run's outcome, if it was recorded (`summary` event).
    pub summary: Option<serde_json::Value>,
    /// Ticks in the recording.
    pub tick_count: usize,
    /// Frames in the recording.
    pub frame_count: usize,
}

/// The last pose of a trajectory at or before `t` (the first if none).
fn pose_at(traj: &[(f64, Pose)], t: f64) -> Option<Pose> {
    let k = traj.partition_point(|(s, _)| *s <= t);
    traj.get(k.saturating_sub(1)).map(|(_, p)| *p)
}

/// See [`RunData::goal_overlay`].
fn goal_overlay(
    cfg: &crate::config::LabConfig,
    first: &Option<Vec<Pose>>,
    at: &[Option<Pose>],
) -> Option<Vec<Pose>> {
    let poses = first.as_ref()?;
    let goal = cfg.goal().ok()?;
    let kinds: Vec<RobotKind> = cfg.robots.iter().map(|r| r.kind).collect();
    let body = crate::geometry::RobotBody::new(cfg.goal.body_side);
    let plan = crate::plan::make_plan(&goal, &kinds, poses, &body, cfg.goal.heading).ok()?;
    let root_end = (*at.get(plan.root)?)?;
    let root_slot = plan.slot_poses[plan.robot_slot[plan.root]];
    let place = root_end.compose(&root_slot.inverse());
    Some(plan.slot_poses.iter().map(|s| place.compose(s)).collect())
}

/// Most points kept per drawn series.
pub const MAX_POINTS: usize = 1000;

/// Every `k`-th element so that at most `max` remain (the last always kept).
pub fn thin<T: Clone>(v: &[T], max: usize) -> Vec<T> {
    if v.len() <= max || max < 2 {
        return v.to_vec();
    }
    let step = v.len().div_ceil(max - 1);
    let mut out: Vec<T> = v.iter().step_by(step).cloned().collect();
    if !(v.len() - 1).is_multiple_of(step) {
        out.push(v[v.len() - 1].clone());
    }
    out
}

/// Closes an open span at `t`.
fn close(open: &mut Option<f64>, spans: &mut Vec<[f64; 2]>, t: f64) {
    if let Some(s) = open.take() {
        spans.push([s, t]);
    }
}

impl RunData {
    /// Reads a recording (its configuration names the robots).
    pub fn from_recording(rec: &Recording) -> Result<Self, RecordError> {
        let cfg = rec.config()?;
        let names: Vec<String> = cfg.robots.iter().map(|r| r.name.clone()).collect();
        let n = names.len();
        let mut traj: Vec<Vec<(f64, Pose)>> = vec![Vec::new(); n];
        let mut frame_times = Vec::new();
        let mut first_full: Option<Vec<Pose>> = None;
        for m in rec.on(Topic::MocapFrame) {
            let f: PoseFrame = Recording::decode(m)?;
            frame_times.push(f.t);
            if first_full.is_none()
                && f.robots.len() == n
                && f.robots.iter().all(|r| r.pose.is_some())
            {
                first_full = Some(
                    f.robots
                        .iter()
                        .filter_map(|r| r.pose.as_ref().map(|p| Pose::new(p.x, p.y, p.theta)))
                        .collect(),
                );
            }
            for (k, p) in f.robots.iter().enumerate().take(n) {
                if let Some(p) = &p.pose {
                    traj[k].push((f.t, Pose::new(p.x, p.y, p.theta)));
                }
            }
        }
        let span = [
            frame_times.first().copied().unwrap_or(0.0),
            frame_times.last().copied().unwrap_or(0.0),
        ];
        let mut frame_rate = Vec::new();
        let mut second = span[0].floor();
        let mut count = 0usize;
        for &t in &frame_times {
            while t >= second + 1.0 {
                frame_rate.push((second + 0.5, count as f64));
                second += 1.0;
                count = 0;
            }
            count += 1;
        }
        if count > 0 && span[1] - second > 0.5 {
            frame_rate.push((second + 0.5, count as f64 / (span[1] - second)));
        }

        let mut pairs: Vec<PairTrack> = Vec::new();
        let mut open_exec: Vec<Option<f64>> = Vec::new();
        let mut open_conn: Vec<Option<f64>> = Vec::new();
        let mut stages: Vec<StageSpan> = Vec::new();
        let mut holds = Vec::new();
        let mut open_hold: Option<f64> = None;
        let mut ticks = Vec::new();
        let mut tick_times = Vec::new();
        let mut qp_times = Vec::new();
        let mut last_t = span[0];
        let mut assembled_at = None;
        for m in rec.on(Topic::Tick) {
            let tick: TickView = Recording::decode(m)?;
            let t = tick.t;
            last_t = t;
            tick_times.push(tick.tick_time_s);
            qp_times.push(tick.report.qp_solve_time_s);
            ticks.push((t, tick.tick_time_s, tick.report.qp_solve_time_s));
            match stages.last_mut() {
                Some(s) if s.name == tick.stage => s.span[1] = t,
                _ => stages.push(StageSpan {
                    name: tick.stage.clone(),
                    span: [t, t],
                }),
            }
            if tick.holds.iter().any(Option::is_some) {
                open_hold.get_or_insert(t);
            } else {
                close(&mut open_hold, &mut holds, t);
            }
            let rp = &tick.report.pairs;
            if rp.is_empty() {
                continue; // a stage without the controller (decouple, goto)
            }
            assembled_at = Some(t);
            let same_plan =
                rp.len() == pairs.len() && rp.iter().zip(&pairs).all(|(a, b)| a.robots == b.robots);
            if !same_plan {
                // a new plan (a later form stage): close the old pairs' spans
                for k in 0..pairs.len() {
                    close(&mut open_exec[k], &mut pairs[k].executing, t);
                    close(&mut open_conn[k], &mut pairs[k].connected, t);
                }
                pairs = rp
                    .iter()
                    .map(|p| PairTrack {
                        robots: p.robots,
                        ..PairTrack::default()
                    })
                    .collect();
                open_exec = vec![None; rp.len()];
                open_conn = vec![None; rp.len()];
            }
            for (k, p) in rp.iter().enumerate() {
                let track = &mut pairs[k];
                match p.phase.as_str() {
                    "executing" => {
                        open_exec[k].get_or_insert(t);
                        if open_conn[k].is_some() {
                            track.broken.push(t);
                        }
                        close(&mut open_conn[k], &mut track.connected, t);
                        track.contact_error.push((t, p.contact_error.max(1e-5)));
                    }
                    "connected" => {
                        open_conn[k].get_or_insert(t);
                        close(&mut open_exec[k], &mut track.executing, t);
                    }
                    _ => {
                        if open_conn[k].is_some() {
                            track.broken.push(t);
                        }
                        close(&mut open_exec[k], &mut track.executing, t);
                        close(&mut open_conn[k], &mut track.connected, t);
                    }
                }
                track.connected_at_end = p.phase == "connected";
            }
        }
        let pairs_end = assembled_at.unwrap_or(last_t);
        for k in 0..pairs.len() {
            close(&mut open_exec[k], &mut pairs[k].executing, pairs_end);
            close(&mut open_conn[k], &mut pairs[k].connected, pairs_end);
            pairs[k].contact_error = thin(&pairs[k].contact_error, MAX_POINTS);
        }
        close(&mut open_hold, &mut holds, last_t);

        let mut faults = Vec::new();
        let mut summary = None;
        for m in rec.on(Topic::Event) {
            let e: Event = Recording::decode(m)?;
            if e.kind == EventKind::Summary {
                summary = serde_json::from_str(&e.detail).ok();
            } else if e.kind.is_fault() {
                faults.push(Fault {
                    t: e.t,
                    kind: e.kind.to_string(),
                    detail: e.detail,
                });
            }
        }
        let tick_count = ticks.len();
        let at = assembled_at.unwrap_or(span[1]);
        let assembly: Vec<Option<Pose>> = traj.iter().map(|t| pose_at(t, at)).collect();
        let goal_overlay = goal_overlay(&cfg, &first_full, &assembly).unwrap_or_default();
        Ok(RunData {
            goal_overlay,
            assembled_at,
            assembly,
            kinds: cfg.robots.iter().map(|r| r.kind).collect(),
            body_side: cfg.goal.body_side,
            epsilon: cfg.control.qp.epsilon,
            goal: cfg.goal.shape.clone(),
            names,
            trajectories: traj.iter().map(|t| thin(t, MAX_POINTS)).collect(),
            pairs,
            stages,
            holds,
            faults,
            tick_percentiles: crate::stats::p50_p99(tick_times),
            qp_percentiles: crate::stats::p50_p99(qp_times),
            ticks: thin(&ticks, MAX_POINTS),
            frame_rate,
            span,
            summary,
            tick_count,
            frame_count: frame_times.len(),
        })
    }

    /// Each robot's last pose.
    pub fn final_poses(&self) -> Vec<Option<Pose>> {
        self.trajectories
            .iter()
            .map(|t| t.last().map(|(_, p)| *p))
            .collect()
    }

    /// Each robot's first pose.
    pub fn start_poses(&self) -> Vec<Option<Pose>> {
        self.trajectories
            .iter()
            .map(|t| t.first().map(|(_, p)| *p))
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::thin;

    #[test]
    fn thinning_keeps_the_ends_and_the_bound() {
        let v: Vec<usize> = (0..10_001).collect();
        let t = thin(&v, 2000);
        assert!(t.len() <= 2000, "{}", t.len());
        assert_eq!((t[0], *t.last().unwrap()), (0, 10_000));
        assert_eq!(thin(&v[..5], 2000), v[..5].to_vec());
    }
}
