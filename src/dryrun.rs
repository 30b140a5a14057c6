//! `puzzleswarm plan`: a dry run of Alg. 1–2 that shows a lab engineer what
//! the controller will do with a goal and a set of robot poses.
//!
//! Input: JSON `[{"name": "p11", "kind": "pilot"|"non-pilot", "pose": [x, y, theta]}, ...]`.
//! Output: [`DryRun`], as JSON or as a table.

use crate::geometry::{Pose, RobotBody};
use crate::plan::{make_plan, Goal, GoalHeading, PilotPins, Plan, PlanError};
use crate::robot::RobotKind;
use serde::{Deserialize, Serialize};
use std::fmt::Write as _;

/// One robot of the input file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RobotPose {
    /// Robot name (its motion-capture object name).
    pub name: String,
    /// `pilot` or `non-pilot`.
    pub kind: RobotKind,
    /// `[x, y, theta]`, m and rad.
    pub pose: Pose,
}

/// One row of the assignment.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct AssignmentRow {
    /// Robot name.
    pub robot: String,
    /// Goal slot index.
    pub slot: usize,
    /// Centre-aligned goal pose of the robot (Eq. 9), `[x, y, theta]`.
    pub goal: Pose,
}

/// One connection pair, in execution order.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PairRow {
    /// `[parent, child]` robot names: the child moves in.
    pub robots: [String; 2],
    /// The connection point on each robot, in its own frame, m.
    pub points: [[f64; 2]; 2],
    /// Distance between the two slot centres in the goal, m.
    pub goal_distance: f64,
}

/// The dry run's result.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DryRun {
    /// Robot-to-slot assignment.
    pub assignment: Vec<AssignmentRow>,
    /// Connection pairs in execution order.
    pub pairs: Vec<PairRow>,
}

/// Errors of the dry run.
#[derive(Debug, thiserror::Error)]
pub enum DryRunError {
    /// The poses file is not valid JSON of the expected shape.
    #[error("bad poses file: {0}")]
    BadPoses(String),
    /// Planning failed.
    #[error(transparent)]
    Plan(#[from] PlanError),
}

/// Parses the poses file's JSON text; names must be unique.
pub fn parse_poses(text: &str) -> Result<Vec<RobotPose>, DryRunError> {
    let robots: Vec<RobotPose> =
        serde_json::from_str(text).map_err(|e| DryRunError::BadPoses(e.to_string()))?;
    let mut names: Vec<&str> = robots.iter().map(|r| r.name.as_str()).collect();
    names.sort_unstable();
    if let Some(w) = names.windows(2).find(|w| w[0] == w[1]) {
        return Err(DryRunError::BadPoses(format!(
            "robot `{}` appears twice",
            w[0]
        )));
    }
    Ok(robots)
}

/// Runs Alg. 1–2 for a goal spec (with optional pilot pins) and robots.
pub fn dry_run(
    goal_spec: &str,
    pins: PilotPins,
    heading: GoalHeading,
    robots: &[RobotPose],
    body: &RobotBody,
) -> Result<(Plan, DryRun), DryRunError> {
    let mut goal = Goal::parse(goal_spec, body)?;
    goal.pin_pilots(pins)?;
    let kinds: Vec<RobotKind> = robots.iter().map(|r| r.kind).collect();
    let poses: Vec<Pose> = robots.iter().map(|r| r.pose).collect();
    let plan = make_plan(&goal, &kinds, &poses, body, heading)?;
    let assignment = (0..robots.len())
        .map(|r| AssignmentRow {
            robot: robots[r].name.clone(),
            slot: plan.robot_slot[r],
            goal: plan.aligned[plan.robot_slot[r]],
        })
        .collect();
    let pairs = plan
        .pairs
        .iter()
        .map(|p| PairRow {
            robots: [
                robots[p.robots[0]].name.clone(),
                robots[p.robots[1]].name.clone(),
            ],
            points: p.point_offsets,
            goal_distance: p.goal_distance,
        })
        .collect();
    Ok((plan, DryRun { assignment, pairs }))
}

/// A readable table of the dry run.
pub fn render_table(run: &DryRun, plan: &Plan, robots: &[RobotPose]) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "assignment (root: {})", robots[plan.root].name);
    let _ = writeln!(
        s,
        "  {:<12} {:>4}  {:>9} {:>9} {:>8}",
        "robot", "slot", "x [m]", "y [m]", "θ [rad]"
    );
    let mut rows: Vec<&AssignmentRow> = run.assignment.iter().collect();
    rows.sort_by_key(|r| r.slot);
    for r in rows {
        let _ = writeln!(
            s,
            "  {:<12} {:>4}  {:>9.4} {:>9.4} {:>8.3}",
            r.robot, r.slot, r.goal.x, r.goal.y, r.goal.theta
        );
    }
    let _ = writeln!(s, "pairs, in execution order (the second robot moves in)");
    for (k, p) in run.pairs.iter().enumerate() {
        let _ = writeln!(
            s,
            "  {:>2}. {:<10} ← {:<10} points ({:+.3}, {:+.3}) ↔ ({:+.3}, {:+.3})  goal distance {:.4} m",
            k + 1,
            p.robots[0],
            p.robots[1],
            p.points[0][0],
            p.points[0][1],
            p.points[1][0],
            p.points[1][1],
            p.goal_distance
        );
    }
    s
}
