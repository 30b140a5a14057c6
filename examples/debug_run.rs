use puzzleswarm::control::{ConfigurationController, ControlParams};
use puzzleswarm::geometry::{wrap_angle, Pose, RobotBody};
use puzzleswarm::plan::{make_plan, Goal, GoalHeading};
use puzzleswarm::robot::{RobotKind, RobotSpec};
fn main() {
    let start = vec![
        Pose::new(0.0, 0.0, 0.2),
        Pose::new(-0.18, 0.1, -1.0),
        Pose::new(0.15, -0.1, 2.0),
        Pose::new(-0.1, -0.2, 0.6),
    ];
    let mut kinds = vec![RobotKind::NonPilot; 4];
    kinds[0] = RobotKind::Pilot;
    let body = RobotBody::default();
    let goal = Goal::parse("mesh:2,2", &body).unwrap();
    let plan = make_plan(&goal, &kinds, &start, &body, GoalHeading::Fixed(0.0)).unwrap();
    println!("root {} depth {:?}", plan.root, plan.stage_depth);
    for p in &plan.pairs {
        println!(
            "pair {:?} rel {:?} deps {:?}",
            p.robots, p.relative, p.depends_on
        );
    }
    let robots: Vec<RobotSpec> = kinds
        .iter()
        .enumerate()
        .map(|(k, kind)| RobotSpec::with_defaults(format!("r{k}"), *kind))
        .collect();
    let mut c =
        ConfigurationController::new(plan, robots, ControlParams::default(), &start).unwrap();
    let mut poses = start;
    let mut t = 0.0;
    while t < 120.0 {
        let out = c.tick(t, &poses).unwrap();
        if !out.report.started.is_empty()
            || !out.report.completed.is_empty()
            || (t * 100.0).round() as i64 % 1000 == 0
        {
            println!(
                "t={t:.2} started {:?} completed {:?} phases {:?}",
                out.report.started,
                out.report.completed,
                out.report
                    .pairs
                    .iter()
                    .map(|p| (
                        p.phase,
                        (p.contact_error * 1000.0).round(),
                        (p.heading_error * 100.0).round() / 100.0
                    ))
                    .collect::<Vec<_>>()
            );
            for (k, p) in poses.iter().enumerate() {
                println!(
                    "   r{k} {:.4} {:.4} {:.3} u={:.4?} staged={:?}",
                    p.x,
                    p.y,
                    p.theta,
                    out.commands[k],
                    c.staged_target(k, &poses)
                );
            }
        }
        if out.report.formed {
            break;
        }
        poses = poses
            .iter()
            .zip(&out.commands)
            .map(|(p, u)| {
                Pose::new(
                    p.x + u[0] * 0.01 * p.theta.cos(),
                    p.y + u[0] * 0.01 * p.theta.sin(),
                    wrap_angle(p.theta + u[1] * 0.01),
                )
            })
            .collect();
        t += 0.01;
    }
}
