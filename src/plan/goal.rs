//! Goal configurations p_g (paper Sec. II): relative poses of N robots, given
//! up to SE(2), in a goal frame whose +x is the "front" (the direction the
//! assembly will drive).

use super::pairs::find_exist_pairs;
use super::PlanError;
use crate::geometry::{penetration_depth, Pose, RobotBody};
use crate::robot::RobotKind;
use serde::{Deserialize, Serialize};

/// One slot of a goal configuration.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GoalSlot {
    /// Pose of the slot in the goal frame, `[x, y, theta]` (m, m, rad).
    pub pose: Pose,
    /// If set, only a robot of this kind may take the slot (a "pin").
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub kind: Option<RobotKind>,
}

/// Which ends of the goal get a pilot (paper Sec. V-C put one at the front of
/// a column, or one at the front and one at the back).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct PilotPins {
    /// Pin a pilot to the front slot (largest x; ties: lowest slot index).
    pub front: bool,
    /// Pin a pilot to the back slot (smallest x; ties: lowest slot index).
    pub back: bool,
}

impl std::str::FromStr for PilotPins {
    type Err = PlanError;
    /// Parses `front`, `back`, `front,back` (or `none`).
    fn from_str(s: &str) -> Result<Self, PlanError> {
        let mut pins = PilotPins::default();
        for part in s.split(',').map(str::trim) {
            match part {
                "front" => pins.front = true,
                "back" => pins.back = true,
                "none" | "" => {}
                other => {
                    return Err(PlanError::BadGoalSpec(format!(
                        "unknown pilot pin `{other}` (expected front, back or front,back)"
                    )))
                }
            }
        }
        Ok(pins)
    }
}

/// A goal configuration: the slots in the goal frame.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Goal {
    /// The slots; slot k is the k-th entry.
    #[serde(rename = "slot")]
    pub slots: Vec<GoalSlot>,
}

impl Goal {
    /// `line:N`: a column along the heading, nose to tail; slot k at (−k·L, 0)
    /// (REFERENCE §1), so slot 0 is the front.
    pub fn line(n: usize, body: &RobotBody) -> Goal {
        Goal::mesh(&[n], body)
    }

    /// `mesh:R1,R2,...`: columns side by side, column r holding R_r robots at
    /// (r·L/2 − k·L, r·L), k = 0, 1, … (REFERENCE §1).
    pub fn mesh(columns: &[usize], body: &RobotBody) -> Goal {
        let l = body.side;
        let mut slots = Vec::new();
        for (r, &count) in columns.iter().enumerate() {
            for k in 0..count {
                slots.push(GoalSlot {
                    pose: Pose::new(r as f64 * l / 2.0 - k as f64 * l, r as f64 * l, 0.0),
                    kind: None,
                });
            }
        }
        Goal { slots }
    }

    /// Parses `line:N`, `mesh:R1,R2,...`, or reads an explicit goal from a
    /// TOML file when `spec` names one (`[[slot]] pose = [x, y, theta]`,
    /// optional `kind = "pilot"`).
    pub fn parse(spec: &str, body: &RobotBody) -> Result<Goal, PlanError> {
        let spec = spec.trim();
        let bad = |why: &str| PlanError::BadGoalSpec(format!("`{spec}`: {why}"));
        let count = |s: &str| -> Result<usize, PlanError> {
            let n: usize = s
                .trim()
                .parse()
                .map_err(|_| bad(&format!("`{s}` is not a robot count")))?;
            if n == 0 {
                return Err(bad("a column needs at least one robot"));
            }
            Ok(n)
        };
        if let Some(rest) = spec.strip_prefix("line:") {
            return Ok(Goal::line(count(rest)?, body));
        }
        if let Some(rest) = spec.strip_prefix("mesh:") {
            let cols = rest.split(',').map(count).collect::<Result<Vec<_>, _>>()?;
            return Ok(Goal::mesh(&cols, body));
        }
        if spec.ends_with(".toml") {
            let text = std::fs::read_to_string(spec)
                .map_err(|e| bad(&format!("cannot read the goal file: {e}")))?;
            return Goal::from_toml(&text).map_err(|e| bad(&e.to_string()));
        }
        Err(bad(
            "expected line:N, mesh:R1,R2,... or a .toml file of slots",
        ))
    }

    /// Reads an explicit goal from TOML text.
    pub fn from_toml(text: &str) -> Result<Goal, PlanError> {
        toml::from_str(text).map_err(|e| PlanError::BadGoalSpec(e.to_string()))
    }

    /// Number of slots.
    pub fn len(&self) -> usize {
        self.slots.len()
    }

    /// Whether the goal has no slots.
    pub fn is_empty(&self) -> bool {
        self.slots.is_empty()
    }

    /// Slot poses in the goal frame.
    pub fn poses(&self) -> Vec<Pose> {
        self.slots.iter().map(|s| s.pose).collect()
    }

    /// Index of the front slot (largest x; ties: lowest index).
    pub fn front_slot(&self) -> Option<usize> {
        self.extreme_slot(1.0)
    }

    /// Index of the back slot (smallest x; ties: lowest index).
    pub fn back_slot(&self) -> Option<usize> {
        self.extreme_slot(-1.0)
    }

    /// The slot with the largest `sign·x`, the first one among ties.
    fn extreme_slot(&self, sign: f64) -> Option<usize> {
        let mut best: Option<usize> = None;
        for (k, s) in self.slots.iter().enumerate() {
            if best.is_none_or(|b| sign * (s.pose.x - self.slots[b].pose.x) > 1e-9) {
                best = Some(k);
            }
        }
        best
    }

    /// Pins a pilot to the front and/or back slot. Pinning both ends of a
    /// one-slot goal is an error.
    pub fn pin_pilots(&mut self, pins: PilotPins) -> Result<(), PlanError> {
        let front = self.front_slot();
        let back = self.back_slot();
        if pins.front && pins.back && front == back {
            return Err(PlanError::UnsatisfiablePins(
                "front and back are the same slot: the goal has a single robot".into(),
            ));
        }
        for (wanted, slot) in [(pins.front, front), (pins.back, back)] {
            if let (true, Some(k)) = (wanted, slot) {
                self.slots[k].kind = Some(RobotKind::Pilot);
            }
        }
        Ok(())
    }

    /// Checks the goal is physically sensible: at least one slot, finite
    /// numbers, no two bodies overlapping, and every robot coupled (paper
    /// Sec. II): each edge of the goal's minimum spanning tree must bring a
    /// connection point of one robot onto one of the other.
    pub fn validate(&self, body: &RobotBody) -> Result<(), PlanError> {
        if self.slots.is_empty() {
            return Err(PlanError::BadGoalSpec("the goal has no slots".into()));
        }
        let poses = self.poses();
        for (k, p) in poses.iter().enumerate() {
            if !(p.x.is_finite() && p.y.is_finite() && p.theta.is_finite()) {
                return Err(PlanError::BadGoalSpec(format!(
                    "slot {k} has a non-finite pose"
                )));
            }
        }
        let tol = 1e-6 * body.side.max(1e-3);
        for a in 0..poses.len() {
            for b in a + 1..poses.len() {
                let depth = penetration_depth(body.side, &poses[a], &poses[b]);
                if depth > tol {
                    return Err(PlanError::NotCoupled(format!(
                        "slots {a} and {b} overlap by {:.1} mm",
                        depth * 1e3
                    )));
                }
            }
        }
        for pair in find_exist_pairs(body, &poses) {
            if pair.distance > tol {
                return Err(PlanError::NotCoupled(format!(
                    "slots {} and {} are neighbours in the spanning tree but their nearest connection points are {:.1} mm apart",
                    pair.robots[0],
                    pair.robots[1],
                    pair.distance * 1e3
                )));
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_line_and_mesh() {
        let body = RobotBody::default();
        let l = Goal::parse("line:3", &body).unwrap();
        assert_eq!(l.len(), 3);
        assert!((l.slots[2].pose.x + 0.1).abs() < 1e-12);
        let m = Goal::parse("mesh:2,3", &body).unwrap();
        assert_eq!(m.len(), 5);
        // column 1, k = 2: (L/2 − 2L, L)
        assert!((m.slots[4].pose.x - (0.025 - 0.1)).abs() < 1e-12);
        assert!((m.slots[4].pose.y - 0.05).abs() < 1e-12);
        for bad in ["line:0", "line:x", "mesh:", "mesh:2,,2", "ring:3", ""] {
            assert!(Goal::parse(bad, &body).is_err(), "{bad}");
        }
        l.validate(&body).unwrap();
        m.validate(&body).unwrap();
    }

    #[test]
    fn rejects_uncoupled_and_overlapping_goals() {
        let body = RobotBody::default();
        let apart = Goal::from_toml(
            "[[slot]]\npose = [0.0, 0.0, 0.0]\n[[slot]]\npose = [-0.06, 0.0, 0.0]\n",
        )
        .unwrap();
        let err = apart.validate(&body).unwrap_err().to_string();
        assert!(err.contains("10.0 mm apart"), "{err}");
        let overlap = Goal::from_toml(
            "[[slot]]\npose = [0.0, 0.0, 0.0]\n[[slot]]\npose = [-0.04, 0.0, 0.0]\n",
        )
        .unwrap();
        assert!(overlap
            .validate(&body)
            .unwrap_err()
            .to_string()
            .contains("overlap"));
        let typo = Goal::from_toml("[[slot]]\npos = [0.0, 0.0, 0.0]\n");
        assert!(typo.is_err());
    }

    #[test]
    fn pins_front_and_back() {
        let body = RobotBody::default();
        let mut g = Goal::parse("mesh:2,2", &body).unwrap();
        g.pin_pilots("front,back".parse().unwrap()).unwrap();
        // front: column 1, k = 0 at x = L/2 (slot 2); back: column 0, k = 1 at x = −L (slot 1)
        assert_eq!(g.slots[2].kind, Some(RobotKind::Pilot));
        assert_eq!(g.slots[1].kind, Some(RobotKind::Pilot));
        assert_eq!(g.slots.iter().filter(|s| s.kind.is_some()).count(), 2);
        let mut one = Goal::line(1, &body);
        assert!(one.pin_pilots("front,back".parse().unwrap()).is_err());
        assert!("middle".parse::<PilotPins>().is_err());
    }
}
