//! An assembly moves by one twist (paper Eq. 5–8: the maintenance QP keeps
//! its connection pairs; this gives it targets that agree with each other).
//!
//! Alg. 3 line 10 gives every robot of an assembly its leader's (v, ω).
//! That is one rigid motion only while ω = 0: turning, a member beside or
//! behind the leader must drive faster or slower than it, and with equal
//! commands the members pull against each other through their knobs. And a
//! member commanded below its start-up PWM does not drive at all while the
//! others push it, which strains the knobs the same way: knobs popped when
//! one member drove an assembly while the others were held or mimicked.
//!
//! Here the leader's (v, ω) is read as the assembly's twist: the velocity
//! of the leader's centre along its heading, and the turn rate Ω. Member i
//! at p_i with heading h_i gets `v_i = (v·h_l + Ω × (p_i − p_l)) · h_i`,
//! `ω_i = Ω` (the rigid velocity field, projected on what its wheels can
//! drive), and the whole twist is scaled up until every member that has to
//! move drives at least its slowest real speed (its start-up speed; a pilot
//! included), and down until none exceeds its top speed.

use crate::geometry::Pose;

/// A member of an assembly: its pose and the speeds its wheels can drive.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Member {
    /// Pose, m and rad.
    pub pose: Pose,
    /// The slowest it really drives (its start-up speed), m/s.
    pub min_speed: f64,
    /// Its top speed, m/s.
    pub max_speed: f64,
}

/// A member whose share of the motion is below this fraction of the
/// leader's speed is not asked to reach its start-up speed (it sits near
/// the instantaneous centre of rotation).
const SMALL_SHARE: f64 = 0.5;

/// Each member's (v, ω) when the assembly moves by `twist` (v along the
/// heading of `leader`, ω), in the order of `members`; see the module doc.
/// A zero twist stays zero.
pub fn member_commands(leader: &Pose, twist: [f64; 2], members: &[Member]) -> Vec<[f64; 2]> {
    let [v, omega] = twist;
    if v == 0.0 && omega == 0.0 {
        return vec![[0.0, 0.0]; members.len()];
    }
    let (sl, cl) = leader.theta.sin_cos();
    let along = |m: &Member, scale: f64| {
        let (vx, vy) = (scale * v * cl, scale * v * sl);
        let (rx, ry) = (m.pose.x - leader.x, m.pose.y - leader.y);
        let w = scale * omega;
        // velocity of the member's centre: V + Ω × r
        let (ux, uy) = (vx - w * ry, vy + w * rx);
        let (s, c) = m.pose.theta.sin_cos();
        ux * c + uy * s
    };
    // Raise the twist until every member that moves with it drives at
    // least its start-up speed, then lower it until none is too fast.
    let mut scale = 1.0f64;
    for m in members {
        let u = along(m, 1.0).abs();
        if u > SMALL_SHARE * v.abs() && u > 0.0 {
            scale = scale.max(m.min_speed / u);
        }
    }
    for m in members {
        let u = along(m, scale).abs();
        if u > m.max_speed && u > 0.0 {
            scale *= m.max_speed / u;
        }
    }
    members
        .iter()
        .map(|m| [along(m, scale), scale * omega])
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn member(x: f64, y: f64, theta: f64, min_speed: f64) -> Member {
        Member {
            pose: Pose::new(x, y, theta),
            min_speed,
            max_speed: 0.2,
        }
    }

    /// Two members' centre velocities that a rigid twist gives them agree
    /// with the commands: the relative velocity along the line between them
    /// is zero (they neither pull apart nor push together).
    #[test]
    fn members_of_a_turning_column_agree_with_one_twist() {
        let l = 0.05;
        // a column of three along +x, leader at the front
        let ms = [
            member(0.0, 0.0, 0.0, 0.0),
            member(-l, 0.0, 0.0, 0.0),
            member(-2.0 * l, 0.0, 0.0, 0.0),
        ];
        let u = member_commands(&ms[0].pose, [0.05, 0.3], &ms);
        // in a column the heading-aligned parts are equal, the turn the same
        for c in &u {
            assert!((c[0] - 0.05).abs() < 1e-12 && (c[1] - 0.3).abs() < 1e-12);
        }
        // a row side by side: the outer member drives faster in the turn
        let row = [member(0.0, 0.0, 0.0, 0.0), member(0.0, l, 0.0, 0.0)];
        let u = member_commands(&row[0].pose, [0.05, 0.3], &row);
        assert!((u[1][0] - (0.05 - 0.3 * l)).abs() < 1e-12, "{u:?}");
        assert!(u[1][0] < u[0][0], "left of a left turn is the inside");
    }

    #[test]
    fn the_twist_is_raised_to_what_the_slowest_member_drives() {
        let l = 0.05;
        // a pilot (start-up 0.1 m/s) behind a non-pilot asked for 0.04 m/s
        let ms = [member(0.0, 0.0, 0.0, 0.04), member(-l, 0.0, 0.0, 0.1)];
        let u = member_commands(&ms[0].pose, [0.04, 0.0], &ms);
        assert!(
            (u[0][0] - 0.1).abs() < 1e-12 && (u[1][0] - 0.1).abs() < 1e-12,
            "{u:?}"
        );
        // the direction is kept, and no member beyond its top speed
        let u = member_commands(&ms[0].pose, [-0.5, 0.0], &ms);
        assert!(u.iter().all(|c| (c[0] + 0.2).abs() < 1e-12), "{u:?}");
        // a member facing the other way drives backwards
        let turned = [
            member(0.0, 0.0, 0.0, 0.0),
            member(-l, 0.0, std::f64::consts::PI, 0.0),
        ];
        let u = member_commands(&turned[0].pose, [0.05, 0.0], &turned);
        assert!((u[1][0] + 0.05).abs() < 1e-12, "{u:?}");
        assert_eq!(
            member_commands(&ms[0].pose, [0.0, 0.0], &ms),
            vec![[0.0, 0.0]; 2]
        );
    }
}
