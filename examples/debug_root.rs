use puzzleswarm::control::{ConfigurationController, ControlParams};
use puzzleswarm::geometry::{wrap_angle, Pose, RobotBody};
use puzzleswarm::plan::{make_plan, Goal, GoalHeading};
use puzzleswarm::robot::{RobotKind, RobotSpec};
fn main() {
    let start = vec![Pose::new(0.0, 0.0, 0.4), Pose::new(0.15, -0.1, 2.0)];
    let kinds = vec![RobotKind::NonPilot; 2];
    let body = RobotBody::default();
    let goal = Goal::parse("line:2", &body).unwrap();
    let plan = make_plan(&goal, &kinds, &start, &body, GoalHeading::Fixed(0.0)).unwrap();
    println!("root {} pairs {:?}", plan.root, plan.pairs);
    let robots: Vec<RobotSpec> = kinds
        .iter()
        .enumerate()
        .map(|(k, kind)| RobotSpec::with_defaults(format!("r{k}"), *kind))
        .collect();
    let mut c =
        ConfigurationController::new(plan, robots, ControlParams::default(), &start).unwrap();
    let mut poses = start;
    let mut t = 0.0;
    while t < 60.0 {
        let out = c.tick(t, &poses).unwrap();
        let root = c.plan().root;
        if out.commands[root] != [0.0, 0.0] || !out.report.completed.is_empty() {
            println!(
                "t={t:.2} root u={:?} {:?} {:?}",
                out.commands[root], out.report.qp_status, out.report.pairs
            );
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
