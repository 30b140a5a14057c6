//! Paper Eq. 10: from a commanded (v, ω) to integer left/right PWM.
//!
//! `v = k_v (M_r + M_l)/2`, `ω = k_ω (M_r − M_l)`. We pick the integer pair
//! minimising `μ_v (v(M) − v*)² + μ_ω (ω(M) − ω*)²` subject to
//! `M_min ≤ |M_l|, |M_r| ≤ M_max`, or the stop (0, 0). The feasible set is
//! four boxes, one per sign case, plus the stop; for a fixed M_l the
//! objective is a convex parabola in M_r, so the best M_r in each sign range
//! is the clamped floor or ceiling of its vertex; see [`map_twist`] for how
//! few M_l values need trying.

use crate::robot::Calibration;
use serde::{Deserialize, Serialize};

/// One wheel command as sent to the firmware: signed PWM, left and right.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
pub struct WheelCommand {
    /// Left motor PWM.
    pub left: i32,
    /// Right motor PWM.
    pub right: i32,
}

impl WheelCommand {
    /// The stop command `0,0` (the firmware brakes).
    pub const STOP: WheelCommand = WheelCommand { left: 0, right: 0 };

    /// Whether this is the stop command.
    pub fn is_stop(&self) -> bool {
        *self == Self::STOP
    }
}

/// Weights of Eq. 10's objective.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PwmWeights {
    /// μ_v, on the linear-speed error.
    pub mu_v: f64,
    /// μ_ω, on the turn-rate error.
    pub mu_omega: f64,
}

/// The objective of Eq. 10 for one wheel pair (in the robot's own left/right,
/// before any wiring swap).
pub fn objective(
    cal: &Calibration,
    w: &PwmWeights,
    v: f64,
    omega: f64,
    left: i32,
    right: i32,
) -> f64 {
    let (l, r) = (left as f64, right as f64);
    let ev = cal.k_v * (r + l) / 2.0 - v;
    let ew = cal.k_omega * (r - l) - omega;
    w.mu_v * ev * ev + w.mu_omega * ew * ew
}

/// The (v, ω) that Eq. 10 predicts for a wheel pair.
pub fn predicted_twist(cal: &Calibration, cmd: WheelCommand) -> [f64; 2] {
    let (l, r) = (cmd.left as f64, cmd.right as f64);
    [cal.k_v * (r + l) / 2.0, cal.k_omega * (r - l)]
}

/// Eq. 10's exact integer optimum for (v, ω), in the robot's own left/right
/// (use [`to_wire`] to apply a wiring swap). Non-finite input gives the stop.
///
/// Per sign case, `φ(M_l) = min over real M_r` of the objective is convex in
/// M_l (the M_r range does not depend on M_l), and it bounds every integer
/// pair with that M_l from below. So we find φ's integer minimiser by
/// ternary search, walk outwards from it while φ is below the best pair found
/// so far, and for each M_l try the floor and ceiling of the best real M_r.
/// That is exact and visits a handful of M_l values instead of all of them.
pub fn map_twist(cal: &Calibration, w: &PwmWeights, v: f64, omega: f64) -> WheelCommand {
    if !(v.is_finite() && omega.is_finite()) {
        return WheelCommand::STOP;
    }
    let lo = cal.m_min.max(1);
    let hi = cal.m_max.max(lo);
    let mut best = WheelCommand::STOP;
    let mut best_cost = objective(cal, w, v, omega, 0, 0);
    // For fixed M_l the objective is a·M_r² + b(M_l)·M_r + c; vertex −b/2a.
    let a = w.mu_v * cal.k_v * cal.k_v / 4.0 + w.mu_omega * cal.k_omega * cal.k_omega;
    let vertex = |l: f64| {
        let b = w.mu_v * cal.k_v * (cal.k_v * l / 2.0 - v)
            + 2.0 * w.mu_omega * cal.k_omega * (-cal.k_omega * l - omega);
        -b / (2.0 * a)
    };
    let ranges = [(lo, hi), (-hi, -lo)];
    for &(l_lo, l_hi) in &ranges {
        for &(r_lo, r_hi) in &ranges {
            let real_r = |l: i32| vertex(l as f64).clamp(r_lo as f64, r_hi as f64);
            let phi = |l: i32| {
                let r = real_r(l);
                let lf = l as f64;
                let ev = cal.k_v * (r + lf) / 2.0 - v;
                let ew = cal.k_omega * (r - lf) - omega;
                w.mu_v * ev * ev + w.mu_omega * ew * ew
            };
            // integer argmin of the convex φ on [l_lo, l_hi]
            let (mut x, mut y) = (l_lo, l_hi);
            while y - x > 2 {
                let m1 = x + (y - x) / 3;
                let m2 = y - (y - x) / 3;
                if phi(m1) <= phi(m2) {
                    y = m2;
                } else {
                    x = m1;
                }
            }
            let start = (x..=y)
                .min_by(|&p, &q| phi(p).total_cmp(&phi(q)))
                .unwrap_or(x);
            let visit = |l: i32, best: &mut WheelCommand, best_cost: &mut f64| -> bool {
                if phi(l) >= *best_cost {
                    return false;
                }
                let c = real_r(l);
                for right in [c.floor() as i32, c.ceil() as i32] {
                    let right = right.clamp(r_lo, r_hi);
                    let cost = objective(cal, w, v, omega, l, right);
                    if cost < *best_cost - 1e-18 {
                        *best_cost = cost;
                        *best = WheelCommand { left: l, right };
                    }
                }
                true
            };
            let mut l = start;
            while l <= l_hi && visit(l, &mut best, &mut best_cost) {
                l += 1;
            }
            let mut l = start - 1;
            while l >= l_lo && visit(l, &mut best, &mut best_cost) {
                l -= 1;
            }
        }
    }
    best
}

/// The wire commands for one tick: Eq. 10 on each robot's (v, ω) with its
/// calibration, then its wiring. The simulation and the daemon both call
/// this, so the same twists give the same commands.
pub fn wheel_commands(
    robots: &[crate::robot::RobotSpec],
    w: &PwmWeights,
    twists: &[[f64; 2]],
) -> Vec<WheelCommand> {
    robots
        .iter()
        .zip(twists)
        .map(|(r, u)| to_wire(&r.calibration, map_twist(&r.calibration, w, u[0], u[1])))
        .collect()
}

/// Applies the robot's wiring: swaps left and right when `swap_wheels`.
pub fn to_wire(cal: &Calibration, cmd: WheelCommand) -> WheelCommand {
    if cal.swap_wheels {
        WheelCommand {
            left: cmd.right,
            right: cmd.left,
        }
    } else {
        cmd
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::robot::RobotKind;
    use rand::{Rng, SeedableRng};
    use rand_pcg::Pcg64;

    fn brute_force(cal: &Calibration, w: &PwmWeights, v: f64, omega: f64) -> f64 {
        let mut best = objective(cal, w, v, omega, 0, 0);
        let allowed = |m: i32| (cal.m_min..=cal.m_max).contains(&m.abs());
        for l in -cal.m_max..=cal.m_max {
            if !allowed(l) {
                continue;
            }
            for r in -cal.m_max..=cal.m_max {
                if allowed(r) {
                    best = best.min(objective(cal, w, v, omega, l, r));
                }
            }
        }
        best
    }

    #[test]
    fn matches_brute_force_over_every_integer_pair() {
        let mut rng = Pcg64::seed_from_u64(1);
        for kind in [RobotKind::NonPilot, RobotKind::Pilot] {
            let cal = Calibration {
                m_max: 120,
                ..Calibration::for_kind(kind)
            };
            for _ in 0..40 {
                let w = PwmWeights {
                    mu_v: rng.random_range(0.1..2.0),
                    mu_omega: rng.random_range(0.001..1.0),
                };
                let v = rng.random_range(-0.3..0.3);
                let omega = rng.random_range(-4.0..4.0);
                let cmd = map_twist(&cal, &w, v, omega);
                let got = objective(&cal, &w, v, omega, cmd.left, cmd.right);
                let best = brute_force(&cal, &w, v, omega);
                assert!(
                    got <= best + 1e-15,
                    "{kind:?} v={v} ω={omega}: {got} vs {best}"
                );
                assert!(cmd.is_stop() || (cal.m_min..=cal.m_max).contains(&cmd.left.abs()));
                assert!(cmd.is_stop() || (cal.m_min..=cal.m_max).contains(&cmd.right.abs()));
            }
        }
    }

    #[test]
    fn small_twists_stop_and_swap_applies() {
        let cal = Calibration::for_kind(RobotKind::NonPilot);
        let w = PwmWeights {
            mu_v: 1.0,
            mu_omega: 0.01,
        };
        assert!(map_twist(&cal, &w, 0.0, 0.0).is_stop());
        assert!(map_twist(&cal, &w, 0.001, 0.0).is_stop());
        assert!(map_twist(&cal, &w, f64::NAN, 0.0).is_stop());
        let fwd = map_twist(&cal, &w, 0.06, 0.0);
        assert_eq!(
            fwd,
            WheelCommand {
                left: 100,
                right: 100
            }
        );
        let pilot = Calibration::for_kind(RobotKind::Pilot);
        let c = WheelCommand {
            left: 80,
            right: 120,
        };
        assert_eq!(
            to_wire(&pilot, c),
            WheelCommand {
                left: 120,
                right: 80
            }
        );
        assert_eq!(to_wire(&cal, c), c);
        let back = predicted_twist(&cal, fwd);
        assert!((back[0] - 0.06).abs() < 1e-12 && back[1] == 0.0);
    }
}
