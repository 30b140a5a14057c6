use super::*;
use crate::robot::RobotKind;
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64;

fn settings() -> QpSettings {
    QpSettings {
        epsilon: 0.004,
        weight_v: 1.0,
        weight_omega: 0.01,
        slack_quadratic: 1e8,
        slack_linear: 1e5,
        max_iter: 50,
    }
}

/// Eq. 5 against the exact g_wc = g_wo·g_oc for a small Δt.
#[test]
fn linearisation_matches_exact_transform_for_small_dt() {
    let mut rng = Pcg64::seed_from_u64(5);
    for _ in 0..200 {
        let pose = Pose::new(
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
            rng.random_range(-3.1..3.1),
        );
        let d = [
            rng.random_range(-0.025..0.025),
            rng.random_range(-0.025..0.025),
        ];
        let u = [rng.random_range(-0.2..0.2), rng.random_range(-1.5..1.5)];
        for dt in [1e-2, 1e-3] {
            // paper's g_wo after Δt: translation along the old heading, rotation by ωΔt
            let th = pose.theta + u[1] * dt;
            let exact = [
                pose.x + u[0] * dt * pose.theta.cos() + d[0] * th.cos() - d[1] * th.sin(),
                pose.y + u[0] * dt * pose.theta.sin() + d[0] * th.sin() + d[1] * th.cos(),
            ];
            let (m, c0) = contact_linearisation(&pose, d);
            let lin = [
                c0[0] + dt * (m[0][0] * u[0] + m[0][1] * u[1]),
                c0[1] + dt * (m[1][0] * u[0] + m[1][1] * u[1]),
            ];
            let err = (exact[0] - lin[0]).hypot(exact[1] - lin[1]);
            // second order in ωΔt: |d|·(ωΔt)²/2
            let bound = 0.036 * (u[1] * dt).powi(2) / 2.0 + 1e-15;
            assert!(err <= bound * 1.01, "dt={dt} err={err} bound={bound}");
        }
    }
}

fn random_case(rng: &mut Pcg64, n: usize) -> (Vec<QpRobot>, Vec<MaintainedPair>) {
    let robots: Vec<QpRobot> = (0..n)
        .map(|k| {
            let kind = if k % 3 == 0 {
                RobotKind::Pilot
            } else {
                RobotKind::NonPilot
            };
            QpRobot {
                pose: Pose::new(
                    -0.05 * k as f64,
                    rng.random_range(-0.001..0.001),
                    rng.random_range(-0.02..0.02),
                ),
                region: FeasibilityRegion::for_kind(kind),
                target: [rng.random_range(-0.2..0.2), rng.random_range(-2.0..2.0)],
                locked: rng.random_bool(0.1),
            }
        })
        .collect();
    let pairs = (1..n)
        .map(|k| MaintainedPair {
            robots: [k - 1, k],
            offsets: [[-0.025, 0.0], [0.025, 0.0]],
        })
        .collect();
    (robots, pairs)
}

/// Every constraint the QP reports as satisfied holds for its solution,
/// and every robot's command lies in its region half.
#[test]
fn solution_satisfies_what_it_reports() {
    let mut rng = Pcg64::seed_from_u64(9);
    let mut qp = MaintenanceQp::new();
    let st = settings();
    let mut solved = 0;
    for case in 0..60 {
        let n = 2 + case % 7;
        let (robots, pairs) = random_case(&mut rng, n);
        let out = qp.solve(&robots, &pairs, 0.01, &st);
        assert!(out.status.is_usable(), "{:?}", out.status);
        solved += 1;
        for (r, u) in robots.iter().zip(&out.u) {
            let sign = if r.target[0] < 0.0 { -1.0 } else { 1.0 };
            let cap = if r.locked { 0.0 } else { r.region.v_max };
            assert!(
                r.region.contains(sign, cap, u[0], u[1], 1e-5),
                "{r:?} {u:?}"
            );
        }
        for (k, p) in pairs.iter().enumerate() {
            let e = predicted_error(&robots, p, &out.u, 0.01);
            assert!((e - out.pair_error[k]).abs() < 1e-12);
            if out.pair_satisfied[k] {
                assert!(e <= st.epsilon + 1e-6, "pair {k}: {e}");
            }
        }
        // pairs that start within ε can always be kept (u = 0 keeps them)
        assert!(out.pair_satisfied.iter().all(|s| *s));
    }
    assert_eq!(solved, 60);
}

/// A pair already drifted far past ε cannot be closed within one tick:
/// the QP still answers, with the pair flagged, not a panic.
#[test]
fn infeasible_pair_yields_safe_command_and_status() {
    let region = FeasibilityRegion::for_kind(RobotKind::NonPilot);
    let robots = vec![
        QpRobot {
            pose: Pose::new(0.0, 0.0, 0.0),
            region,
            target: [0.1, 0.0],
            locked: false,
        },
        QpRobot {
            pose: Pose::new(-0.09, 0.0, 0.0),
            region,
            target: [-0.1, 0.0],
            locked: false,
        },
    ];
    let pairs = vec![MaintainedPair {
        robots: [0, 1],
        offsets: [[-0.025, 0.0], [0.025, 0.0]],
    }];
    let mut qp = MaintenanceQp::new();
    let out = qp.solve(&robots, &pairs, 0.01, &settings());
    assert!(out.status.is_usable());
    assert!(!out.pair_satisfied[0]);
    // the robots are not driven further apart
    assert!(out.u[0][0] <= 1e-6 && out.u[1][0] >= -1e-6, "{:?}", out.u);
    for (r, u) in robots.iter().zip(&out.u) {
        assert!(r.region.contains(
            if r.target[0] < 0.0 { -1.0 } else { 1.0 },
            1.0,
            u[0],
            u[1],
            1e-5
        ));
    }
    // garbage in: a status, all still
    let mut bad = robots.clone();
    bad[0].target[0] = f64::NAN;
    let out = qp.solve(&bad, &pairs, 0.01, &settings());
    assert_eq!(out.status, QpStatus::InvalidInput);
    assert!(out.fallback && out.u.iter().all(|u| *u == [0.0, 0.0]));
    let out = qp.solve(
        &robots,
        &[MaintainedPair {
            robots: [0, 5],
            offsets: [[0.0; 2]; 2],
        }],
        0.01,
        &settings(),
    );
    assert_eq!(out.status, QpStatus::InvalidInput);
}

#[test]
fn reuse_gives_the_same_answer_as_a_fresh_build() {
    let mut rng = Pcg64::seed_from_u64(21);
    let (robots, pairs) = random_case(&mut rng, 6);
    let (robots2, _) = random_case(&mut rng, 6);
    let single = || MaintenanceQp::with_formulation(QpFormulation::Single);
    let mut a = single();
    a.solve(&robots, &pairs, 0.01, &settings());
    let reused = a.solve(&robots2, &pairs, 0.01, &settings());
    assert!(reused.reused);
    let fresh = single().solve(&robots2, &pairs, 0.01, &settings());
    for (x, y) in reused.u.iter().zip(&fresh.u) {
        assert!(
            (x[0] - y[0]).abs() < 1e-5 && (x[1] - y[1]).abs() < 1e-4,
            "{x:?} {y:?}"
        );
    }
}

/// A lent stopwatch times the solve (here a fake one that advances 1 s
/// a reading), and the commands are those of an untimed solve.
#[test]
fn a_lent_stopwatch_times_the_solve_and_changes_nothing_else() {
    use std::sync::atomic::{AtomicU64, Ordering};
    static READINGS: AtomicU64 = AtomicU64::new(0);
    fn fake() -> f64 {
        READINGS.fetch_add(1, Ordering::Relaxed) as f64
    }
    let mut rng = Pcg64::seed_from_u64(33);
    let (robots, pairs) = random_case(&mut rng, 4);
    let single = || MaintenanceQp::with_formulation(QpFormulation::Single);
    let mut timed = single();
    timed.set_stopwatch(Some(fake));
    let a = timed.solve(&robots, &pairs, 0.01, &settings());
    let b = single().solve(&robots, &pairs, 0.01, &settings());
    assert_eq!(a.solve_time_s, 1.0);
    assert_eq!(READINGS.load(Ordering::Relaxed), 2);
    assert_eq!(a.u, b.u);
}

/// Chains of robots far apart: one block each.
fn chains(rng: &mut Pcg64, lengths: &[usize]) -> (Vec<QpRobot>, Vec<MaintainedPair>) {
    let mut robots = Vec::new();
    let mut pairs = Vec::new();
    for (c, &len) in lengths.iter().enumerate() {
        let (mut chain, chain_pairs) = random_case(rng, len);
        let base = robots.len();
        for r in &mut chain {
            r.pose.y += 0.5 * c as f64;
        }
        robots.extend(chain);
        pairs.extend(chain_pairs.into_iter().map(|p| MaintainedPair {
            robots: [p.robots[0] + base, p.robots[1] + base],
            offsets: p.offsets,
        }));
    }
    (robots, pairs)
}

/// Blocks solved apart give the optimum of the one problem (the
/// baseline) within the solver's tolerance, and keep one solver per
/// block.
#[test]
fn blocks_give_the_single_problems_optimum() {
    let mut rng = Pcg64::seed_from_u64(41);
    let st = settings();
    let mut blocks = MaintenanceQp::new();
    let mut single = MaintenanceQp::with_formulation(QpFormulation::Single);
    let mut seen = std::collections::BTreeMap::new();
    for case in 0..30 {
        let lengths = [2 + case % 3, 3, 1, 2 + case % 4];
        let (robots, pairs) = chains(&mut rng, &lengths);
        // over the longer step most blocks pull a pair apart
        let dt = if case % 2 == 0 { 0.01 } else { 0.05 };
        let a = blocks.solve(&robots, &pairs, dt, &st);
        let b = single.solve(&robots, &pairs, dt, &st);
        assert!(a.status.is_usable() && b.status.is_usable());
        *seen.entry(format!("{:?}", a.status)).or_insert(0) += 1;
        assert_eq!(a.pair_satisfied, b.pair_satisfied);
        // Within the solver's tolerance, which is below one PWM step
        // of the paper's calibration (0.65 mm/s, 0.0135 rad/s).
        for (x, y) in a.u.iter().zip(&b.u) {
            assert!(
                (x[0] - y[0]).abs() < 5e-4 && (x[1] - y[1]).abs() < 1e-2,
                "case {case}: {x:?} {y:?}"
            );
        }
        // the lone robot has no pair and no block
        assert!(blocks.solvers.len() <= 3 && single.solvers.len() == 1);
    }
    // both ways through a block: solved, and kept by the projections
    assert!(
        seen.contains_key("Solved") && seen.contains_key("TargetsFeasible"),
        "{seen:?}"
    );
    // a structure no longer seen drops its solver
    let (mut robots, pairs) = chains(&mut rng, &[2]);
    robots[0].target = [0.1, 0.0];
    robots[1].target = [-0.1, 0.0];
    robots[0].locked = false;
    robots[1].locked = false;
    let out = blocks.solve(&robots, &pairs, 0.05, &st);
    assert_eq!(out.status, QpStatus::Solved);
    assert_eq!(blocks.solvers.len(), 1);
}

/// Targets that already meet every row are the answer, exactly, with
/// no solver run; a target that would pull a pair apart is solved.
#[test]
fn feasible_targets_are_the_optimum_without_a_solve() {
    let region = FeasibilityRegion::for_kind(RobotKind::NonPilot);
    let robot = |x: f64, target: [f64; 2]| QpRobot {
        pose: Pose::new(x, 0.0, 0.0),
        region,
        target,
        locked: false,
    };
    let pairs = [MaintainedPair {
        robots: [0, 1],
        offsets: [[-0.025, 0.0], [0.025, 0.0]],
    }];
    let mut qp = MaintenanceQp::new();
    // both drive forward together: a rigid motion
    let together = [robot(0.0, [0.05, 0.0]), robot(-0.05, [0.05, 0.0])];
    let out = qp.solve(&together, &pairs, 0.01, &settings());
    assert_eq!(out.status, QpStatus::TargetsFeasible);
    assert_eq!(out.u, vec![[0.05, 0.0], [0.05, 0.0]]);
    assert_eq!(out.iterations, 0);
    assert!(out.pair_satisfied[0] && !out.fallback);
    // the front one reverses hard: the pair would open past ε
    let apart = [robot(0.0, [0.1, 0.0]), robot(-0.05, [-0.1, 0.0])];
    let out = qp.solve(&apart, &pairs, 0.05, &settings());
    assert_eq!(out.status, QpStatus::Solved);
    assert!(out.iterations > 0 && out.pair_satisfied[0]);
    let baseline = MaintenanceQp::with_formulation(QpFormulation::Single).solve(
        &together,
        &pairs,
        0.01,
        &settings(),
    );
    assert_eq!(baseline.status, QpStatus::Solved);
    for (x, y) in baseline.u.iter().zip([[0.05, 0.0]; 2]) {
        assert!((x[0] - y[0]).abs() < 1e-5 && (x[1] - y[1]).abs() < 1e-4);
    }
}

/// A lone non-pilot on the x axis at `x` (m) heading `theta`, driving at
/// 0.08 m/s.
fn driving(x: f64, theta: f64) -> QpRobot {
    QpRobot {
        pose: Pose::new(x, 0.0, theta),
        region: FeasibilityRegion::for_kind(RobotKind::NonPilot),
        target: [0.08, 0.0],
        locked: false,
    }
}

/// Two lone robots driving nose to nose: with no barrier row each gets its
/// target; with one the solver slows both to the closing speed the row
/// allows and keeps their turn rates, and a third robot whose target meets
/// its own row is left at its target.
#[test]
fn barrier_rows_slow_robots_that_close_on_each_other() {
    let robots = [
        driving(0.0, 0.0),
        driving(0.09, std::f64::consts::PI),
        driving(0.5, 0.0),
    ];
    let mut qp = MaintenanceQp::new();
    let free = qp.solve(&robots, &[], 0.01, &settings());
    assert_eq!(free.status, QpStatus::Trivial);
    assert!((free.u[0][0] - 0.08).abs() < 1e-9);
    let rows = [
        BarrierRow {
            robots: [0, 1],
            coef: [[1.0, 0.0], [1.0, 0.0]],
            bound: 0.1,
        },
        BarrierRow {
            robots: [1, 2],
            coef: [[0.0, 0.0], [-1.0, 0.0]],
            bound: 0.2,
        },
    ];
    let out = qp.solve_with_barriers(&robots, &[], &rows, 0.01, &settings());
    assert!(out.status.is_usable(), "{:?}", out.status);
    assert!(!out.fallback);
    assert!(rows[0].excess(&out.u) <= 1e-6, "{:?}", out.u);
    // the cheapest way to meet the row splits the slowing evenly
    assert!((out.u[0][0] - 0.05).abs() < 1e-4, "{:?}", out.u);
    assert!((out.u[1][0] - 0.05).abs() < 1e-4, "{:?}", out.u);
    assert!((out.u[2][0] - 0.08).abs() < 1e-5, "{:?}", out.u);
    // a row the targets already meet leaves them as they are, unsolved
    let loose = [BarrierRow {
        bound: 0.4,
        ..rows[0]
    }];
    let out = qp.solve_with_barriers(&robots, &[], &loose, 0.01, &settings());
    assert_eq!(out.status, QpStatus::Trivial);
    assert!((out.u[1][0] - 0.08).abs() < 1e-9);
}

/// A row the targets meet but the first solution breaks is added and the
/// problem solved again: robot 2 follows robot 1, which slows for robot 0
/// ahead of it, so robot 2 must slow too.
#[test]
fn a_barrier_row_broken_by_the_first_solution_is_added() {
    let robots = [
        driving(0.09, std::f64::consts::PI),
        driving(0.0, 0.0),
        driving(-0.07, 0.0),
    ];
    let rows = [
        // 0 and 1 nose to nose
        BarrierRow {
            robots: [0, 1],
            coef: [[1.0, 0.0], [1.0, 0.0]],
            bound: 0.1,
        },
        // 2 closes on 1 when it drives faster than 1
        BarrierRow {
            robots: [1, 2],
            coef: [[-1.0, 0.0], [1.0, 0.0]],
            bound: 0.01,
        },
    ];
    let mut qp = MaintenanceQp::new();
    let out = qp.solve_with_barriers(&robots, &[], &rows, 0.01, &settings());
    assert!(out.status.is_usable(), "{:?}", out.status);
    for row in &rows {
        assert!(row.excess(&out.u) <= 1e-5, "{row:?}: {:?}", out.u);
    }
    assert!(out.u[2][0] < 0.08 - 0.01, "{:?}", out.u);
}
