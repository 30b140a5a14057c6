//! `puzzleswarm replay`: a recording's raw mocap datagrams, robot answers
//! and operator commands fed through the station's [`Pipeline`] again, on
//! the recorded clock. Nothing is sent anywhere.
//!
//! Between inputs the blackout watchdog runs on a 20 ms grid of the
//! recorded clock, as the live station's does. With `check`, the wheel
//! commands of every tick are compared with the recorded ones: the same
//! configuration and build give identical commands.

use crate::config::LabConfig;
use crate::drive::WheelCommand;
use crate::record::channels::{Answer, CommandCause, Commands, Event, EventKind, RawDatagram};
use crate::record::reader::decode_base64;
use crate::record::{RecordError, Recording, Topic};
use crate::station::pipeline::Pipeline;
use crate::station::{StationError, StationOutcome};
use serde::Serialize;
use std::net::SocketAddr;
use thiserror::Error;

/// Errors of a replay.
#[derive(Debug, Error)]
pub enum ReplayError {
    /// The recording is unusable.
    #[error(transparent)]
    Record(#[from] RecordError),
    /// The pipeline failed.
    #[error(transparent)]
    Station(#[from] StationError),
}

/// How fast to replay.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Pace {
    /// As fast as the machine goes.
    Fast,
    /// This many times real time.
    Speed(f64),
}

/// The first tick whose replayed commands differ from the recorded ones.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Difference {
    /// Tick number (from 0).
    pub tick: usize,
    /// Its time, s.
    pub t: f64,
    /// The recorded commands.
    pub recorded: Vec<WheelCommand>,
    /// The replayed commands (empty if the replay made fewer ticks).
    pub replayed: Vec<WheelCommand>,
}

/// What a replay found.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ReplayOutcome {
    /// The station's outcome, as in a live run.
    pub outcome: StationOutcome,
    /// Ticks whose commands were compared.
    pub ticks_compared: usize,
    /// The first difference, if any (only with `check`).
    pub first_difference: Option<Difference>,
    /// Ticks the recording holds.
    pub recorded_ticks: usize,
    /// Rounds of blackout stops the replay sent (to nobody).
    pub blackout_rounds: u64,
    /// Times (s) of those rounds.
    pub blackout_times: Vec<f64>,
    /// The recording was cut short (its salvaged prefix was replayed; a
    /// last tick whose recorded commands were lost is not a difference).
    pub unfinished: bool,
}

/// Watchdog period of the live station, s.
const WATCHDOG: f64 = 0.02;

/// Replays `rec` with `cfg` (the recorded configuration unless given).
pub fn replay(
    rec: &Recording,
    cfg: Option<&LabConfig>,
    pace: Pace,
    check: bool,
) -> Result<ReplayOutcome, ReplayError> {
    replay_live(rec, cfg, pace, check, None)
}

/// [`replay`], publishing what the replay computes to `live` as a live run
/// would (frames, scene, ticks, commands, answers, events; best with
/// `Pace::Speed(1.0)`). The live view's operator requests change nothing:
/// a replay drives no robot.
pub fn replay_live(
    rec: &Recording,
    cfg: Option<&LabConfig>,
    pace: Pace,
    check: bool,
    live: Option<std::sync::Arc<crate::live::LiveView>>,
) -> Result<ReplayOutcome, ReplayError> {
    let recorded_cfg;
    let cfg = match cfg {
        Some(c) => c,
        None => {
            recorded_cfg = rec.config()?;
            &recorded_cfg
        }
    };
    let mut pipe = Pipeline::for_recording(&rec.run, cfg)?;
    let tape = crate::station::tape::Tape::new(None, live, cfg);
    let mut recorded_ticks: Vec<(f64, Vec<WheelCommand>)> = Vec::new();
    let mut replayed_ticks: Vec<(f64, Vec<WheelCommand>)> = Vec::new();
    let mut first_difference = None;
    let mut blackout_times = Vec::new();
    let mut next_watchdog = WATCHDOG;
    let mut last_status = 0.0;
    let wall = std::time::Instant::now();
    let compare = |k: usize, rec: &[(f64, Vec<WheelCommand>)], rep: &[(f64, Vec<WheelCommand>)]| {
        let (t, recorded) = &rec[k];
        let replayed = rep.get(k).map(|r| r.1.clone()).unwrap_or_default();
        (replayed != *recorded).then(|| Difference {
            tick: k,
            t: *t,
            recorded: recorded.clone(),
            replayed,
        })
    };
    let mut compared = 0usize;
    for m in &rec.messages {
        let Some(topic) = m.topic else { continue };
        let t = match topic {
            Topic::MocapRaw => {
                let d: RawDatagram = Recording::decode(m)?;
                d.t
            }
            Topic::Answer => Recording::decode::<Answer>(m)?.t,
            Topic::Event => Recording::decode::<Event>(m)?.t,
            Topic::Commands => {
                let c: Commands = Recording::decode(m)?;
                if c.cause == CommandCause::Tick {
                    recorded_ticks.push((c.t, c.wheel_commands()));
                }
                continue;
            }
            _ => continue,
        };
        if let Pace::Speed(x) = pace {
            let due = std::time::Duration::from_secs_f64((t / x.max(1e-6)).max(0.0));
            if let Some(wait) = due.checked_sub(wall.elapsed()) {
                std::thread::sleep(wait);
            }
        }
        while next_watchdog <= t {
            if pipe.blackout_stop_due(next_watchdog) {
                blackout_times.push(next_watchdog);
                let stops = vec![WheelCommand::STOP; pipe.len()];
                tape.commands(next_watchdog, CommandCause::Blackout, &stops);
            }
            next_watchdog += WATCHDOG;
        }
        match topic {
            Topic::MocapRaw => {
                if pipe.finished() {
                    continue;
                }
                let d: RawDatagram = Recording::decode(m)?;
                let from: SocketAddr = d
                    .source
                    .parse()
                    .unwrap_or_else(|_| SocketAddr::from(([0, 0, 0, 0], 0)));
                if d.mocap != pipe.mocap_kind() {
                    return Err(RecordError::BadMessage {
                        topic: m.topic_name.clone(),
                        log_time: m.log_time,
                        reason: format!(
                            "a {} datagram in a recording whose configuration streams {}",
                            d.mocap.name(),
                            pipe.mocap_kind().name()
                        ),
                    }
                    .into());
                }
                let bytes = decode_base64(&d.data).ok_or_else(|| RecordError::BadMessage {
                    topic: m.topic_name.clone(),
                    log_time: m.log_time,
                    reason: "data is not base64".into(),
                })?;
                tape.datagram(t, from, &bytes, d.queued);
                let steps = if d.queued {
                    pipe.datagram_queued(t, from, &bytes)
                } else {
                    pipe.datagram(t, from, &bytes)?
                };
                for step in steps {
                    tape.frame(&step, pipe.stage());
                    if let Some(tick) = step.tick {
                        replayed_ticks.push((t, tick.commands));
                    }
                }
                if t - last_status >= 1.0 {
                    last_status = t;
                    let (c, total) = pipe.pairs();
                    tracing::info!(
                        "t={t:.1}s pairs {c}/{total} frames {} ticks {}",
                        pipe.stats.frames,
                        pipe.stats.ticks
                    );
                }
            }
            Topic::Answer => {
                let a: Answer = Recording::decode(m)?;
                if let Some(k) = pipe.names().iter().position(|n| *n == a.robot) {
                    pipe.answer(t, k);
                    tape.answer(t, k);
                }
            }
            Topic::Event => {
                let e: Event = Recording::decode(m)?;
                tape.event(t, e.kind, e.detail.clone());
                match e.kind {
                    EventKind::OperatorStop => pipe.set_operator_stop(true),
                    EventKind::OperatorResume => pipe.set_operator_stop(false),
                    _ => {}
                }
            }
            _ => {}
        }
        if check {
            // Compare every tick both sides have made so far.
            while first_difference.is_none()
                && compared < recorded_ticks.len().min(replayed_ticks.len())
            {
                first_difference = compare(compared, &recorded_ticks, &replayed_ticks);
                compared += 1;
            }
            if first_difference.is_some() {
                break;
            }
        }
    }
    if check && first_difference.is_none() {
        while first_difference.is_none() && compared < recorded_ticks.len() {
            first_difference = compare(compared, &recorded_ticks, &replayed_ticks);
            compared += 1;
        }
        if first_difference.is_none()
            && !rec.cut_short()
            && replayed_ticks.len() > recorded_ticks.len()
        {
            let (t, cmds) = &replayed_ticks[recorded_ticks.len()];
            first_difference = Some(Difference {
                tick: recorded_ticks.len(),
                t: *t,
                recorded: Vec::new(),
                replayed: cmds.clone(),
            });
        }
    }
    Ok(ReplayOutcome {
        outcome: pipe.outcome(),
        ticks_compared: compared,
        first_difference,
        recorded_ticks: recorded_ticks.len(),
        blackout_rounds: pipe.stats.blackout_stops,
        blackout_times,
        unfinished: rec.cut_short(),
    })
}
