use puzzleswarm::control::{ConfigurationController, ControlParams};
use puzzleswarm::geometry::{Pose, RobotBody};
use puzzleswarm::plan::{make_plan, Goal, GoalHeading};
use puzzleswarm::robot::{RobotKind, RobotSpec};
fn main() {
    for spec in ["mesh:3,3,3", "mesh:10,10,10,10,10,10,10,10,10,10"] {
        let body = RobotBody::default();
        let goal = Goal::parse(spec, &body).unwrap();
        let n = goal.len();
        let poses: Vec<Pose> = goal
            .poses()
            .iter()
            .enumerate()
            .map(|(k, g)| {
                Pose::new(
                    g.x + 1e-4 * (k % 3) as f64,
                    g.y,
                    g.theta + 1e-3 * (k % 2) as f64,
                )
            })
            .collect();
        let kinds = vec![RobotKind::NonPilot; n];
        let plan = make_plan(&goal, &kinds, &poses, &body, GoalHeading::Fixed(0.0)).unwrap();
        let robots = (0..n)
            .map(|k| RobotSpec::with_defaults(format!("r{k}"), RobotKind::NonPilot))
            .collect();
        let mut c =
            ConfigurationController::new(plan, robots, ControlParams::default(), &poses).unwrap();
        for t in 0..3 {
            let out = c.tick(t as f64 * 0.01, &poses).unwrap();
            let t0 = std::time::Instant::now();
            for _ in 0..100 {
                let _ = c.tick(t as f64 * 0.01 + 0.001, &poses);
            }
            println!(
                "{spec} iters {} solve {:.1}us maintained {} tick {:.1}us",
                out.report.qp_iterations,
                out.report.qp_solve_time_s * 1e6,
                out.report.maintained,
                t0.elapsed().as_secs_f64() * 1e4
            );
        }
    }
}
