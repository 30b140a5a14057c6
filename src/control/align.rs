//! Single connection pair alignment (paper Sec. III-A, Eq. 2).
//!
//! `u = J⁺ [Δc_x, Δc_y, Δθ]` with `Δθ = atan2(Δc_y, Δc_x) − θ + θ_bias`
//! wrapped into (−π/2, π/2], so a robot whose target lies behind it backs up.
//! We wrap `atan2(Δc_y, Δc_x) − θ` and add θ_bias after the wrap: wrapping
//! the sum lets the bias flip a robot between driving and backing up near
//! ±π/2, where it then chatters in place (seen in the plain-kinematics test).
//!
//! J of Eq. 1 has orthonormal columns, so `J⁺ = Jᵀ`:
//! `v = cos θ·Δc_x + sin θ·Δc_y` (the error along the heading) and `ω = Δθ`.
//!
//! **θ_bias rule.** The paper adds θ_bias "when the connection pair will lead
//! the robots to align side by side" without giving it. We take it from the
//! polar-coordinate pose controller (Aicardi et al. 1995, Astolfi 1999):
//! with β = wrap(φ − γ), the angle between the target heading φ and the
//! direction γ = atan2(Δc_y, Δc_x) towards the target,
//! `θ_bias = (k_β / k_α)·β` (k_β < 0). The robot then over-steers away from
//! the target line first so that it arrives *with the goal's relative
//! heading*, which is what pushes a knob into a hole; for a nose-to-tail
//! approach along the target's own axis β = 0 and θ_bias vanishes, as in
//! the paper. With k_ρ > 0, k_β < 0 and k_α > k_ρ the law converges to the
//! target pose for a unicycle.
//!
//! We apply Eq. 2 to the moving robot's body frame, aiming it at the pose in
//! which its connection point meets its partner's; reaching that pose and
//! meeting the connection point are the same thing once the heading matches.

use crate::geometry::{wrap_angle, wrap_half, Pose};

/// Gains of the alignment law.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AlignGains {
    /// Gain on the along-heading distance term, 1/s.
    pub k_rho: f64,
    /// Gain on the heading term Δθ, 1/s.
    pub k_alpha: f64,
    /// Gain of θ_bias, 1/s (≤ 0; 0 disables θ_bias).
    pub k_beta: f64,
}

/// J⁺ of Eq. 1 applied to `[Δx, Δy, Δθ]` for a robot at heading `theta`.
pub fn jacobian_pinv(theta: f64, d: [f64; 3]) -> [f64; 2] {
    let (s, c) = theta.sin_cos();
    [c * d[0] + s * d[1], d[2]]
}

/// θ_bias for a robot about to move towards `target` (see the module docs).
pub fn theta_bias(robot: &Pose, target: &Pose, gains: &AlignGains) -> f64 {
    let dx = target.x - robot.x;
    let dy = target.y - robot.y;
    if dx.hypot(dy) < 1e-12 {
        return 0.0;
    }
    let gamma = dy.atan2(dx);
    // Backing up, the robot's effective heading and the one it must arrive
    // with both turn by π; the direction towards the target does not.
    let forward = wrap_angle(gamma - robot.theta).abs() <= std::f64::consts::FRAC_PI_2;
    let phi = if forward { target.theta } else { target.theta + std::f64::consts::PI };
    let beta = wrap_angle(phi - gamma);
    (gains.k_beta / gains.k_alpha) * beta
}

/// Paper Eq. 2 with gains and θ_bias: the (v, ω) that drives `robot` towards
/// the pose `target`.
pub fn align_to_pose(robot: &Pose, target: &Pose, gains: &AlignGains) -> [f64; 2] {
    let dx = target.x - robot.x;
    let dy = target.y - robot.y;
    let rho = dx.hypot(dy);
    if rho < 1e-9 {
        // At the point: only the heading is left, and a unicycle cannot turn
        // on the spot inside the feasibility region; report the heading error
        // so the QP can trade a little motion for it.
        return [0.0, gains.k_alpha * wrap_half(target.theta - robot.theta)];
    }
    let bias = theta_bias(robot, target, gains);
    let gamma = dy.atan2(dx);
    // The wrap picks the direction of travel; θ_bias is added after it, so
    // that it cannot flip the robot between driving forward and backing up.
    let dtheta = wrap_half(gamma - robot.theta) + bias;
    let u = jacobian_pinv(robot.theta, [dx, dy, dtheta]);
    [gains.k_rho * u[0], gains.k_alpha * u[1]]
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Matrix3x2;

    /// J⁺ in closed form equals the Moore–Penrose pseudo-inverse of Eq. 1's J.
    #[test]
    fn closed_form_pinv_matches_svd() {
        for k in 0..24 {
            let theta = -3.0 + 0.26 * k as f64;
            let j = Matrix3x2::new(theta.cos(), 0.0, theta.sin(), 0.0, 0.0, 1.0);
            let pinv = j.pseudo_inverse(1e-12).unwrap();
            let d = nalgebra::Vector3::new(0.3, -0.7, 0.2);
            let u = pinv * d;
            let ours = jacobian_pinv(theta, [d[0], d[1], d[2]]);
            assert!((u[0] - ours[0]).abs() < 1e-12 && (u[1] - ours[1]).abs() < 1e-12);
        }
    }

    fn gains() -> AlignGains {
        AlignGains { k_rho: 1.0, k_alpha: 3.0, k_beta: -1.0 }
    }

    #[test]
    fn backs_up_to_a_target_behind() {
        let robot = Pose::new(0.0, 0.0, 0.0);
        let target = Pose::new(-0.1, 0.0, 0.0);
        let u = align_to_pose(&robot, &target, &gains());
        assert!(u[0] < 0.0);
        assert!(u[1].abs() < 1e-12);
    }

    #[test]
    fn no_bias_on_the_target_axis_and_oversteer_beside_it() {
        let target = Pose::new(0.0, 0.0, 0.0);
        let behind = Pose::new(-0.2, 0.0, 0.0);
        assert!(theta_bias(&behind, &target, &gains()).abs() < 1e-12);
        // target ahead-left, target heading 0: the direction is left of the
        // heading, so the robot over-steers further left first.
        let right_of_line = Pose::new(-0.2, -0.05, 0.0);
        let b = theta_bias(&right_of_line, &target, &gains());
        assert!(b > 0.0, "{b}");
    }

    /// Plain unicycle integration: the law reaches the pose from the side.
    #[test]
    fn converges_to_the_target_pose() {
        let target = Pose::new(0.0, 0.0, 0.0);
        for start in [
            Pose::new(-0.3, 0.1, 0.5),
            Pose::new(-0.2, -0.15, -1.0),
            Pose::new(0.2, 0.1, 0.0),
            Pose::new(-0.1, 0.2, 2.5),
        ] {
            let mut p = start;
            let dt = 0.01;
            for _ in 0..3000 {
                let u = align_to_pose(&p, &target, &gains());
                let v = u[0].clamp(-0.2, 0.2);
                let w = u[1].clamp(-1.5, 1.5);
                p = Pose::new(
                    p.x + v * dt * p.theta.cos(),
                    p.y + v * dt * p.theta.sin(),
                    wrap_angle(p.theta + w * dt),
                );
            }
            assert!(p.distance(&target) < 2e-3, "{start:?} -> {p:?}");
            assert!(wrap_half(p.theta).abs() < 0.05, "{start:?} -> {p:?}");
        }
    }
}
