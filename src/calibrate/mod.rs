//! Calibration from motion capture (paper Sec. V-A): measure each robot's
//! Eq. 10 gains k_v and k_ω, its start-up PWM M_min and its feasibility
//! region instead of trusting the paper's numbers.
//!
//! - [`sweep`]: the PWM steps a robot is driven through, and the pure state
//!   machine that drives them (the station runs it as
//!   `puzzleswarm calibrate sweep`, recording everything);
//! - [`fit`](mod@fit): from a sweep's recording to v and ω per step, the least-squares
//!   gains, M_min, the region's A and B, and residuals;
//! - [`picture`]: the fit drawn like the paper's Fig. 5 (SVG);
//! - [`apply`]: the fitted values merged into a lab's TOML file, comments kept.
//!
//! `docs/calibration.md` walks through calibrating a new robot.

pub mod apply;
pub mod fit;
pub mod picture;
pub mod sweep;

pub use fit::{fit, CalibrationFit, StepMeasure};
pub use sweep::{Sweep, SweepConfig};

use thiserror::Error;

/// The `command` of a sweep's recording (`puzzleswarm.run` metadata).
pub const SWEEP_COMMAND: &str = "calibrate-sweep";

/// Errors of fitting and applying a calibration.
#[derive(Debug, Error)]
pub enum CalibrateError {
    /// The recording cannot be read.
    #[error(transparent)]
    Record(#[from] crate::record::RecordError),
    /// The recording holds no sweep.
    #[error("{path} holds no calibration sweep (it was recorded by `{command}`); record one with `puzzleswarm calibrate sweep`")]
    NotASweep {
        /// The file.
        path: String,
        /// The command that recorded it.
        command: String,
    },
    /// The sweep's robot is not the one asked for.
    #[error("{path} calibrates `{swept}`, not `{asked}`")]
    OtherRobot {
        /// The file.
        path: String,
        /// The robot swept.
        swept: String,
        /// The robot asked for.
        asked: String,
    },
    /// The robot was not (or too rarely) seen by the mocap.
    #[error(
        "robot `{robot}` was not seen: {detail}. Is its Vicon object named `{robot}` and tracked?"
    )]
    NotSeen {
        /// The robot.
        robot: String,
        /// What was missing.
        detail: String,
    },
    /// The robot hardly moved.
    #[error("too little motion to fit `{robot}`: {detail}. Is it powered, on the floor, and does it answer its commands?")]
    TooLittleMotion {
        /// The robot.
        robot: String,
        /// What was measured.
        detail: String,
    },
    /// The sweep did not finish.
    #[error("the sweep of `{robot}` was cut short: {done} of {planned} steps recorded ({why}); run `puzzleswarm calibrate sweep` again")]
    CutShort {
        /// The robot.
        robot: String,
        /// Steps completed.
        done: usize,
        /// Steps planned.
        planned: usize,
        /// Why it ended.
        why: String,
    },
    /// The sweep's steps cannot determine every value.
    #[error("cannot fit `{robot}`: {detail}")]
    Underdetermined {
        /// The robot.
        robot: String,
        /// What is missing.
        detail: String,
    },
    /// The configuration file cannot be read, edited or written.
    #[error("{path}: {detail}")]
    Config {
        /// The file.
        path: String,
        /// What went wrong.
        detail: String,
    },
    /// The picture cannot be drawn.
    #[error("cannot draw the calibration picture: {0}")]
    Draw(String),
}
