//! The controller of a hand-built test, shared by `tests/closed_loop.rs`
//! and `tests/scenes.rs`.

use puzzleswarm::control::{ConfigurationController, ControlParams};
use puzzleswarm::geometry::{Pose, RobotBody};
use puzzleswarm::plan::{Goal, GoalHeading};
use puzzleswarm::robot::{RobotKind, RobotSpec};

/// The controller for `goal` (default body, goal heading 0) over robots
/// of `kinds` at `start`.
pub fn controller_for(
    goal: &Goal,
    kinds: &[RobotKind],
    start: &[Pose],
    params: ControlParams,
) -> ConfigurationController {
    ConfigurationController::for_goal(
        goal,
        RobotSpec::roster(kinds),
        start,
        &RobotBody::default(),
        GoalHeading::Fixed(0.0),
        params,
    )
    .unwrap()
}

/// The controller for the goal `spec`, as [`controller_for`].
pub fn controller(
    spec: &str,
    kinds: &[RobotKind],
    start: &[Pose],
    params: ControlParams,
) -> ConfigurationController {
    let goal = Goal::parse(spec, &RobotBody::default()).unwrap();
    controller_for(&goal, kinds, start, params)
}
