//! Hot paths: one controller tick (formed, beside the baseline: the QP as
//! one problem, always solved; and mid-formation for line and mesh goals,
//! N = 4 … 200), the QP alone (built per tick vs reused, per block vs one
//! problem),
//! planning (Alg. 1–2), a route round the robots into a half-formed mesh,
//! the Eq. 10 PWM mapping, Vicon datagram decoding
//! with frame assembly, and wheel-command encoding.
//!
//! `cargo bench --bench tick`; figures go to docs/performance.md.

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use puzzleswarm::control::qp::{
    MaintainedPair, MaintenanceQp, QpFormulation, QpRobot, QpSettings, QpStatus,
};
use puzzleswarm::control::{ConfigurationController, ControlParams};
use puzzleswarm::drive::{map_twist, PwmWeights};
use puzzleswarm::geometry::{Pose, RobotBody};
use puzzleswarm::plan::{make_plan, Goal, GoalHeading};
use puzzleswarm::robot::{Calibration, RobotKind, RobotSpec};
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64;
use std::hint::black_box;

/// A mesh of `cols` columns of `rows` robots.
fn mesh(cols: usize, rows: usize) -> String {
    format!("mesh:{}", vec![rows.to_string(); cols].join(","))
}

/// Robots at their goal slots with sub-millimetre noise: every goal pair is
/// connected and maintained, the QP has N−1 pairs (two point pairs each).
fn formed(cols: usize, rows: usize) -> (ConfigurationController, Vec<Pose>) {
    let body = RobotBody::default();
    let goal = Goal::parse(&mesh(cols, rows), &body).unwrap();
    let mut rng = Pcg64::seed_from_u64(1);
    let poses: Vec<Pose> = goal
        .poses()
        .iter()
        .map(|g| {
            Pose::new(
                g.x + rng.random_range(-3e-4..3e-4),
                g.y + rng.random_range(-3e-4..3e-4),
                g.theta + rng.random_range(-3e-3..3e-3),
            )
        })
        .collect();
    (controller(&goal, &poses), poses)
}

/// Alg. 3 on `goal` for non-pilots at `poses`, default gains.
fn controller(goal: &Goal, poses: &[Pose]) -> ConfigurationController {
    let robots = RobotSpec::roster(&vec![RobotKind::NonPilot; poses.len()]);
    ConfigurationController::for_goal(
        goal,
        robots,
        poses,
        &RobotBody::default(),
        GoalHeading::Fixed(0.0),
        ControlParams::default(),
    )
    .unwrap()
}

/// Mid-formation (`sim::loadgen::mid_formation_poses`: half the robots
/// coupled at their slots, the rest scattered), ticked until pairs are
/// executing; with the last tick's maintained point pairs, executing pairs
/// and QP status.
fn mid_formation(goal: &str) -> (ConfigurationController, Vec<Pose>, usize, usize, QpStatus) {
    let body = RobotBody::default();
    let goal = Goal::parse(goal, &body).unwrap();
    let poses = puzzleswarm::sim::loadgen::mid_formation_poses(&goal, 4);
    let mut c = controller(&goal, &poses);
    let mut out = None;
    for k in 0..20 {
        out = Some(c.tick(0.01 * k as f64, &poses).unwrap());
    }
    let report = out.unwrap().report;
    let executing = report
        .pairs
        .iter()
        .filter(|p| p.phase == puzzleswarm::control::PairPhase::Executing)
        .count();
    (c, poses, report.maintained, executing, report.qp_status)
}

fn bench_tick(c: &mut Criterion) {
    let mut g = c.benchmark_group("tick");
    for (cols, rows) in [(3, 3), (5, 5), (10, 10), (20, 10)] {
        let n = cols * rows;
        for (name, formulation) in [
            ("formed_mesh", QpFormulation::Blocks),
            ("formed_mesh_baseline", QpFormulation::Single),
        ] {
            let (mut ctl, poses) = formed(cols, rows);
            ctl.set_qp_formulation(formulation);
            let status = ctl.tick(0.0, &poses).unwrap().report.qp_status;
            eprintln!("{name}/{n}: QP {status:?}");
            let mut t = 0.0;
            g.bench_function(BenchmarkId::new(name, n), |b| {
                b.iter(|| {
                    t += 0.01;
                    black_box(ctl.tick(t, black_box(&poses)).unwrap())
                })
            });
        }
    }
    let sizes = [
        (4, 2),
        (9, 3),
        (16, 4),
        (25, 5),
        (50, 5),
        (100, 10),
        (200, 10),
    ];
    for (n, cols) in sizes {
        for (kind, goal) in [
            ("mid_line", format!("line:{n}")),
            ("mid_mesh", mesh(cols, n / cols)),
        ] {
            let (mut ctl, poses, maintained, executing, status) = mid_formation(&goal);
            eprintln!(
                "{kind}/{n}: {maintained} maintained point pairs, {executing} executing pairs, QP {status:?}"
            );
            let mut t = 1.0;
            g.bench_function(BenchmarkId::new(kind, n), |b| {
                b.iter(|| {
                    t += 0.01;
                    black_box(ctl.tick(t, black_box(&poses)).unwrap())
                })
            });
            if n >= 100 {
                ctl.set_qp_formulation(QpFormulation::Single);
                g.bench_function(BenchmarkId::new(format!("{kind}_baseline"), n), |b| {
                    b.iter(|| {
                        t += 0.01;
                        black_box(ctl.tick(t, black_box(&poses)).unwrap())
                    })
                });
            }
        }
    }
    g.finish();
}

fn bench_wire(c: &mut Criterion) {
    use puzzleswarm::wire::{command, vicon};
    let mut g = c.benchmark_group("wire");
    for n in [9usize, 100] {
        let names: Vec<String> = (0..n).map(|k| format!("p{}", 11 + k)).collect();
        let objects: Vec<vicon::ViconObject> = names
            .iter()
            .enumerate()
            .map(|(k, name)| {
                vicon::ViconObject::from_pose(name, &Pose::new(0.01 * k as f64, 0.2, 0.3))
            })
            .collect();
        let datagrams = vicon::encode_frame(1, &objects);
        let mut assembler = vicon::FrameAssembler::new(names);
        let mut frame = 1u32;
        let mut buf = datagrams.clone();
        g.bench_function(BenchmarkId::new("vicon_decode_assemble", n), |b| {
            b.iter(|| {
                frame += 1;
                let mut frames = 0;
                for (d, src) in buf.iter_mut().zip(&datagrams) {
                    d.copy_from_slice(src);
                    d[..4].copy_from_slice(&frame.to_le_bytes());
                    let decoded = vicon::decode(black_box(d)).unwrap();
                    frames += assembler.push(decoded).len();
                }
                black_box(frames)
            })
        });
    }
    let cmd = puzzleswarm::drive::WheelCommand {
        left: -123,
        right: 250,
    };
    g.bench_function("command_encode", |b| {
        b.iter(|| black_box(command::encode(black_box(cmd))))
    });
    g.finish();
}

fn qp_case(n: usize) -> (Vec<QpRobot>, Vec<MaintainedPair>, QpSettings) {
    let mut rng = Pcg64::seed_from_u64(2);
    let robots: Vec<QpRobot> = (0..n)
        .map(|k| QpRobot {
            pose: Pose::new(
                -0.05 * k as f64,
                rng.random_range(-5e-4..5e-4),
                rng.random_range(-0.01..0.01),
            ),
            region: puzzleswarm::robot::FeasibilityRegion::for_kind(RobotKind::NonPilot),
            target: [
                0.05 + rng.random_range(-0.01..0.01),
                rng.random_range(-0.2..0.2),
            ],
            locked: false,
        })
        .collect();
    let pairs = (1..n)
        .flat_map(|k| {
            [
                MaintainedPair {
                    robots: [k - 1, k],
                    offsets: [[-0.025, 0.025], [0.025, 0.025]],
                },
                MaintainedPair {
                    robots: [k - 1, k],
                    offsets: [[-0.025, -0.025], [0.025, -0.025]],
                },
            ]
        })
        .collect();
    let p = ControlParams::default();
    let st = QpSettings {
        epsilon: p.qp.epsilon,
        weight_v: p.qp.weight_v,
        weight_omega: p.qp.weight_omega,
        slack_quadratic: p.qp.slack_quadratic,
        slack_linear: p.qp.slack_linear,
        max_iter: p.qp.qp_max_iter,
    };
    (robots, pairs, st)
}

/// `blocks` chains of `n / blocks` robots each, 0.5 m apart: one QP block
/// per chain.
fn qp_blocks_case(n: usize, blocks: usize) -> (Vec<QpRobot>, Vec<MaintainedPair>, QpSettings) {
    let len = n / blocks;
    let (mut robots, chain, st) = qp_case(len);
    let one = robots.clone();
    let mut pairs = chain.clone();
    for b in 1..blocks {
        robots.extend(one.iter().map(|r| QpRobot {
            pose: Pose::new(r.pose.x, r.pose.y + 0.5 * b as f64, r.pose.theta),
            ..*r
        }));
        pairs.extend(chain.iter().map(|p| MaintainedPair {
            robots: [p.robots[0] + b * len, p.robots[1] + b * len],
            offsets: p.offsets,
        }));
    }
    (robots, pairs, st)
}

fn bench_qp(c: &mut Criterion) {
    let mut g = c.benchmark_group("qp");
    // Ten assemblies of ten: one problem each vs one for all.
    let (mut robots, pairs, st) = qp_blocks_case(100, 10);
    // every other robot backs away, over a 50 ms step that opens each pair
    // past ε: every block needs the solver
    for r in robots.iter_mut().skip(1).step_by(2) {
        r.target[0] = -r.target[0];
    }
    for (name, formulation) in [
        ("blocks", QpFormulation::Blocks),
        ("blocks_baseline", QpFormulation::Single),
    ] {
        let mut qp = MaintenanceQp::with_formulation(formulation);
        g.bench_function(BenchmarkId::new(name, 100), |b| {
            b.iter(|| black_box(qp.solve(&robots, &pairs, 0.05, &st)))
        });
    }
    for n in [9, 100] {
        let (robots, pairs, st) = qp_case(n);
        // Clarabel itself: the formulation that always solves.
        let single = || MaintenanceQp::with_formulation(QpFormulation::Single);
        let mut qp = single();
        g.bench_function(BenchmarkId::new("reuse", n), |b| {
            b.iter(|| black_box(qp.solve(&robots, &pairs, 0.01, &st)))
        });
        g.bench_function(BenchmarkId::new("rebuild", n), |b| {
            b.iter(|| {
                let mut fresh = single();
                black_box(fresh.solve(&robots, &pairs, 0.01, &st))
            })
        });
    }
    g.finish();
}

fn bench_plan(c: &mut Criterion) {
    let mut g = c.benchmark_group("plan");
    let body = RobotBody::default();
    for (cols, rows) in [(2, 2), (3, 3), (5, 5), (10, 10), (20, 10)] {
        let goal = Goal::parse(&mesh(cols, rows), &body).unwrap();
        let n = goal.len();
        let mut rng = Pcg64::seed_from_u64(3);
        let side = 0.06 * (n as f64).sqrt() * 2.0;
        let poses: Vec<Pose> = (0..n)
            .map(|_| {
                Pose::new(
                    rng.random_range(0.0..side),
                    rng.random_range(0.0..side),
                    rng.random_range(-3.0..3.0),
                )
            })
            .collect();
        let kinds = vec![RobotKind::NonPilot; n];
        g.bench_function(BenchmarkId::new("mesh", n), |b| {
            b.iter(|| {
                black_box(make_plan(&goal, &kinds, &poses, &body, GoalHeading::Fixed(0.0)).unwrap())
            })
        });
    }
    g.finish();
}

/// A route (A* round the other robots) from the last robot of the latency
/// bench's half-formed `mesh:10×10` to the first empty slot: the slowest
/// route a tick of that bench asked for.
fn bench_route(c: &mut Criterion) {
    use puzzleswarm::control::route::{route, RouteSettings};
    let body = RobotBody::default();
    let goal = Goal::parse(&mesh(10, 10), &body).unwrap();
    let poses = puzzleswarm::sim::loadgen::mid_formation_poses(&goal, 4);
    let n = poses.len();
    let slot = goal.poses()[n / 2];
    let to = [slot.x + 0.25, slot.y + 0.25];
    let s = RouteSettings::for_body(body.side);
    let from = poses[n - 1].position();
    assert!(route(from, to, &poses[..n - 1], &s).is_some());
    c.bench_function("route/into_mesh/100", |b| {
        b.iter(|| black_box(route(from, to, &poses[..n - 1], &s)))
    });
}

fn bench_pwm(c: &mut Criterion) {
    let cal = Calibration::for_kind(RobotKind::NonPilot);
    let w = PwmWeights {
        mu_v: 1.0,
        mu_omega: 0.01,
    };
    c.bench_function("pwm/map_twist", |b| {
        b.iter(|| black_box(map_twist(&cal, &w, black_box(0.05), black_box(0.4))))
    });
}

criterion_group!(
    benches,
    bench_tick,
    bench_qp,
    bench_plan,
    bench_route,
    bench_pwm,
    bench_wire
);
criterion_main!(benches);
