//! Paper Alg. 2, `AssignConnectionPairs`: centre alignment (Eq. 9), goal
//! connection pairs sorted by goal distance, and the assignment of robots to
//! goal slots that minimises the sum of squared position distances among the
//! assignments that honour the goal's kind pins.

use super::PlanError;
use crate::geometry::{wrap_angle, Pose};
use crate::robot::RobotKind;

/// Paper Eq. 9, `p'_g = p_g − mean(p_g) + mean(p)`, with the goal also turned
/// by `heading` (rad) about its centre. Returns the aligned slot poses and the
/// pose of the goal frame in the world.
pub fn align_center(goal: &[Pose], robots: &[Pose], heading: f64) -> (Vec<Pose>, Pose) {
    let mean = |ps: &[Pose]| {
        let n = ps.len().max(1) as f64;
        (
            ps.iter().map(|p| p.x).sum::<f64>() / n,
            ps.iter().map(|p| p.y).sum::<f64>() / n,
        )
    };
    let (gx, gy) = mean(goal);
    let (rx, ry) = mean(robots);
    let (s, c) = heading.sin_cos();
    let frame = Pose::new(
        rx - (c * gx - s * gy),
        ry - (s * gx + c * gy),
        wrap_angle(heading),
    );
    (goal.iter().map(|g| frame.compose(g)).collect(), frame)
}

/// Circular mean of the robots' headings, or 0 when they cancel out.
pub fn mean_heading(robots: &[Pose]) -> f64 {
    let (s, c) = robots.iter().fold((0.0, 0.0), |(s, c), p| {
        (s + p.theta.sin(), c + p.theta.cos())
    });
    if s.hypot(c) < 1e-9 * robots.len().max(1) as f64 {
        0.0
    } else {
        s.atan2(c)
    }
}

/// Assigns robots to slots: `result[slot] = robot`, minimising
/// `Σ ‖p'_g(slot) − p(robot)‖²` over the assignments in which every pinned slot
/// holds a robot of its kind (Hungarian / Jonker–Volgenant via `lsap`).
pub fn assign_slots(
    aligned: &[Pose],
    pins: &[Option<RobotKind>],
    robots: &[Pose],
    kinds: &[RobotKind],
) -> Result<Vec<usize>, PlanError> {
    let n = aligned.len();
    if robots.len() != n || kinds.len() != n || pins.len() != n {
        return Err(PlanError::SizeMismatch {
            slots: n,
            robots: robots.len(),
        });
    }
    for kind in [RobotKind::Pilot, RobotKind::NonPilot] {
        let wanted = pins.iter().filter(|p| **p == Some(kind)).count();
        let have = kinds.iter().filter(|k| **k == kind).count();
        if wanted > have {
            return Err(PlanError::UnsatisfiablePins(format!(
                "the goal pins {wanted} slot(s) to {} robots but the roster has {have}",
                kind.as_str()
            )));
        }
    }
    if n == 0 {
        return Ok(Vec::new());
    }
    let mut cost = vec![0.0; n * n];
    let mut max_cost: f64 = 0.0;
    for s in 0..n {
        for r in 0..n {
            let d = aligned[s].distance(&robots[r]);
            cost[s * n + r] = d * d;
            max_cost = max_cost.max(d * d);
        }
    }
    if !max_cost.is_finite() {
        return Err(PlanError::BadPoses("a robot pose is not finite".into()));
    }
    // Any assignment that uses a forbidden entry costs more than any that does not.
    let forbidden = 1.0 + (n as f64 + 1.0) * max_cost;
    let allowed = |s: usize, r: usize| pins[s].is_none_or(|k| k == kinds[r]);
    for s in 0..n {
        for r in 0..n {
            if !allowed(s, r) {
                cost[s * n + r] = forbidden;
            }
        }
    }
    let (rows, cols) =
        lsap::solve(n, n, &cost, false).map_err(|e| PlanError::Assignment(format!("{e:?}")))?;
    let mut slot_robot = vec![usize::MAX; n];
    for (s, r) in rows.into_iter().zip(cols) {
        slot_robot[s] = r;
    }
    if let Some(s) = (0..n).find(|&s| slot_robot[s] >= n || !allowed(s, slot_robot[s])) {
        return Err(PlanError::Assignment(format!(
            "the assignment solver left slot {s} without a robot of its pinned kind"
        )));
    }
    Ok(slot_robot)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_pcg::Pcg64;

    fn permutations(n: usize) -> Vec<Vec<usize>> {
        if n == 0 {
            return vec![vec![]];
        }
        let mut out = Vec::new();
        for p in permutations(n - 1) {
            for k in 0..=p.len() {
                let mut q = p.clone();
                q.insert(k, n - 1);
                out.push(q);
            }
        }
        out
    }

    #[test]
    fn assignment_matches_brute_force_with_pins() {
        let mut rng = Pcg64::seed_from_u64(11);
        for n in 1..=7 {
            let perms = permutations(n);
            for case in 0..6 {
                let slots: Vec<Pose> = (0..n)
                    .map(|_| {
                        Pose::new(
                            rng.random_range(-0.3..0.3),
                            rng.random_range(-0.3..0.3),
                            0.0,
                        )
                    })
                    .collect();
                let robots: Vec<Pose> = (0..n)
                    .map(|_| {
                        Pose::new(
                            rng.random_range(-0.3..0.3),
                            rng.random_range(-0.3..0.3),
                            0.0,
                        )
                    })
                    .collect();
                let kinds: Vec<RobotKind> = (0..n)
                    .map(|r| {
                        if r < case % 3 {
                            RobotKind::Pilot
                        } else {
                            RobotKind::NonPilot
                        }
                    })
                    .collect();
                let pins: Vec<Option<RobotKind>> = (0..n)
                    .map(|s| {
                        if s < case % 3 && s < n {
                            Some(RobotKind::Pilot)
                        } else {
                            None
                        }
                    })
                    .collect();
                let cost = |p: &[usize]| -> f64 {
                    p.iter()
                        .enumerate()
                        .map(|(s, &r)| slots[s].distance(&robots[r]).powi(2))
                        .sum()
                };
                let allowed = |p: &[usize]| {
                    p.iter()
                        .enumerate()
                        .all(|(s, &r)| pins[s].is_none_or(|k| k == kinds[r]))
                };
                let best = perms
                    .iter()
                    .filter(|p| allowed(p))
                    .map(|p| cost(p))
                    .fold(f64::INFINITY, f64::min);
                let got = assign_slots(&slots, &pins, &robots, &kinds).unwrap();
                assert!(allowed(&got));
                assert!((cost(&got) - best).abs() < 1e-9, "n={n} case={case}");
            }
        }
    }

    #[test]
    fn unsatisfiable_pins_are_an_error() {
        let p = vec![Pose::default(); 2];
        let err = assign_slots(
            &p,
            &[Some(RobotKind::Pilot), Some(RobotKind::Pilot)],
            &p,
            &[RobotKind::Pilot, RobotKind::NonPilot],
        )
        .unwrap_err();
        assert!(err.to_string().contains("roster has 1"), "{err}");
    }

    #[test]
    fn centre_alignment_matches_means() {
        let goal = [Pose::new(0.0, 0.0, 0.0), Pose::new(-0.05, 0.0, 0.0)];
        let robots = [Pose::new(1.0, 2.0, 0.3), Pose::new(1.2, 2.2, -1.0)];
        let (aligned, _) = align_center(&goal, &robots, 0.7);
        let mx = (aligned[0].x + aligned[1].x) / 2.0;
        let my = (aligned[0].y + aligned[1].y) / 2.0;
        assert!((mx - 1.1).abs() < 1e-12 && (my - 2.1).abs() < 1e-12);
        assert!((aligned[0].theta - 0.7).abs() < 1e-12);
        assert!((aligned[0].distance(&aligned[1]) - 0.05).abs() < 1e-12);
    }
}
