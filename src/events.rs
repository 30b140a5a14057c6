//! What a run records as `/events`: one typed kind per event, shared by the
//! mission, the calibration sweep, the station and every reader of a
//! recording (info, replay, render, calibrate fit), so that no module
//! matches another's strings.

use serde::{Deserialize, Serialize};
use std::fmt;

/// The kind of a recorded event; its name on the wire is kebab-case
/// (`stage-started`, `operator-stop`, …).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum EventKind {
    /// A mission stage started (detail: its label).
    StageStarted,
    /// A stage noticed something the operator should know (detail: what).
    StageWarning,
    /// A stage finished (detail: its label and outcome).
    StageDone,
    /// A stage failed; the mission ends (detail: why).
    StageFailed,
    /// Every stage finished.
    MissionDone,
    /// A pilot found no path of its own to its slot: the operator is asked
    /// to put it there by hand (detail: which pilot, where and how
    /// precisely), then `ctl resume` or the mocap seeing it there goes on.
    PlacePilot,
    /// Calibration sweep: the swept robot was first seen (detail: the plan
    /// as JSON).
    CalibratePlan,
    /// Calibration sweep: a step completed (detail: its record as JSON).
    CalibrateStep,
    /// Calibration sweep: a step was interrupted (it is driven again).
    CalibrateAborted,
    /// Calibration sweep: waiting for the operator (`ctl resume`).
    CalibratePaused,
    /// Calibration sweep: every step completed.
    CalibrateDone,
    /// The pipeline failed; the run ends.
    Fault,
    /// No mocap frame for `stale_after`: every robot stopped.
    Blackout,
    /// Mocap frames arrive again after a blackout.
    StreamBack,
    /// A robot's link connected (legacy TCP).
    Connected,
    /// A robot's link dropped (legacy TCP).
    Disconnected,
    /// The run's time limit was reached.
    TimeLimit,
    /// `ctl stop`: every robot held.
    OperatorStop,
    /// `ctl resume`.
    OperatorResume,
    /// SIGINT or SIGTERM.
    Shutdown,
    /// The run's outcome, as JSON, at the end.
    Summary,
    /// Sim lab's live view only: two robots' knobs latched in the true
    /// world (detail: their names).
    Latched,
    /// Sim lab's live view only: a latch popped in the true world (detail:
    /// the two robots' names).
    PoppedOut,
    /// Sim lab's live view only: a robot fell into the gap (detail: its
    /// name and where).
    Fell,
    /// A kind this build does not know (a recording of another build).
    #[serde(other)]
    Other,
}

impl EventKind {
    /// Whether a picture of the run marks it as a fault or an operator
    /// action on its timeline.
    pub fn is_fault(self) -> bool {
        matches!(
            self,
            EventKind::Blackout
                | EventKind::StreamBack
                | EventKind::OperatorStop
                | EventKind::OperatorResume
                | EventKind::PlacePilot
                | EventKind::StageFailed
                | EventKind::Fault
                | EventKind::TimeLimit
                | EventKind::Disconnected
                | EventKind::Shutdown
        )
    }
}

impl fmt::Display for EventKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        // the serde name, as on the wire
        let name = serde_json::to_value(self)
            .ok()
            .and_then(|v| v.as_str().map(str::to_string))
            .unwrap_or_default();
        f.write_str(&name)
    }
}

/// One event: `/events`' message, and what the mission and the sweep hand
/// to the station.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Event {
    /// Station time, s.
    pub t: f64,
    /// What happened.
    pub kind: EventKind,
    /// Human-readable detail (or JSON, where the kind says so).
    pub detail: String,
}

impl Event {
    /// An event of `kind` at `t`.
    pub fn new(t: f64, kind: EventKind, detail: impl Into<String>) -> Self {
        Event {
            t,
            kind,
            detail: detail.into(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn kinds_keep_their_wire_names_and_unknown_ones_read() {
        assert_eq!(EventKind::OperatorStop.to_string(), "operator-stop");
        assert_eq!(EventKind::CalibrateStep.to_string(), "calibrate-step");
        let e: Event =
            serde_json::from_str(r#"{"t": 1.5, "kind": "stage-done", "detail": "x"}"#).unwrap();
        assert_eq!(e.kind, EventKind::StageDone);
        let old: Event =
            serde_json::from_str(r#"{"t": 0, "kind": "formed", "detail": ""}"#).unwrap();
        assert_eq!(old.kind, EventKind::Other);
    }
}
