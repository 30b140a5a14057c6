//! What each robot does in a tick: its role.
//!
//! Every tick the configuration controller decides one role per robot from
//! the goal pairs' phases and the assemblies (Alg. 3 lines 5–10: who is busy,
//! who moves, who mimics), before any command is computed; each role then
//! has one way of computing its target input û. The filters that keep the
//! ways clear take a robot over where they must (`control::make_way`,
//! `control::release`, `control::give_way`), and its role says so. The
//! tick report carries the final role of every robot.

use serde::Serialize;

/// One robot's role in one tick. `pair` is an index into the plan's goal
/// pairs (execution order), `leader` and `from` are robot indices.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Role {
    /// In its slot (the root, or a robot placed) with nothing to drive:
    /// held still.
    InPlace,
    /// Not in place and in no executing pair: waits for its pair's turn.
    Idle,
    /// The moving side of executing pair `pair`, docking to its parent in
    /// place (Eq. 2 and the approach, `control::align`).
    Docking { pair: usize },
    /// A lone pilot docking by itself along its own curvature-bounded path
    /// (`control::pilot_path`).
    PilotDocking { pair: usize },
    /// The parent of executing pair `pair`, a column head, placing itself
    /// at its staging pose beside the structure.
    Placing { pair: usize },
    /// The child of executing pair `pair`, waiting while its parent places
    /// itself.
    StandingBy { pair: usize },
    /// A lone pilot whose pair `pair` waits (its turn, or its parent's
    /// placement): it drives to a waiting pose out along its slot's axis
    /// and stands there.
    PilotWaiting { pair: usize },
    /// A member of an assembly whose motion the robot `leader` sets: it
    /// moves with the assembly's one twist (Alg. 3 line 10,
    /// `control::assembly`).
    Follower { leader: usize },
    /// An idle robot standing in a docking corridor, driving straight out
    /// of it (`control::make_way`).
    MakingWay,
    /// Leading its assembly out of an unplanned coupling with robot `from`
    /// (`control::release`).
    Releasing { from: usize },
    /// Held still while the robot `by` leads its assembly out of an
    /// unplanned coupling with this robot's (`control::release`).
    Held { by: usize },
    /// A lone mover standing still this tick so that another one, whose
    /// path would meet its own, passes first (`control::give_way`).
    GivingWay,
}

impl Role {
    /// The goal pair this role works on, if any.
    pub fn pair(&self) -> Option<usize> {
        match *self {
            Role::Docking { pair }
            | Role::PilotDocking { pair }
            | Role::Placing { pair }
            | Role::StandingBy { pair }
            | Role::PilotWaiting { pair } => Some(pair),
            _ => None,
        }
    }
}

impl std::fmt::Display for Role {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match *self {
            Role::InPlace => write!(f, "in place"),
            Role::Idle => write!(f, "idle"),
            Role::Docking { pair } => write!(f, "docking (pair {pair})"),
            Role::PilotDocking { pair } => write!(f, "pilot docking (pair {pair})"),
            Role::Placing { pair } => write!(f, "placing (pair {pair})"),
            Role::StandingBy { pair } => write!(f, "standing by (pair {pair})"),
            Role::PilotWaiting { pair } => write!(f, "pilot waiting (pair {pair})"),
            Role::Follower { leader } => write!(f, "follower (leader {leader})"),
            Role::MakingWay => write!(f, "making way"),
            Role::Releasing { from } => write!(f, "releasing (from {from})"),
            Role::Held { by } => write!(f, "held (for {by})"),
            Role::GivingWay => write!(f, "giving way"),
        }
    }
}
